"""Table VI: NN computation time and control-loop frequency of the policy node in the PyBullet stack.

    python -m evaluation.table_vi [--policy DIR] [--runs 5] [--duration 5] [--out reports]

As the paper: 5 runs of 5 s each. Every run starts the whole stack (stack_session), stands up,
walks forward at WALK_VX_MPS for --duration s, and reads policy_node's own measurements from
its diagnostics, whose window is sized to the walk (stats_window_ticks = 100 x duration):
inference time per tick (inference_ms_*) and the loop's tick periods (loop_hz = 1 / mean
period; period_err_ms_max = the largest |period - 10 ms|). Per run:

- NN time avg: inference_ms_mean where policy_node reports it, else its median (said so in
  the table); NN time peak: inference_ms_max;
- loop frequency avg: loop_hz; worst: 1000 / (10 ms + period_err_ms_max), the slowest tick;
- NN % of loop: NN time avg / mean period.

Average results = mean over runs, worst results = the worst run per column, beside the paper's
figures. Writes reports/table_vi.md and the table_vi section of reports/README.md. Last line:

    policy=... runs=... nn_ms_avg=... nn_ms_peak=... loop_hz_avg=... loop_hz_worst=...
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from solo12_description import constants as C

from evaluation.paper_reference import TABLE_VI_PAPER
from evaluation.pybullet_runner import add_node_param_option, merge_node_params, node_params_from_args
from evaluation.report_readme import (
    REPO_ROOT,
    REPORTS_DIR,
    invocation,
    provenance_lines,
    relative,
    update_section,
)

WALK_VX_MPS = 0.3
CMD_PERIOD_S = 0.05
DIAGNOSTICS_WAIT_S = 3.0  # diagnostics come at 1 Hz
POLICY_PREFERENCE = ("solo12_adaptive", "solo12_heightmap", "solo12_rough", "solo12_flat", "solo12_baseline")


@dataclass(frozen=True)
class RunTiming:
    nn_ms_avg: float
    nn_ms_peak: float
    loop_hz_avg: float
    loop_hz_worst: float
    nn_avg_is_median: bool
    ticks: int

    @property
    def nn_percent_of_loop(self) -> float:
        return 100.0 * self.nn_ms_avg * self.loop_hz_avg / 1e3


def timing_from_diagnostics(diag: dict[str, str]) -> RunTiming:
    """One run's figures from policy_node's diagnostics key/values; ValueError if they are missing."""
    try:
        mean = diag.get("inference_ms_mean")
        nn_avg = float(mean if mean is not None else diag["inference_ms_median"])
        period_ms = 1e3 / C.POLICY_RATE_HZ
        timing = RunTiming(
            nn_ms_avg=nn_avg,
            nn_ms_peak=float(diag["inference_ms_max"]),
            loop_hz_avg=float(diag["loop_hz"]),
            loop_hz_worst=1e3 / (period_ms + float(diag["period_err_ms_max"])),
            nn_avg_is_median=mean is None,
            ticks=int(diag.get("inference_count", "0")),
        )
    except (KeyError, ValueError) as exc:
        raise ValueError(
            f"policy_node diagnostics lack timing figures ({exc}); got keys {sorted(diag)}"
        ) from None
    if timing.ticks == 0 or not all(math.isfinite(v) for v in (timing.nn_ms_avg, timing.loop_hz_avg)):
        raise ValueError("policy_node published no joint_targets during the run (no timing samples)")
    return timing


def aggregate(runs: list[RunTiming]) -> dict[str, tuple[float, float, float, float, float]]:
    """'average' (mean over runs) and 'worst' (worst run per column) rows, paper's column order."""
    cols = [(r.nn_ms_avg, r.nn_ms_peak, r.loop_hz_avg, r.loop_hz_worst, r.nn_percent_of_loop) for r in runs]
    n = len(cols)
    average = tuple(sum(c[i] for c in cols) / n for i in range(5))
    worst = (
        max(c[0] for c in cols),
        max(c[1] for c in cols),
        min(c[2] for c in cols),
        min(c[3] for c in cols),
        max(c[4] for c in cols),
    )
    return {"average": average, "worst": worst}


def measure_run(
    policy_dir: str, duration_s: float, log_dir: Path, node_params: dict[str, dict[str, object]] | None = None
) -> RunTiming:
    from solo12_sim.stack_session import StackSession

    ticks = int(round(C.POLICY_RATE_HZ * duration_s))
    session = StackSession(
        log_dir,
        policy_dir=policy_dir,
        node_params=merge_node_params(
            {"sim_node": {"gui": False}, "policy_node": {"stats_window_ticks": ticks}}, node_params or {}
        ),
    )
    try:
        session.start()
        session.stand_up_and_walk()
        client = session.require_client()
        for _ in range(int(round(duration_s / CMD_PERIOD_S))):
            client.send_cmd_vel(WALK_VX_MPS)
            client.spin_for(CMD_PERIOD_S)
            session.check_alive()
        previous = client.policy_diagnostics()
        # The next 1 Hz diagnostics cover the last `ticks` ticks: the walk (keep walking meanwhile).
        deadline = time.monotonic() + DIAGNOSTICS_WAIT_S
        while client.policy_diagnostics() is previous and time.monotonic() < deadline:
            client.send_cmd_vel(WALK_VX_MPS)
            client.spin_until(lambda: client.policy_diagnostics() is not previous, CMD_PERIOD_S)
            session.check_alive()
        return timing_from_diagnostics(client.policy_diagnostics())
    finally:
        session.stop()


def _fmt(values: tuple[float, ...]) -> list[str]:
    nn_avg, nn_peak, hz_avg, hz_worst, percent = values
    return [f"{nn_avg:.2f}", f"{nn_peak:.2f}", f"{hz_avg:.1f}", f"{hz_worst:.1f}", f"{percent:.0f}%"]


def render_markdown(policy: str, runs: list[RunTiming], duration_s: float, provenance: list[str]) -> str:
    agg = aggregate(runs)
    avg_label = "median" if any(r.nn_avg_is_median for r in runs) else "avg"
    head = (
        f"| | NN time {avg_label} [ms] | NN time peak [ms] | loop freq avg [Hz] | loop freq worst [Hz] "
        "| NN % of loop |\n|---|---|---|---|---|---|"
    )
    lines = [
        "# Table VI: NN computation time and control-loop frequency (PyBullet stack)",
        "",
        f"Generated by `python -m evaluation.table_vi`; do not edit. Runs: {len(runs)} x {duration_s:g} s "
        f"walking, policy `{policy}`, figures from policy_node's own diagnostics (inference time per "
        "tick; tick periods of its 100 Hz loop). Our loop frequency is the rate of the policy loop "
        "(nominal 100 Hz; worst = slowest tick); the paper's 'control loop' columns time the loop's "
        "computation, so they are not the same quantity.",
    ]
    if avg_label == "median":
        lines.append("policy_node reports no inference mean: the 'avg' column holds the median.")
    for section in ("average", "worst"):
        lines += ["", f"## {section.capitalize()} results", "", head]
        for who, values in TABLE_VI_PAPER[section].items():
            lines.append(f"| paper, {who} | " + " | ".join(_fmt(values)) + " |")
        lines.append("| ours, PyBullet stack | " + " | ".join(_fmt(agg[section])) + " |")
    lines += ["", "## Per run", "", head]
    for k, r in enumerate(runs):
        values = (r.nn_ms_avg, r.nn_ms_peak, r.loop_hz_avg, r.loop_hz_worst, r.nn_percent_of_loop)
        lines.append(f"| run {k + 1} ({r.ticks} ticks) | " + " | ".join(_fmt(values)) + " |")
    lines += ["", "## How this table was made", "", *provenance, ""]
    return "\n".join(lines)


def default_policy() -> Path | None:
    for name in POLICY_PREFERENCE:
        if (REPO_ROOT / "policies" / name / "metadata.json").is_file():
            return REPO_ROOT / "policies" / name
    return None


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="evaluation.table_vi", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument(
        "--policy", type=Path, default=None, help="bundle (default: first existing of POLICY_PREFERENCE)"
    )
    p.add_argument("--runs", type=int, default=5)
    p.add_argument("--duration", type=float, default=5.0, help="walking time per run (s)")
    p.add_argument("--out", type=Path, default=REPORTS_DIR)
    add_node_param_option(p)
    args = p.parse_args(argv)
    try:
        node_params = node_params_from_args(args.node_param)
    except ValueError as exc:
        print(str(exc), file=sys.stderr)
        return 2
    policy = args.policy or default_policy()
    if policy is None or not policy.is_dir():
        print(f"no policy bundle to time (looked for {args.policy or POLICY_PREFERENCE})", file=sys.stderr)
        return 1
    if args.runs < 1 or not args.duration > 1.0:
        print("--runs must be >= 1 and --duration > 1 s", file=sys.stderr)
        return 2
    from solo12_sim.stack_session import StackError

    load = " ".join(f"{x:.2f}" for x in os.getloadavg())
    print(f"Table VI: policy={policy} runs={args.runs} duration={args.duration:g}s load={load}", flush=True)
    log_root = Path(tempfile.mkdtemp(prefix="solo12_table_vi_"))
    runs = []
    for k in range(args.runs):
        try:
            timing = measure_run(str(policy), args.duration, log_root / f"run{k + 1}", node_params)
        except (StackError, ValueError) as exc:
            print(f"run {k + 1} failed: {exc} (node logs in {log_root / f'run{k + 1}'})", file=sys.stderr)
            return 1
        runs.append(timing)
        print(
            f"run {k + 1}: nn_ms avg={timing.nn_ms_avg:.3f} peak={timing.nn_ms_peak:.3f} "
            f"loop_hz avg={timing.loop_hz_avg:.2f} worst={timing.loop_hz_worst:.2f}",
            flush=True,
        )
    provenance = provenance_lines(invocation("evaluation.table_vi", argv))
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "table_vi.md").write_text(render_markdown(relative(policy), runs, args.duration, provenance))
    update_section(
        "table_vi",
        "Table VI (table_vi.md)",
        provenance
        + [f"- policy: `{relative(policy)}`; {args.runs} runs x {args.duration:g} s; no random seeds"]
        + [f"- node parameters beyond the defaults: {node_params or 'none'}"],
        readme=args.out / "README.md",
    )
    agg = aggregate(runs)
    avg, worst = agg["average"], agg["worst"]
    print(
        f"policy={policy} runs={len(runs)} nn_ms_avg={avg[0]:.3f} nn_ms_peak={worst[1]:.3f} "
        f"loop_hz_avg={avg[2]:.2f} loop_hz_worst={worst[3]:.2f}",
        flush=True,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
