"""Scoring one evaluation attempt the way the paper does (Sec. V-B).

An attempt succeeds when the robot reaches the course's goal region within
the course's time limit (20 s for one obstacle, 120 s for a continuous course)
without falling and without getting stuck. The scorer sees only a trajectory
of base poses, so the same code scores MuJoCo runs, PyBullet runs through the
ROS stack and scripted motions in the tests. A runner may add its own fall
signal (`external_fall`: dropped below the course, physics diverged, the PD
bridge damping), which counts like a fall seen in the pose, and say where the
robot left the course's strip (`left_course`): a failure of its own,
"off_course", since a robot that walks off the end past the goal has not fallen,
and when the base link touched anything that is not the robot (`base_contact`: a wall,
a stair riser, the ground): "base_contact", the event training ends an episode on
(training.env terminates on the base contact sensor). A robot pressed with its base
against the trench wall's end fails as base_contact, not (6 s later) as stuck.

Every failure is a first event: the earliest sample decides; on the same sample the order
is fell, base_contact, off_course, stuck, success. A robot tipping over usually shows the
tilt or the low base before its base touches the ground, so a fall stays a fall.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# A fall: the base drops this low above the terrain, or tilts this far.
FALL_HEIGHT_ABOVE_TERRAIN_M = 0.08
FALL_TILT_RAD = 1.2
# Stuck: less than this progress towards the goal over this window.
STUCK_WINDOW_S = 6.0
STUCK_MIN_PROGRESS_M = 0.10


@dataclass(frozen=True)
class Trajectory:
    """Base motion sampled over time (N samples)."""

    time_s: np.ndarray  # (N,)
    base_xy_m: np.ndarray  # (N, 2) world
    base_height_above_terrain_m: np.ndarray  # (N,)
    roll_rad: np.ndarray  # (N,)
    pitch_rad: np.ndarray  # (N,)
    external_fall: np.ndarray | None = None  # (N,) bool: the runner saw a fall the pose can't show
    left_course: np.ndarray | None = None  # (N,) bool: the base is outside the course's strip
    base_contact: np.ndarray | None = None  # (N,) bool: the base link touches something not the robot

    def __post_init__(self) -> None:
        n = len(self.time_s)
        shapes = {
            "base_xy_m": (self.base_xy_m.shape, (n, 2)),
            "base_height_above_terrain_m": (self.base_height_above_terrain_m.shape, (n,)),
            "roll_rad": (self.roll_rad.shape, (n,)),
            "pitch_rad": (self.pitch_rad.shape, (n,)),
        }
        for name in ("external_fall", "left_course", "base_contact"):
            mask = getattr(self, name)
            if mask is not None:
                shapes[name] = (mask.shape, (n,))
        for name, (got, want) in shapes.items():
            if got != want:
                raise ValueError(f"trajectory {name} has shape {got}, expected {want}")
        if n < 2:
            raise ValueError("trajectory needs at least two samples")


@dataclass(frozen=True)
class Goal:
    """Where an attempt must get to, and by when."""

    goal_xy_m: tuple[float, float]
    goal_radius_m: float
    time_limit_s: float


@dataclass(frozen=True)
class AttemptResult:
    success: bool
    outcome: str  # one of OUTCOMES
    time_to_goal_s: float | None
    final_distance_to_goal_m: float
    # First sample (s into the attempt, within the time limit) where the base touched anything,
    # whatever the outcome; None if it never did in the samples the runner recorded.
    base_contact_s: float | None = None


# The outcomes score_attempt returns; on the same sample the first of these that happened wins.
EVENT_PRIORITY = ("fell", "base_contact", "off_course", "stuck", "success")
OUTCOMES = ("success", "fell", "base_contact", "off_course", "stuck", "timeout")


def score_attempt(trajectory: Trajectory, goal: Goal) -> AttemptResult:
    """Success, fall, base contact, leaving the course, stuck or time-out, whichever happens first."""
    t = trajectory.time_s - trajectory.time_s[0]
    distance = np.linalg.norm(trajectory.base_xy_m - np.asarray(goal.goal_xy_m), axis=1)
    within = t <= goal.time_limit_s

    fell = (trajectory.base_height_above_terrain_m < FALL_HEIGHT_ABOVE_TERRAIN_M) | (
        np.maximum(np.abs(trajectory.roll_rad), np.abs(trajectory.pitch_rad)) > FALL_TILT_RAD
    )
    if trajectory.external_fall is not None:
        fell = fell | np.asarray(trajectory.external_fall, dtype=bool)
    # NaN poses (diverged physics, lost odometry) can satisfy no test above: they are falls too.
    fell = fell | ~np.isfinite(trajectory.base_height_above_terrain_m) | ~np.isfinite(distance)
    reached = distance <= goal.goal_radius_m
    stuck = _stuck_mask(t, distance)

    left = _mask(trajectory.left_course, len(t))
    touched = _mask(trajectory.base_contact, len(t))
    first = {
        "fell": _first_index(fell & within),
        "base_contact": _first_index(touched & within),
        "off_course": _first_index(left & within),
        "stuck": _first_index(stuck & within),
        "success": _first_index(reached & within),
    }
    contact_index = first["base_contact"]
    contact_s = float(t[contact_index]) if contact_index is not None else None
    events = sorted((i, EVENT_PRIORITY.index(name), name) for name, i in first.items() if i is not None)
    final_distance = float(distance[within][-1])
    if not events:
        return AttemptResult(False, "timeout", None, final_distance, contact_s)
    index, _, outcome = events[0]
    if outcome == "success":
        return AttemptResult(True, "success", float(t[index]), float(distance[index]), contact_s)
    return AttemptResult(False, outcome, None, float(distance[index]), contact_s)


def _mask(values: np.ndarray | None, n: int) -> np.ndarray:
    return np.zeros(n, dtype=bool) if values is None else np.asarray(values, dtype=bool)


def score_if_decided(trajectory: Trajectory, goal: Goal) -> AttemptResult | None:
    """The final result once it can no longer change, else None (the attempt must go on).

    Success, fall, base contact, leaving the course and stuck are first events, so a prefix that
    shows one has its final outcome; without one, the outcome is known only once the time limit
    has passed.
    """
    result = score_attempt(trajectory, goal)
    elapsed_s = trajectory.time_s[-1] - trajectory.time_s[0]
    if result.outcome != "timeout" or elapsed_s >= goal.time_limit_s:
        return result
    return None


def _stuck_mask(t: np.ndarray, distance: np.ndarray) -> np.ndarray:
    """True at samples where the last STUCK_WINDOW_S brought < STUCK_MIN_PROGRESS_M closer."""
    earlier = np.searchsorted(t, t - STUCK_WINDOW_S, side="left")
    full_window = t >= STUCK_WINDOW_S
    progress = distance[earlier] - distance
    return full_window & (progress < STUCK_MIN_PROGRESS_M)


def _first_index(mask: np.ndarray) -> int | None:
    hits = np.flatnonzero(mask)
    return int(hits[0]) if hits.size else None


def success_rate(results: list[AttemptResult]) -> float:
    if not results:
        raise ValueError("no attempts to score")
    return sum(r.success for r in results) / len(results)
