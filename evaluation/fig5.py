"""Fig. 5: yaw-rate tracking (commanded vs measured) in PyBullet, without and with the height map.

    python -m evaluation.fig5 [--without DIR] [--with DIR] [--course flat] [--commands yaw]
                              [--duration 30] [--out reports]

For each of the two bundles the whole ROS stack runs headless on --course, stands up and drives
the scripted cmd_vel course --commands of solo12_sim.cmd_vel_courses (default "yaw": turn left,
turn right, stop), recorded at 50 Hz by the bringup's own driver (solo12_sim.bringup.drive_course)
and plotted with its plotting module (solo12_sim.run_plot: commanded vs measured vx and yaw rate
from odom, terrain class as a band). Default bundles: without the height map the first existing of
policies/solo12_baseline, policies/solo12_flat; with it the first of policies/solo12_adaptive,
solo12_heightmap, solo12_rough. A bundle that is missing is said so and its plot is not made.
Writes reports/fig5_yaw_without_height_map.png, reports/fig5_yaw_with_height_map.png and the fig5
section of reports/README.md. Last line:

    without=... with=... yaw_err_without_radps=... yaw_err_with_radps=...
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
from pathlib import Path

from solo12_policy.bundle import BundleError, load_bundle

from evaluation.pybullet_runner import add_node_param_option, merge_node_params, node_params_from_args
from evaluation.report_readme import (
    REPO_ROOT,
    REPORTS_DIR,
    invocation,
    provenance_lines,
    relative,
    update_section,
)

WITHOUT_PREFERENCE = ("solo12_baseline", "solo12_flat")
WITH_PREFERENCE = ("solo12_adaptive", "solo12_heightmap", "solo12_rough")
PANELS = {"without": "without_height_map", "with": "with_height_map"}


def first_existing(names: tuple[str, ...]) -> Path | None:
    for name in names:
        path = REPO_ROOT / "policies" / name
        if (path / "metadata.json").is_file():
            return path
    return None


def check_bundle(path: Path, wants_heights: bool) -> str:
    """'' when the bundle loads and does (or does not) see the height map as its panel says."""
    try:
        bundle = load_bundle(path)
    except BundleError as exc:
        return f"cannot run: {exc}"
    if ("heights" in bundle.term_names) != wants_heights:
        return f"its observation {'lacks' if wants_heights else 'has'} the height map"
    return ""


def record_run(policy: Path, course: str, commands: str, duration_s: float, log_dir: Path, node_params=None):
    """Drive the stack through the cmd_vel script; returns (RunRecord, loop Hz, '' or why it stopped)."""
    from solo12_sim.bringup import StatusLine, drive_course, targets_rate_hz
    from solo12_sim.cmd_vel_courses import CmdVelCourse
    from solo12_sim.run_metrics import RunRecord
    from solo12_sim.stack_session import StackSession

    script = CmdVelCourse(commands, duration_s)
    session = StackSession(
        log_dir,
        policy_dir=str(policy),
        course=course,
        node_params=merge_node_params({"sim_node": {"gui": False}}, node_params or {}),
    )
    record = RunRecord()
    try:
        session.start()
        session.stand_up_and_walk()
        window: list[float] = []  # [start, end] of the script, monotonic s
        stopped = drive_course(session, script, record, StatusLine(), window)
        loop_hz = targets_rate_hz(session, window)
    finally:
        session.stop()
    return record, loop_hz, stopped


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="evaluation.fig5", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--without", type=Path, default=None, help="bundle without the height map")
    p.add_argument("--with", dest="with_", type=Path, default=None, help="bundle with the height map")
    p.add_argument("--course", default="flat", help="terrain course of sim_node")
    p.add_argument("--commands", default="yaw", help="cmd_vel script of solo12_sim.cmd_vel_courses")
    p.add_argument("--duration", type=float, default=30.0, help="script length (s)")
    p.add_argument("--out", type=Path, default=REPORTS_DIR)
    add_node_param_option(p)
    args = p.parse_args(argv)
    try:
        node_params = node_params_from_args(args.node_param)
    except ValueError as exc:
        print(str(exc), file=sys.stderr)
        return 2
    from solo12_sim.run_metrics import summarise
    from solo12_sim.run_plot import write_tracking_plot
    from solo12_sim.stack_session import StackError

    bundles = {
        "without": args.without or first_existing(WITHOUT_PREFERENCE),
        "with": args.with_ or first_existing(WITH_PREFERENCE),
    }
    log_root = Path(tempfile.mkdtemp(prefix="solo12_fig5_"))
    notes, errors, exit_code = [], {}, 0
    for panel, policy in bundles.items():
        label = PANELS[panel].replace("_", " ")
        if policy is None:
            preference = WITHOUT_PREFERENCE if panel == "without" else WITH_PREFERENCE
            notes.append(f"- {label}: no bundle (looked for {', '.join(preference)}): not plotted")
            print(notes[-1], flush=True)
            continue
        problem = check_bundle(policy, wants_heights=panel == "with")
        if problem:
            notes.append(f"- {label}: `{relative(policy)}` {problem}: not plotted")
            print(notes[-1], flush=True)
            continue
        print(f"{label}: {policy} on {args.course}, cmd_vel script {args.commands!r}", flush=True)
        try:
            record, loop_hz, stopped = record_run(
                policy, args.course, args.commands, args.duration, log_root / panel, node_params
            )
        except StackError as exc:
            notes.append(f"- {label}: `{relative(policy)}`: stack failed ({exc}): not plotted")
            print(notes[-1], file=sys.stderr, flush=True)
            exit_code = 1
            continue
        if len(record) < 2:
            notes.append(f"- {label}: `{relative(policy)}`: no samples recorded: not plotted")
            continue
        png = args.out / f"fig5_yaw_{PANELS[panel]}.png"
        write_tracking_plot(record, png, title=f"Fig. 5 {label}: {policy.name} on {args.course} (PyBullet)")
        summary = summarise(record, loop_hz)
        errors[panel] = summary.yaw_err_radps
        notes.append(
            f"- {label}: `{relative(policy)}` -> `{png.name}`: yaw_err_radps={summary.yaw_err_radps:.3f} "
            f"falls={summary.falls} loop_hz={loop_hz:.1f}"
            + (f"; stopped early: {stopped}" if stopped else "")
        )
        print(notes[-1], flush=True)
    update_section(
        "fig5",
        "Fig. 5 (fig5_yaw_*.png)",
        provenance_lines(invocation("evaluation.fig5", argv))
        + [f"- course `{args.course}`, cmd_vel script `{args.commands}` over {args.duration:g} s; no seeds"]
        + [f"- node parameters beyond the defaults: {node_params or 'none'}"]
        + notes,
        readme=args.out / "README.md",
    )
    names = {k: (v.name if v is not None else "missing") for k, v in bundles.items()}
    print(
        f"without={names['without']} with={names['with']} "
        f"yaw_err_without_radps={errors.get('without', math.nan):.3f} "
        f"yaw_err_with_radps={errors.get('with', math.nan):.3f}",
        flush=True,
    )
    return exit_code


if __name__ == "__main__":
    sys.exit(main())
