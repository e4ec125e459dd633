"""The Table IV protocol on the real courses: attempts, heading controller, scripted motions scored."""

import math

import numpy as np
import pytest
from solo12_terrain_classifier.courses import COMMAND_LIMITS, load_course

from evaluation.paper_reference import TABLE_IV_ROWS
from evaluation.protocol import (
    COMMAND_SCALE_RANGE,
    START_JITTER_XY_M,
    START_JITTER_YAW_RAD,
    dropped_off_course,
    goal_of,
    heading_commands,
    left_course,
    plan_attempts,
)
from evaluation.scoring import Trajectory, score_attempt, success_rate

DT = 0.02  # 50 Hz, as the PyBullet runner samples


@pytest.fixture(scope="module")
def courses():
    return {row.key: load_course(row.course) for row in TABLE_IV_ROWS}


def _scripted(course, speed_mps, duration_s, height_m=0.2):
    """Base moving along the course line from the start towards the goal at speed_mps."""
    t = np.arange(int(duration_s / DT)) * DT
    x0, y0, _ = course.start_pose
    gx, gy = course.goal_xy
    direction = np.array([gx - x0, gy - y0]) / math.hypot(gx - x0, gy - y0)
    xy = np.array([x0, y0]) + speed_mps * t[:, None] * direction
    n = len(t)
    return Trajectory(t, xy, np.full(n, height_m), np.zeros(n), np.zeros(n))


def test_every_row_has_its_course():
    assert [r.key for r in TABLE_IV_ROWS] == [
        "planar",
        "planar_obstacles",
        "inclines_stairs",
        "trench_bridge",
        "all_but_inclines",
        "all",
    ]
    for row in TABLE_IV_ROWS:
        assert load_course(row.course).name == row.course


def test_a_robot_that_never_moves_scores_zero_on_every_row(courses):
    for key, course in courses.items():
        n = int(course.time_limit_s / DT)
        still = Trajectory(
            np.arange(n) * DT,
            np.tile(course.start_pose[:2], (n, 1)),
            np.full(n, 0.2),
            np.zeros(n),
            np.zeros(n),
        )
        result = score_attempt(still, goal_of(course))
        assert result.outcome == "stuck", key
        assert success_rate([result] * 10) == 0.0


def test_scripted_walk_along_each_course_reaches_the_goal(courses):
    for key, course in courses.items():
        result = score_attempt(_scripted(course, 0.5, course.time_limit_s), goal_of(course))
        assert result.success, key
    # planar: 6 m to the goal centre, radius 0.75 m -> entered after 5.25 m, at 0.5 m/s t = 10.5 s.
    planar = score_attempt(_scripted(courses["planar"], 0.5, 20.0), goal_of(courses["planar"]))
    assert planar.time_to_goal_s == pytest.approx(10.5, abs=DT)


def test_the_same_walk_too_slow_for_one_obstacle_is_a_failure(courses):
    # trench_bridge: 9.0 m to enter the goal circle in 40 s needs > 0.225 m/s; 0.2 m/s only makes 8 m.
    course = courses["trench_bridge"]
    result = score_attempt(_scripted(course, 0.2, 45.0), goal_of(course))
    assert not result.success
    assert result.outcome == "timeout"


def test_a_fall_on_the_course_is_a_failure(courses):
    course = courses["all"]
    walk = _scripted(course, 0.5, 120.0)
    height = walk.base_height_above_terrain_m.copy()
    height[int(30.0 / DT) :] = 0.04  # body on the ground at t = 30 s, then dragged to the goal
    fallen = Trajectory(walk.time_s, walk.base_xy_m, height, walk.roll_rad, walk.pitch_rad)
    result = score_attempt(fallen, goal_of(course))
    assert result.outcome == "fell"


def test_dropping_off_the_bridge_is_a_fall_and_leaving_the_strip_is_off_course(courses):
    course = courses["trench_bridge"]  # bridge from x = 6.5 to 9.5 m, 2 m drop beside it
    on_bridge = np.array([8.0, 0.0, 0.2])
    below_bridge = np.array([8.0, 1.0, -2.0 + 0.2])  # standing on the low ground, 0.2 m above it
    off_the_strip = np.array([3.0, 2.5, 0.2])  # the strip is 4 m wide: |y| <= 2 m
    past_the_end = np.array([course.field.bounds_m[1] + 0.1, 0.0, 0.2])
    poses = np.stack([on_bridge, below_bridge, off_the_strip, past_the_end])
    assert dropped_off_course(course, poses).tolist() == [False, True, False, False]
    assert left_course(course, poses).tolist() == [False, False, True, True]


def test_attempt_plans_are_seeded_and_stay_within_the_protocol(courses):
    course = courses["planar"]
    plans = plan_attempts(course, 10, seed=3)
    again = plan_attempts(course, 10, seed=3)
    other = plan_attempts(course, 10, seed=4)
    assert plans == again
    assert plans[1:] != other[1:]
    x0, y0, yaw0 = course.start_pose
    ref = course.command
    assert plans[0].start_pose == course.start_pose and plans[0].vx_mps == ref.vx_mps
    for p in plans:
        assert abs(p.start_pose[0] - x0) <= START_JITTER_XY_M
        assert abs(p.start_pose[1] - y0) <= START_JITTER_XY_M
        assert abs(p.start_pose[2] - yaw0) <= START_JITTER_YAW_RAD
        lo, hi = COMMAND_SCALE_RANGE
        assert lo * ref.vx_mps - 1e-12 <= p.vx_mps <= min(hi * ref.vx_mps, COMMAND_LIMITS["vx_mps"]) + 1e-12
    assert len({p.start_pose for p in plans}) == 10
    fixed = plan_attempts(course, 10, seed=3, vary_start=False)
    assert all(p.start_pose == course.start_pose for p in fixed)
    assert [p.vx_mps for p in fixed] == [p.vx_mps for p in plans]
    with pytest.raises(ValueError):
        plan_attempts(course, 0, seed=3)


def test_heading_controller_turns_towards_the_course_line(courses):
    course = courses["planar"]  # goal (7, 0)
    plans = plan_attempts(course, 4, seed=0, vary_start=False)
    xy = np.array([[1.0, 0.5], [6.5, 0.0], [1.0, 0.0], [np.nan, np.nan]])
    yaw = np.array([0.0, 0.0, math.pi / 2, 0.0])
    cmd = heading_commands(course, plans, xy, yaw)
    # (1, 0.5): aim at (2, 0): heading atan2(-0.5, 1) = -0.4636 rad; 0.5 rad/s per rad -> -0.2318.
    assert cmd[0, 2] == pytest.approx(0.5 * math.atan2(-0.5, 1.0), abs=1e-9)
    # (6.5, 0): the aim point stops at the goal (7, 0), straight ahead: no turn.
    assert cmd[1, 2] == pytest.approx(0.0, abs=1e-12)
    # Facing +y at the start: error -pi/2 -> -0.785 rad/s, clipped to Table V -0.65.
    assert cmd[2, 2] == pytest.approx(-COMMAND_LIMITS["yaw_rate_radps"])
    # Unknown pose: no turn, never NaN; speeds are the plans' references.
    assert cmd[3, 2] == 0.0
    assert np.all(np.isfinite(cmd))
    assert cmd[:, 0].tolist() == [p.vx_mps for p in plans]
