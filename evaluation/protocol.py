"""The Table IV protocol, ROS-free: attempts per course, their commands, the heading controller.

Each attempt walks a course (solo12_terrain_classifier.courses) from its start pose towards
its goal with the course's reference command (within paper Table V). As in the paper (and in
training's heading mode) the evaluator does not send a fixed yaw rate: a heading controller
turns the base towards a point LOOKAHEAD_M ahead on the course line (the straight line along
+x through the goal), so the robot keeps to the middle of a trench or bridge and ends at the
goal. yaw rate = clip(reference yaw rate + gain * heading error, Table V).

Attempt k of a row gets its own seeded draw (numpy SeedSequence of (seed, row name, k)):
attempt 0 is the course as written; the others move the start pose by up to
START_JITTER_XY_M / START_JITTER_YAW_RAD and scale the reference speed by
COMMAND_SCALE_RANGE (clipped to Table V). The same seed gives the same attempts in both
simulators; where the start pose can't be set (the PyBullet stack resets to the course's
own), `vary_start=False` keeps the start and still varies the command.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass

import numpy as np
from solo12_terrain_classifier.courses import COMMAND_LIMITS, Course

from evaluation.scoring import Goal
from training.commands import CommandRanges, wrap_to_pi

LOOKAHEAD_M = 1.0
# The gain training's heading mode uses (rad/s per rad of heading error).
HEADING_GAIN = CommandRanges().heading_gain
START_JITTER_XY_M = 0.1  # well inside the courses' 0.3 m level start area
START_JITTER_YAW_RAD = 0.2
COMMAND_SCALE_RANGE = (0.8, 1.2)
# The base more than this below the course line's terrain: it dropped off (bridge, strip edge).
OFF_COURSE_DROP_M = 0.3
DEFAULT_SEED = 7


@dataclass(frozen=True)
class AttemptPlan:
    """Where one attempt starts and the reference command it drives."""

    index: int
    start_pose: tuple[float, float, float]  # x (m), y (m), yaw (rad)
    vx_mps: float
    vy_mps: float
    yaw_rate_radps: float  # added to the heading controller's output


def attempt_seed(seed: int, course_name: str, index: int) -> np.random.SeedSequence:
    return np.random.SeedSequence([int(seed), zlib.crc32(course_name.encode()), int(index)])


def plan_attempts(course: Course, attempts: int, seed: int, vary_start: bool = True) -> list[AttemptPlan]:
    """`attempts` seeded variations of the course's start pose and reference command."""
    if attempts < 1:
        raise ValueError(f"attempts must be >= 1, got {attempts}")
    x0, y0, yaw0 = course.start_pose
    ref = course.command
    plans = []
    for k in range(attempts):
        if k == 0:
            plans.append(AttemptPlan(0, (x0, y0, yaw0), ref.vx_mps, ref.vy_mps, ref.yaw_rate_radps))
            continue
        rng = np.random.default_rng(attempt_seed(seed, course.name, k))
        dx, dy = rng.uniform(-START_JITTER_XY_M, START_JITTER_XY_M, 2)
        dyaw = rng.uniform(-START_JITTER_YAW_RAD, START_JITTER_YAW_RAD)
        scale = rng.uniform(*COMMAND_SCALE_RANGE)
        start = (x0 + dx, y0 + dy, yaw0 + dyaw) if vary_start else (x0, y0, yaw0)
        plans.append(
            AttemptPlan(
                k,
                start,
                _clip(ref.vx_mps * scale, COMMAND_LIMITS["vx_mps"]),
                _clip(ref.vy_mps * scale, COMMAND_LIMITS["vy_mps"]),
                ref.yaw_rate_radps,
            )
        )
    return plans


def _clip(value: float, limit: float) -> float:
    return float(np.clip(value, -limit, limit))


def heading_commands(
    course: Course, plans: list[AttemptPlan], base_xy_m: np.ndarray, base_yaw_rad: np.ndarray
) -> np.ndarray:
    """(N, 3) commands vx, vy (m/s), yaw rate (rad/s) for N attempts at their current poses."""
    xy = np.asarray(base_xy_m, dtype=np.float64).reshape(-1, 2)
    yaw = np.asarray(base_yaw_rad, dtype=np.float64).reshape(-1)
    if len(xy) != len(plans) or len(yaw) != len(plans):
        raise ValueError(f"{len(plans)} plans but {len(xy)} positions and {len(yaw)} yaws")
    goal_x, goal_y = course.goal_xy
    # Aim at the course line LOOKAHEAD_M ahead, never beyond the goal.
    aim_x = np.minimum(xy[:, 0] + LOOKAHEAD_M, goal_x)
    aim_x = np.where(aim_x - xy[:, 0] < 1e-3, goal_x, aim_x)
    heading = np.arctan2(goal_y - xy[:, 1], aim_x - xy[:, 0])
    # Unknown poses (NaN) get a zero yaw rate, never a NaN command.
    error = np.nan_to_num(wrap_to_pi(heading - yaw), nan=0.0)
    ref_yaw = np.array([p.yaw_rate_radps for p in plans])
    limit = COMMAND_LIMITS["yaw_rate_radps"]
    cmd = np.empty((len(plans), 3))
    cmd[:, 0] = [p.vx_mps for p in plans]
    cmd[:, 1] = [p.vy_mps for p in plans]
    cmd[:, 2] = np.clip(ref_yaw + HEADING_GAIN * error, -limit, limit)
    return cmd


def goal_of(course: Course) -> Goal:
    return Goal(course.goal_xy, course.goal_radius_m, course.time_limit_s)


def dropped_off_course(course: Course, base_xyz_m: np.ndarray) -> np.ndarray:
    """True where the base dropped below the course line: a fall the height test can't see.

    A robot that fell off the bridge can stand on the low ground at a normal height above
    the terrain under it; against the terrain of the course line it is 2 m too low.
    """
    p = np.asarray(base_xyz_m, dtype=np.float64).reshape(-1, 3)
    line_z = course.field.height_at(p[:, 0], np.full(len(p), course.goal_xy[1]))
    return p[:, 2] < line_z - OFF_COURSE_DROP_M


def left_course(course: Course, base_xyz_m: np.ndarray) -> np.ndarray:
    """True where the base is outside the course's strip: sideways, or past its end.

    A failure of its own ("off_course"), not a fall: a robot that drifts sideways and walks
    past the goal region off the end of the strip is still on its feet.
    """
    p = np.asarray(base_xyz_m, dtype=np.float64).reshape(-1, 3)
    x_min, x_max, y_min, y_max = course.field.bounds_m
    return (p[:, 1] < y_min) | (p[:, 1] > y_max) | (p[:, 0] < x_min) | (p[:, 0] > x_max)
