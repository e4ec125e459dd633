"""`python -m training.terrain_report logs/<task>/<run>`: the terrain diagnostics of a training run.

Reads the run's TensorBoard events (the Terrain/<type>/... scalars training/env.py logs, see
training/terrain_diagnostics.py) and prints, per terrain type, the mean row (level) and the
shares of finished episodes that moved up, moved down, fell, and on trench/bridge tiles entered
and passed a corridor, plus the classifier's label rate, each averaged over windows of
--window iterations. Use it to decide whether a recipe works before spending hours on it.
Last line: `iterations=... <type>_level=... trench_entered=... bridge_entered=...` of the last window.
"""

from __future__ import annotations

import argparse
from collections import defaultdict
from pathlib import Path

import numpy as np

KEYS = ("level", "moved_up", "moved_down", "fell", "entered", "passed", "label_rate")


def read_terrain_scalars(run_dir: Path) -> dict[str, dict[str, tuple[np.ndarray, np.ndarray]]]:
    """{type: {key: (iterations, values)}} of the run's Terrain/<type>/<key> scalars."""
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


def window_means(series: tuple[np.ndarray, np.ndarray], window: int, last_iteration: int) -> list[float]:
    steps, values = series
    means = []
    for start in range(0, last_iteration + 1, window):
        inside = (steps >= start) & (steps < start + window)
        means.append(float(values[inside].mean()) if inside.any() else float("nan"))
    return means


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run_dir", type=Path, help="logs/<task>/<run> of a training run")
    p.add_argument("--window", type=int, default=50, help="iterations per averaged window")
    args = p.parse_args()
    if args.window < 1:
        raise SystemExit("--window must be >= 1")
    scalars = read_terrain_scalars(args.run_dir)
    if not scalars:
        raise SystemExit(f"{args.run_dir}: no Terrain/ scalars (a terrain task run of this code?)")
    last = int(max(steps.max() for per_type in scalars.values() for steps, _ in per_type.values()))
    starts = list(range(0, last + 1, args.window))
    print(f"run={args.run_dir} iterations=0..{last} window={args.window}")
    print(f"{'type':<18} {'key':<11} " + " ".join(f"{s:>6d}" for s in starts))
    final = {}
    for kind in sorted(scalars):
        for key in KEYS:
            if key not in scalars[kind]:
                continue
            means = window_means(scalars[kind][key], args.window, last)
            print(f"{kind:<18} {key:<11} " + " ".join(f"{m:6.2f}" for m in means))
            final[f"{kind}_{key}"] = means[-1]
    summary = [f"iterations={last + 1}"]
    levels = [f"{kind}_level" for kind in sorted(scalars)]
    corridors = ("trench_entered", "bridge_entered", "trench_passed", "bridge_passed")
    summary += [f"{key}={final[key]:.2f}" for key in (*levels, *corridors) if key in final]
    print(" ".join(summary))


if __name__ == "__main__":
    main()
