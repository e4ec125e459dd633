"""`python -m training.terrain_report logs/<task>/<run> [<run> ...]`: a training run's terrain diagnostics.

Reads the run's TensorBoard events (the Terrain/<type>/... scalars training/env.py logs, see
training/terrain_diagnostics.py) and prints, per terrain type, the mean row (level) and the
shares of finished episodes that moved up, moved down, fell, and on trench/bridge tiles entered
and passed a corridor, plus the classifier's label rate, each averaged over windows of
--window iterations. Several run directories (the legs of a resumed run) read as one run. Use it
to decide whether a recipe works before spending hours on it.
Windows are counted back from the last iteration, so the last one is full (the first may be short).
Last line: `iterations=... <type>_level=... trench_entered=... bridge_entered=...` of the last window.
"""

from __future__ import annotations

import argparse
from collections import defaultdict
from pathlib import Path

import numpy as np

KEYS = ("level", "moved_up", "moved_down", "fell", "entered", "passed", "label_rate")


def read_terrain_scalars(run_dir: Path) -> dict[str, dict[str, tuple[np.ndarray, np.ndarray]]]:
    """{type: {key: (iterations, values)}} of one run directory's Terrain/<type>/<key> scalars."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    if not any(Path(run_dir).glob("events.out.tfevents.*")):
        raise FileNotFoundError(f"{run_dir}: no TensorBoard event file (a logs/<task>/<run> directory?)")
    events = EventAccumulator(str(run_dir), size_guidance={"scalars": 0})
    events.Reload()
    out: dict[str, dict[str, tuple[np.ndarray, np.ndarray]]] = defaultdict(dict)
    for tag in events.Tags()["scalars"]:
        parts = tag.split("/")
        if len(parts) == 3 and parts[0] == "Terrain":
            scalars = events.Scalars(tag)
            out[parts[1]][parts[2]] = (
                np.array([s.step for s in scalars]),
                np.array([s.value for s in scalars], dtype=np.float64),
            )
    return dict(out)


def read_runs(run_dirs: list[Path]) -> dict[str, dict[str, tuple[np.ndarray, np.ndarray]]]:
    """read_terrain_scalars of several legs of one run, joined in iteration order."""
    joined: dict[str, dict[str, list]] = defaultdict(lambda: defaultdict(lambda: ([], [])))
    for run_dir in run_dirs:
        for kind, per_key in read_terrain_scalars(run_dir).items():
            for key, (steps, values) in per_key.items():
                joined[kind][key][0].append(steps)
                joined[kind][key][1].append(values)
    out = {}
    for kind, per_key in joined.items():
        out[kind] = {}
        for key, (steps, values) in per_key.items():
            steps, values = np.concatenate(steps), np.concatenate(values)
            order = np.argsort(steps, kind="stable")
            out[kind][key] = (steps[order], values[order])
    return out


def windows(window: int, first: int, last: int) -> list[tuple[int, int]]:
    """[start, end) iteration windows over first..last, counted back from the last iteration, so the
    last window (the summary's) is a full one; the first may be shorter. A window counted from the
    first iteration could end with a few iterations and no finished bridge episode in them (nan)."""
    count = -(-(last - first + 1) // window)
    ends = [last + 1 - window * (count - 1 - i) for i in range(count)]
    return [(max(first, end - window), end) for end in ends]


def window_means(series: tuple[np.ndarray, np.ndarray], window: int, first: int, last: int) -> list[float]:
    steps, values = series
    means = []
    for start, end in windows(window, first, last):
        inside = (steps >= start) & (steps < end)
        means.append(float(values[inside].mean()) if inside.any() else float("nan"))
    return means


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run_dirs", type=Path, nargs="+", help="logs/<task>/<run> of a run (its legs, in order)")
    p.add_argument("--window", type=int, default=50, help="iterations per averaged window")
    args = p.parse_args()
    if args.window < 1:
        raise SystemExit("--window must be >= 1")
    scalars = read_runs(args.run_dirs)
    if not scalars:
        raise SystemExit(f"{args.run_dirs}: no Terrain/ scalars (a terrain task run of this code?)")
    all_steps = [steps for per_type in scalars.values() for steps, _ in per_type.values()]
    first = int(min(steps.min() for steps in all_steps))
    last = int(max(steps.max() for steps in all_steps))
    starts = [start for start, _ in windows(args.window, first, last)]
    runs = " ".join(str(r) for r in args.run_dirs)
    print(f"run={runs} iterations={first}..{last} window={args.window}")
    print(f"{'type':<18} {'key':<11} " + " ".join(f"{s:>6d}" for s in starts))
    final = {}
    for kind in sorted(scalars):
        for key in KEYS:
            if key not in scalars[kind]:
                continue
            means = window_means(scalars[kind][key], args.window, first, last)
            print(f"{kind:<18} {key:<11} " + " ".join(f"{m:6.2f}" for m in means))
            final[f"{kind}_{key}"] = means[-1]
    summary = [f"iterations={last + 1}"]
    levels = [f"{kind}_level" for kind in sorted(scalars)]
    corridors = ("trench_entered", "bridge_entered", "trench_passed", "bridge_passed")
    summary += [f"{key}={final[key]:.2f}" for key in (*levels, *corridors) if key in final]
    print(" ".join(summary))


if __name__ == "__main__":
    main()
