"""cmd_vel courses, run metrics (distance, falls, tracking error) and the tracking plot."""

import math

import numpy as np
import pytest
from solo12_sim.cmd_vel_courses import COURSES, CmdVelCourse
from solo12_sim.run_metrics import (
    RunRecord,
    count_falls,
    path_length_m,
    settled_mask,
    summarise,
)
from solo12_sim.run_plot import terrain_spans, write_tracking_plot


def test_default_course_scales_in_time_not_in_speed():
    nominal = CmdVelCourse("default")
    assert nominal.duration_s == 30.0 and nominal.scale == 1.0
    assert nominal.command_at(0.0) == (0.4, 0.0, 0.0)
    assert nominal.command_at(14.99) == (0.4, 0.0, 0.0)  # forward 0.4 m/s for 15 s
    assert nominal.segment_at(15.0).label == "turn"
    assert nominal.command_at(100.0) == (0.0, 0.0, 0.0)  # past the end: the final stop
    double = CmdVelCourse("default", duration_s=60.0)
    assert double.scale == 2.0 and double.segment_at(29.9).label == "forward"
    assert double.change_times_s() == (30.0, 42.0, 54.0)
    with pytest.raises(KeyError, match="unknown course"):
        CmdVelCourse("moon")
    assert all(segments[-1].command == (0.0, 0.0, 0.0) for segments in COURSES.values())


def test_path_length_ignores_sway_between_half_second_marks():
    t = np.arange(0.0, 10.001, 0.01)
    x = 0.4 * t  # 4 m straight
    y = 0.01 * np.sin(2 * np.pi * 2.0 * t)  # 2 Hz sway of 1 cm: zero at every 0.5 s mark
    assert path_length_m(t, x, y) == pytest.approx(4.0, abs=1e-6)


def test_a_fall_counts_once_until_the_robot_has_recovered():
    t = np.arange(0.0, 6.0, 0.02)
    roll = np.zeros_like(t)
    height = np.full_like(t, 0.22)
    # One fall at t = 1 s: it lies there, the roll flickering across 1 rad and the base bobbing
    # across 0.10 m (what gave falls=6 for one real fall), then it is stood up at t = 3 s.
    lying = (t >= 1.0) & (t < 3.0)
    roll[lying] = 1.0 + 0.05 * np.sign(np.sin(2 * np.pi * 5.0 * t[lying]))
    height[lying] = 0.10 + 0.02 * np.sign(np.cos(2 * np.pi * 3.0 * t[lying]))
    assert count_falls(t, roll, np.zeros_like(t), height) == 1
    # Falling again 0.5 s after it is up: the same episode (not upright for 1 s yet).
    again = roll.copy()
    again[(t >= 3.5) & (t < 3.6)] = 1.3
    assert count_falls(t, again, np.zeros_like(t), height) == 1
    # Falling again 2 s after it is up: a second fall.
    later = roll.copy()
    later[t >= 5.0] = 1.3
    assert count_falls(t, later, np.zeros_like(t), height) == 2
    # Down to the end: once.
    assert count_falls(t, np.where(t > 1.0, 1.5, 0.0), np.zeros_like(t), height) == 1


def test_settled_mask_skips_one_second_after_each_step():
    t = np.array([0.0, 0.5, 1.5, 2.0, 2.5, 3.6])
    assert list(settled_mask(t, np.array([2.5]))) == [False, False, True, True, False, True]


def _walk_record(vx_meas_mps: float) -> RunRecord:
    record = RunRecord()
    for i in range(1001):  # 10 s at 100 Hz, forward then stop at 5 s
        t = i * 0.01
        vx_cmd = 0.4 if t < 5.0 else 0.0
        x = min(t, 5.0) * vx_meas_mps
        record.add(
            t, x, 0.0, 0.2, 0.0, 0.0, (vx_cmd, 0.0, 0.0), (vx_meas_mps if t < 5.0 else 0.0, 0, 0), "flat"
        )
    return record


def test_summary_line_hand_computed():
    summary = summarise(_walk_record(0.3), loop_hz=99.8)
    # 5 s at 0.3 m/s = 1.5 m. Settled samples: t in (1, 5), 399 samples with error 0.1 m/s (the 0.5 s
    # window holds only 0.3 m/s there), and t in (6, 10], 400 samples with error 0 (the window after
    # t = 5.5 holds only the stop). Mean: 0.1 * 399 / 799.
    assert summary.distance_m == pytest.approx(1.5, abs=1e-6)
    assert summary.falls == 0
    assert summary.vx_err_mps == pytest.approx(0.1 * 399 / 799)
    assert summary.yaw_err_radps == 0.0
    assert summary.terrain_classes == ("flat",)
    assert summary.line() == (
        f"distance_m=1.50 falls=0 vx_err_mps={summary.vx_err_mps:.3f} yaw_err_radps=0.000 "
        "loop_hz=99.8 terrain_classes=flat ignored_samples=0 unknown_terrain=0 lost_nodes=none"
    )
    labels = ["classifier_node (rc=-9)", "policy_node (rc=1)", "x" * 5000]
    lost = summarise(_walk_record(0.3), 99.8, labels).line()
    assert lost.endswith(" lost_nodes=classifier_node"), lost


def test_spoofed_topics_do_not_reach_the_summary_line():
    honest = summarise(_walk_record(0.3), loop_hz=99.8)
    record = _walk_record(0.3)
    rng = np.random.default_rng(0)
    for i in range(0, len(record), 3):  # a spoofer's terrain names on every third sample
        record.terrain[i] = "lava" + "".join(rng.choice(list("abcdefgh"), 20))
    record.terrain[500] = "stairs"
    record.meas[200] = (float("nan"), 0.0, 0.0)  # NaN odom twist
    record.meas[210] = (0.0, 0.0, float("inf"))
    record.x_m[300] = 1e9  # odom x = 1e9: finite, not a place
    record.roll_rad[400] = float("nan")
    summary = summarise(record, loop_hz=99.8)
    line = summary.line()
    assert summary.terrain_classes == ("flat", "stairs")
    # 334 spoofed names, two of them on ignored samples (210, 300).
    assert summary.ignored_samples == 4 and summary.unknown_terrain == 332
    assert math.isfinite(summary.vx_err_mps) and summary.vx_err_mps == pytest.approx(
        honest.vx_err_mps, abs=2e-3
    )
    assert summary.distance_m == pytest.approx(honest.distance_m, abs=1e-6)
    assert summary.falls == 0
    assert "terrain_classes=flat+stairs ignored_samples=4 unknown_terrain=332" in line
    assert len(line) < 200


def test_a_record_of_nothing_believable_summarises_to_zeros():
    record = RunRecord()
    record.add(0.0, float("nan"), 0.0, 0.2, 0.0, 0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), "moon")
    summary = summarise(record, loop_hz=0.0)
    assert (summary.distance_m, summary.falls, summary.ignored_samples, summary.terrain_classes) == (
        0.0,
        0,
        1,
        (),
    )


def test_terrain_spans_and_plot(tmp_path):
    t = np.array([0.0, 1.0, 2.0, 3.0])
    assert terrain_spans(t, ["flat", "flat", "trench", "trench"]) == [
        (0.0, 2.0, "flat"),
        (2.0, 3.0, "trench"),
    ]
    path = write_tracking_plot(_walk_record(0.35), tmp_path / "plot.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 10_000
