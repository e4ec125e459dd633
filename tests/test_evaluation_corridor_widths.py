"""evaluation.corridor_widths: the passage courses it builds, how it reads a sweep, one real run."""

import math
from types import SimpleNamespace

import pytest

from evaluation import corridor_widths as cw
from evaluation.results import RowResult


def test_a_passage_course_is_the_trench_bridge_rows_format_with_faces_at_half_the_width(tmp_path):
    trench, bridge = cw.passage_courses({"trench": [0.30], "bridge": [0.38]}, tmp_path)
    assert (trench.name, bridge.name) == ("trench_0.30", "bridge_0.38")
    for course in (trench, bridge):
        assert course.time_limit_s == 20.0 and course.goal_xy == (6.5, 0.0)
        assert course.start_pose == (1.0, 0.0, 0.0)
        assert [s.type for s in course.segments] == ["flat", course.name.split("_")[0], "flat"]

    # The walls' inner faces and the deck's edges stand at exactly +-w/2 in the engines.
    def y_faces(box):
        return box.center_m[1] - box.half_size_m[1], box.center_m[1] + box.half_size_m[1]

    walls = [y_faces(b) for b in trench.boxes if b.center_m[2] + b.half_size_m[2] > 0.5]
    assert sorted(min(abs(lo), abs(hi)) for lo, hi in walls) == pytest.approx([0.15, 0.15])
    decks = [y_faces(b) for b in bridge.boxes if b.center_m[2] - b.half_size_m[2] < -1.0]
    assert decks == [pytest.approx((-0.19, 0.19))]


def test_the_height_map_sees_a_passage_in_steps_of_two_vertices(tmp_path):
    trenches = cw.passage_courses({"trench": [0.26, 0.30, 0.32, 0.40, 0.42], "bridge": []}, tmp_path)
    assert [cw.level_vertices(c) for c in trenches] == [5, 5, 7, 7, 9]


@pytest.mark.parametrize(
    "kind,width", [("ditch", 0.3), ("trench", 0.0), ("bridge", -0.4), ("trench", math.nan)]
)
def test_nonsense_passages_are_refused_by_name(kind, width):
    with pytest.raises(ValueError, match="passage|width"):
        cw.passage_course_yaml(kind, width)


def _row(name: str, outcomes: list[str]) -> RowResult:
    # Only the outcomes count here: stand-ins for the AttemptRecords a run makes.
    return RowResult(
        row=name, course=name, sim="mujoco", attempts=[SimpleNamespace(outcome=o) for o in outcomes]
    )


def test_the_narrowest_width_needs_nine_in_ten_attempts_and_says_nan_when_none_passed():
    rows = {
        "trench_0.28": _row("trench_0.28", ["base_contact"] * 4),
        "trench_0.30": _row("trench_0.30", ["success", "success", "stuck", "base_contact"]),
        "trench_0.32": _row("trench_0.32", ["success"] * 9 + ["fell"]),
        "bridge_0.30": _row("bridge_0.30", ["fell", "success", "fell", "fell"]),
    }
    assert cw.min_pass_width(rows, "trench", [0.28, 0.30, 0.32]) == 0.32
    assert math.isnan(cw.min_pass_width(rows, "bridge", [0.30]))
    assert cw.cell(rows["trench_0.30"]) == "50% (2/4): base_contact 1, stuck 1"


def test_a_sweep_runs_the_table_iv_protocol_and_ends_with_its_figures(tmp_path, capsys):
    report = tmp_path / "widths.md"
    argv = ["--policies", "policies/solo12_adaptive", "--trench-widths", "0.20", "--bridge-widths"]
    argv += ["--attempts", "1", "--report", str(report), "--no-readme", "--nthread", "1"]
    assert cw.main(argv) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    # 0.20 m is narrower than the thighs can get (0.255 m): no policy can pass it.
    assert last == "sim=mujoco attempts=1 adaptive_trench_min_width_m=nan"
    text = report.read_text()
    assert "| 0.20 | 3 | 0% (0/1): " in text  # 3 level vertices: |y| < 0.10 m on the 0.05 m grid
    assert "thighs at least 0.255 m apart" in text


def test_a_missing_bundle_is_a_clear_error_not_a_report(tmp_path, capsys):
    report = tmp_path / "widths.md"
    argv = [
        "--policies",
        str(tmp_path / "nope"),
        "--trench-widths",
        "0.3",
        "--bridge-widths",
        "--report",
        str(report),
    ]
    assert cw.main(argv + ["--no-readme"]) == 1
    assert "cannot evaluate" in capsys.readouterr().err
    assert not report.exists()


def test_widths_closer_than_a_centimetre_are_refused_not_merged(tmp_path, capsys):
    argv = ["--trench-widths", "0.32", "0.321", "--bridge-widths", "--report", str(tmp_path / "w.md")]
    assert cw.main(argv + ["--no-readme"]) == 2
    assert "1 cm apart" in capsys.readouterr().err
