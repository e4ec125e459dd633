"""`make eval POLICY=... SIM=mujoco|pybullet|pybullet-lockstep`: the Table IV protocol on one bundle.

    python -m evaluation.table_iv --policy DIR --sim mujoco|pybullet|pybullet-lockstep
                                  [--attempts 10] [--seed S] [--rows planar trench_bridge ...]
                                  [--course FILE] [--json PATH] [--latency-ms MS] [--stand-s S]

10 attempts per row on the evaluation courses (planar; planar with random obstacles; inclined
terrain and stairs; trench/bridge; all but inclines/stairs continuously; all continuously),
each driven by the course's reference command (paper Table V) with a heading controller
towards the goal (evaluation.protocol). Success (evaluation.scoring): the goal reached within
the course's time limit (20 s per obstacle, 2 min for a continuous course), no fall, no base
contact (the base touching a wall, a riser or the ground, training's termination), not
stuck, not off the course's strip. --sim mujoco runs all attempts of a row as one batch on
the training sidecar's physics; --sim pybullet drives the whole ROS stack (run it under
scripts/with_ros.sh); --sim pybullet-lockstep steps the stack's ROS-free cores in one process
(evaluation.pybullet_lockstep: PyBullet physics without transport or host timing, each attempt
at its own start pose, faster than real time; --latency-ms sets the state ->
command delay). --stand-s S (mujoco): the policy stands at a zero command for S seconds before
each attempt, as on the stack, where the bridge stands the robot up first (default 0: the
training episode's start). The seed and every attempt's start pose and command are printed.
One line per row, then:

    policy=... sim=... all_continuously_success=...

Any course: --course FILE runs the same protocol (attempts, seeds, heading controller,
scoring) on a course YAML of your own (the format of solo12_terrain_classifier.courses; copy one
of its courses/ files), as a row named after the course's `name`, instead of the Table IV
rows (add --rows to run those too). The summary line then goes on with that course's figure:

    policy=... sim=... all_continuously_success=nan course=NAME course_success=0.60

(all_continuously_success stays the "all" row's rate: nan unless --rows ran it). A file that
is missing or invalid is one line on stderr naming the file and the key, exit status 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from solo12_policy.bundle import BundleError, load_bundle
from solo12_terrain_classifier.courses import Course, load_course

from evaluation.paper_reference import ROWS_BY_KEY, TABLE_IV_ROWS
from evaluation.protocol import DEFAULT_SEED, plan_attempts
from evaluation.pybullet_runner import add_node_param_option, node_params_from_args
from evaluation.results import RowResult, summary_line

SIMS = ("mujoco", "pybullet", "pybullet-lockstep")


def evaluate_bundle(
    policy_dir: str,
    sim: str,
    rows: list[str],
    attempts: int,
    seed: int,
    nthread: int = 2,
    max_time_s: float | None = None,
    log_dir: Path | None = None,
    progress=print,
    node_params: dict[str, dict[str, object]] | None = None,
    restart_per_attempt: bool = False,
    courses: list[Course] | None = None,
    latency_ms: int | None = None,
    stand_s: float = 0.0,
) -> list[RowResult]:
    """Run the chosen rows, then each of `courses` as a row named after it.

    BundleError (one line) when the bundle can't be run here.
    """
    if sim not in SIMS:
        raise ValueError(f"unknown sim {sim!r}; expected one of {SIMS}")
    bundle = load_bundle(policy_dir)
    results = []
    runs = [(key, load_course(ROWS_BY_KEY[key].course)) for key in rows]
    runs += [(course.name, course) for course in courses or []]
    for key, course in runs:
        vary_start = sim in ("mujoco", "pybullet-lockstep") or restart_per_attempt
        plans = plan_attempts(course, attempts, seed, vary_start=vary_start)
        for plan in plans:
            x, y, yaw = plan.start_pose
            progress(
                f"  {key} attempt {plan.index}: start=({x:.3f},{y:.3f},{yaw:+.3f}) "
                f"cmd=({plan.vx_mps:.3f},{plan.vy_mps:.3f},{plan.yaw_rate_radps:+.3f})"
            )
        if sim == "mujoco":
            from evaluation.mujoco_runner import run_row_mujoco

            result = run_row_mujoco(
                bundle, course, plans, key, nthread=nthread, max_time_s=max_time_s, stand_s=stand_s
            )
        elif sim == "pybullet-lockstep":
            from evaluation.pybullet_lockstep import run_row_pybullet_lockstep

            result = run_row_pybullet_lockstep(
                bundle, course, plans, key, latency_ms=latency_ms, progress=progress, max_time_s=max_time_s
            )
        else:
            from evaluation.pybullet_runner import run_row_pybullet

            row_logs = Path(log_dir) / key if log_dir is not None else None
            result = run_row_pybullet(
                policy_dir,
                course,
                plans,
                key,
                log_dir=row_logs,
                progress=progress,
                node_params=node_params,
                restart_per_attempt=restart_per_attempt,
                max_time_s=max_time_s,
            )
        progress(result.line())
        results.append(result)
    return results


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        prog="evaluation.table_iv", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--policy", required=True, help="policy bundle directory")
    p.add_argument("--sim", choices=SIMS, default="mujoco")
    p.add_argument("--attempts", type=int, default=10, help="attempts per row (paper: 10)")
    p.add_argument("--seed", type=int, default=DEFAULT_SEED, help="seed of the attempt variations")
    p.add_argument(
        "--rows",
        nargs="+",
        choices=list(ROWS_BY_KEY),
        default=None,
        help="Table IV rows (default: all of them, or none with --course)",
    )
    p.add_argument(
        "--course",
        type=Path,
        default=None,
        metavar="FILE",
        help="also (with --rows) or only run this course YAML with the same protocol",
    )
    p.add_argument("--nthread", type=int, default=2, help="MuJoCo rollout threads")
    p.add_argument("--max-time-s", type=float, default=None, help="cap on every time limit (smoke runs)")
    p.add_argument("--log-dir", type=Path, default=None, help="PyBullet node logs (default: temp dirs)")
    p.add_argument("--json", type=Path, default=None, help="also write the per-attempt results here")
    add_node_param_option(p)
    p.add_argument(
        "--restart-per-attempt",
        action="store_true",
        help="PyBullet: a fresh stack per attempt, started at the attempt's start pose (slower)",
    )
    p.add_argument(
        "--latency-ms",
        type=int,
        default=None,
        help="pybullet-lockstep: policy targets reach the bridge this much simulated time later "
        "(default: pybullet_lockstep.DEFAULT_LATENCY_MS)",
    )
    p.add_argument(
        "--stand-s",
        type=float,
        default=0.0,
        help="mujoco: seconds the policy stands at a zero command before each attempt (the stack's "
        "start; default 0, the training episode's)",
    )
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.attempts < 1:
        print("--attempts must be >= 1", file=sys.stderr)
        return 2
    if args.latency_ms is not None and (args.sim != "pybullet-lockstep" or args.latency_ms < 0):
        print("--latency-ms: >= 0, and only with --sim pybullet-lockstep", file=sys.stderr)
        return 2
    if args.stand_s != 0.0 and (args.sim != "mujoco" or not (0.0 < args.stand_s < 60.0)):
        print("--stand-s: between 0 and 60 s, and only with --sim mujoco", file=sys.stderr)
        return 2
    user_courses = []
    if args.course is not None:
        try:
            user_courses.append(load_course(args.course))
        except (ValueError, OSError) as exc:
            print(f"cannot run --course: {one_line(exc)}", file=sys.stderr)  # names the file and key
            return 2
    rows = args.rows if args.rows is not None else [] if user_courses else [r.key for r in TABLE_IV_ROWS]
    run_note = f" course={args.course}" if args.course is not None else ""
    run_note += f" stand_s={args.stand_s:g}" if args.stand_s else ""
    print(
        f"Table IV: policy={args.policy} sim={args.sim} attempts={args.attempts} seed={args.seed}" + run_note,
        flush=True,
    )
    try:
        node_params = node_params_from_args(args.node_param)
    except ValueError as exc:
        print(str(exc), file=sys.stderr)
        return 2
    for node, params in node_params.items():
        print(f"node parameters {node}: {params}", flush=True)
    try:
        results = evaluate_bundle(
            args.policy,
            args.sim,
            rows,
            args.attempts,
            args.seed,
            nthread=args.nthread,
            max_time_s=args.max_time_s,
            log_dir=args.log_dir,
            progress=lambda line: print(line, flush=True),
            node_params=node_params,
            restart_per_attempt=args.restart_per_attempt,
            courses=user_courses,
            latency_ms=args.latency_ms,
            stand_s=args.stand_s,
        )
    except BundleError as exc:
        print(f"cannot evaluate {args.policy}: {exc}", file=sys.stderr)
        return 1
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        payload = {
            "policy": args.policy,
            "sim": args.sim,
            "seed": args.seed,
            "stand_s": args.stand_s,
            "attempts": args.attempts,
            "node_params": node_params,
            "course": str(args.course) if args.course is not None else None,
            "rows": [r.to_json() for r in results],
        }
        args.json.write_text(json.dumps(payload, indent=1) + "\n")
    # evaluate_bundle returns the Table IV rows first, then the user's course.
    table_rows, course_rows = results[: len(rows)], results[len(rows) :]
    course_row = course_rows[0] if course_rows else None
    print(summary_line(args.policy, args.sim, table_rows, course=course_row), flush=True)
    return 0


def one_line(exc: BaseException) -> str:
    """An error message on one line (a YAML parser error spans several)."""
    lines = [line.strip() for line in str(exc).splitlines()]
    return "; ".join(line for line in lines if line.strip("^ "))  # no blank or caret-only lines


if __name__ == "__main__":
    sys.exit(main())
