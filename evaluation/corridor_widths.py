"""`make eval-widths`: success on a trench and on a bridge of each width, per policy.

    python -m evaluation.corridor_widths [--policies DIR ...] [--trench-widths M ...]
        [--bridge-widths M ...] [--attempts 20] [--seed 7] [--sim mujoco|pybullet-lockstep]

Table IV scores each narrow passage at one width (trench 0.32 m of floor, bridge 0.42 m top:
courses/trench_bridge.yaml says why). The paper's ablation claim, that the adaptive rewards are
what gets a policy through narrow passages, is a claim about how tight a passage it can take, so
this runs the Table IV protocol (evaluation.table_iv: the seeded start and command variations,
the heading controller, the same outcomes and failures) on one-obstacle courses: 2 m of flat,
the trench or the bridge 3 m long, 2 m of flat, at every width, for every policy. The SOLO12's
own widths (`make measure-widths`) head the report: below the thighs' narrowest 0.255 m no
trench can be entered.

Writes reports/corridor_widths_<mujoco|pybullet>.md (--report) and its section of
reports/README.md, one per simulator. Last line:
per policy and passage the narrowest width at which at least 90 % of the attempts succeeded
(Table IV's bar for its trench/bridge row),
`<policy>_<trench|bridge>_min_width_m=...` (nan where no width did).
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
from pathlib import Path

import numpy as np
from solo12_description.measure import measure_widths
from solo12_policy.bundle import BundleError
from solo12_terrain_classifier.courses import Course, load_course

from evaluation.protocol import DEFAULT_SEED
from evaluation.report_readme import REPORTS_DIR, provenance_lines, relative, update_section
from evaluation.results import OUTCOMES, RowResult
from evaluation.table_iv import evaluate_bundle

PASSAGES = ("trench", "bridge")
# Around the Table IV widths (0.32 / 0.42 m), from the thighs' narrowest (0.255 m) to the
# training terrain's easiest rows (trench floor 0.6 m, bridge top 0.8 m: terrain_kits).
TRENCH_WIDTHS_M = (0.26, 0.28, 0.30, 0.32, 0.36, 0.40, 0.50)
BRIDGE_WIDTHS_M = (0.26, 0.30, 0.34, 0.38, 0.42, 0.50, 0.60)
DEFAULT_POLICIES = ("policies/solo12_adaptive", "policies/solo12_heightmap", "policies/solo12_baseline")
# Table IV's bar for its trench/bridge row: the narrowest width a policy takes that reliably.
PASS_SHARE = 0.9
# ROS-free both: a whole sweep through the DDS stack would take hours. Report names per simulator.
SIM_REPORT_KEYS = {"mujoco": "mujoco", "pybullet-lockstep": "pybullet"}


def passage_course_yaml(kind: str, width_m: float) -> str:
    """A one-obstacle course in the Table IV format: the trench_bridge row's start, command,
    grid and walls (0.8 m) or drop (2 m), 20 s per obstacle as there."""
    if kind not in PASSAGES:
        raise ValueError(f"passage {kind!r}: expected one of {PASSAGES}")
    if not (width_m > 0.0 and math.isfinite(width_m)):
        raise ValueError(f"{kind} width must be a positive number of metres, got {width_m}")
    segment = (
        f"{{type: trench, length_m: 3.0, width_m: {width_m:g}, wall_height_m: 0.8}}"
        if kind == "trench"
        else f"{{type: bridge, length_m: 3.0, width_m: {width_m:g}, drop_m: 2.0}}"
    )
    return "\n".join(
        [
            f"name: {course_name(kind, width_m)}",
            f"description: {kind} {width_m:g} m wide, 3 m long, between 2 m of flat ground (corridor_widths)",
            "width_m: 4.0",
            "cell_size_m: 0.05",
            "start_pose: {x_m: 1.0, y_m: 0.0, yaw_rad: 0.0}",
            "goal: {x_m: 6.5, y_m: 0.0, radius_m: 0.5}",
            "time_limit_s: 20.0",
            "command: {vx_mps: 0.5, vy_mps: 0.0, yaw_rate_radps: 0.0}",
            "segments:",
            "  - {type: flat, length_m: 2.0}",
            f"  - {segment}",
            "  - {type: flat, length_m: 2.0}",
            "",
        ]
    )


def course_name(kind: str, width_m: float) -> str:
    return f"{kind}_{width_m:.2f}"  # centimetres: main() refuses two widths that share one


def passage_courses(widths: dict[str, list[float]], directory: Path) -> list[Course]:
    """Write and load (through the user's path, courses.load_course) every passage course."""
    courses = []
    for kind, kind_widths in widths.items():
        for width in kind_widths:
            path = directory / f"{course_name(kind, width)}.yaml"
            path.write_text(passage_course_yaml(kind, width))
            courses.append(load_course(path))
    return courses


def level_vertices(course: Course) -> int:
    """Vertices of the height map level with the floor (trench) or deck (bridge) across the
    middle of the passage: the width the policies can see. The engines' faces stand at exactly
    +-w/2, but on the 0.05 m grid the height map only keeps the vertices with |y| < w/2, so
    widths between two vertex counts look alike to a policy."""
    passage = course.segments[1]
    field = course.field
    fx, fy = field.world_to_index((passage.x_start_m + passage.x_end_m) / 2.0, 0.0)
    across = field.heights_m[int(round(float(fx))), :]
    return int(np.sum(np.abs(across - across[int(round(float(fy)))]) < 1e-6))


def policy_label(policy_dir: str) -> str:
    name = Path(policy_dir).resolve().name
    return name.removeprefix("solo12_")


def min_pass_width(rows: dict[str, RowResult], kind: str, widths: list[float]) -> float:
    """The narrowest width whose success rate is at least PASS_SHARE; nan if none."""
    passed = [w for w in widths if rows[course_name(kind, w)].success_rate >= PASS_SHARE]
    return min(passed) if passed else math.nan


def cell(row: RowResult) -> str:
    failures = row.failures_text()  # errors (attempts that could not run) among them
    return f"{row.rate_text()}: {failures}" if failures else row.rate_text()


def report_lines(
    results: dict[str, dict[str, RowResult]],
    widths: dict[str, list[float]],
    narrowest: dict[tuple[str, str], float],
    vertices: dict[str, int],
    robot: dict,
    sim: str,
    attempts: int,
    seed: int,
    argv: list[str] | None,
) -> list[str]:
    labels = list(results)
    lines = [
        f"# Narrow passages by width: trench and bridge success per policy ({sim})",
        "",
        "Generated by `python -m evaluation.corridor_widths`; do not edit. Protocol: Table IV's "
        f"(evaluation.table_iv), {attempts} attempts per width, seed {seed}, simulator {sim}; each "
        "course is 2 m of flat, the passage 3 m long, 2 m of flat, 20 s. Failures by outcome "
        f"({', '.join(o for o in OUTCOMES if o != 'success')}) follow each rate.",
        "",
        f"SOLO12 ({robot['collision_model']} collision model, `make measure-widths`): base box "
        f"{robot['base_width_m']:.3f} m, thighs at least {robot['thighs_min_apart_m']:.3f} m apart "
        f"(HAA turned in), legs {robot['haa0']['legs']:.3f} m wide at HAA 0, standing feet "
        f"{robot['stance_feet_apart_m']:.3f} m apart. Table IV's trench is 0.32 m of floor, its bridge "
        "0.42 m wide. The walls and the deck stand at exactly +-w/2 in the engines; the height map the "
        "policies see keeps, on its 0.05 m grid, the vertices with |y| < w/2 level (second column), "
        "so widths with the same count look alike to them.",
    ]
    for kind, title in (("trench", "Trench floor width (m)"), ("bridge", "Bridge top width (m)")):
        if not widths[kind]:
            continue
        header = f"| {title} | level height-map vertices | " + " | ".join(labels) + " |"
        lines += ["", f"## {kind.capitalize()}", "", header, "|---|---|" + "---|" * len(labels)]
        for width in widths[kind]:
            name = course_name(kind, width)
            lines.append(
                f"| {width:.2f} | {vertices[name]} | "
                + " | ".join(cell(results[label][name]) for label in labels)
                + " |"
            )
        mins = [narrowest[label, kind] for label in labels]
        lines.append(
            f"| narrowest with >= {PASS_SHARE:.0%} | | "
            + " | ".join("-" if math.isnan(m) else f"{m:.2f}" for m in mins)
            + " |"
        )
    lines += ["", "## How this was made", "", *provenance_lines(argv, seeds=f"attempt variations {seed}")]
    return lines


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        prog="evaluation.corridor_widths",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--policies", nargs="+", default=list(DEFAULT_POLICIES), help="policy bundle directories")
    p.add_argument("--trench-widths", nargs="*", type=float, default=list(TRENCH_WIDTHS_M), metavar="M")
    p.add_argument("--bridge-widths", nargs="*", type=float, default=list(BRIDGE_WIDTHS_M), metavar="M")
    p.add_argument("--attempts", type=int, default=20, help="attempts per width (Table IV: 10)")
    p.add_argument("--seed", type=int, default=DEFAULT_SEED)
    p.add_argument("--sim", choices=list(SIM_REPORT_KEYS), default="mujoco")
    p.add_argument("--nthread", type=int, default=2, help="MuJoCo rollout threads")
    p.add_argument("--report", type=Path, default=None, help="default reports/corridor_widths_<sim>.md")
    p.add_argument("--no-readme", action="store_true", help="leave reports/README.md as it is")
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    sim_key = SIM_REPORT_KEYS[args.sim]
    args.report = args.report or REPORTS_DIR / f"corridor_widths_{sim_key}.md"
    if args.attempts < 1:
        print("--attempts must be >= 1", file=sys.stderr)
        return 2
    widths = {"trench": sorted(set(args.trench_widths)), "bridge": sorted(set(args.bridge_widths))}
    for kind, kind_widths in widths.items():
        names = [course_name(kind, w) for w in kind_widths]
        if len(set(names)) != len(names):
            print(f"--{kind}-widths: give widths at least 1 cm apart, got {kind_widths}", file=sys.stderr)
            return 2
    labels = [policy_label(p) for p in args.policies]
    if len(set(labels)) != len(labels):
        print(
            f"--policies: two bundles share a directory name ({labels}); the report names columns by it",
            file=sys.stderr,
        )
        return 2
    results: dict[str, dict[str, RowResult]] = {}
    with tempfile.TemporaryDirectory(prefix="corridor_widths_") as tmp:
        try:
            courses = passage_courses(widths, Path(tmp))
        except ValueError as exc:
            print(f"cannot build the courses: {exc}", file=sys.stderr)
            return 2
        vertices = {course.name: level_vertices(course) for course in courses}
        for policy, label in zip(args.policies, labels, strict=True):
            print(f"{label}: {policy}", flush=True)
            try:
                rows = evaluate_bundle(
                    policy,
                    args.sim,
                    [],
                    args.attempts,
                    args.seed,
                    nthread=args.nthread,
                    progress=lambda line: print(line, flush=True) if line.startswith("row=") else None,
                    courses=courses,
                )
            except BundleError as exc:
                print(f"cannot evaluate {policy}: {exc}", file=sys.stderr)
                return 1
            results[label] = {row.row: row for row in rows}
    narrowest = {
        (label, kind): min_pass_width(results[label], kind, widths[kind])
        for label in labels
        for kind in PASSAGES
        if widths[kind]
    }
    robot = measure_widths("primitives")  # the model training and the MuJoCo evaluation collide with
    lines = report_lines(
        results, widths, narrowest, vertices, robot, args.sim, args.attempts, args.seed, argv
    )
    args.report.parent.mkdir(parents=True, exist_ok=True)
    args.report.write_text("\n".join(lines) + "\n")
    print(f"wrote {relative(args.report)}")
    if not args.no_readme and args.report.resolve().is_relative_to(REPORTS_DIR.resolve()):
        update_section(
            f"corridor_widths_{sim_key}",
            f"Narrow passages by width ({args.report.name})",
            [*provenance_lines(argv), f"- policies: {', '.join(relative(p) for p in args.policies)}"],
        )
    figures = " ".join(f"{label}_{kind}_min_width_m={m:.2f}" for (label, kind), m in narrowest.items())
    print(f"sim={args.sim} attempts={args.attempts} {figures}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
