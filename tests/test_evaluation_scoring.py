"""The Table IV scorer on hand-made trajectories."""

import numpy as np
import pytest

from evaluation.scoring import Goal, Trajectory, score_attempt, score_if_decided, success_rate

DT = 0.05
GOAL = Goal(goal_xy_m=(4.0, 0.0), goal_radius_m=0.5, time_limit_s=20.0)


def _trajectory(xy, height=0.2, roll=0.0, pitch=0.0):
    xy = np.asarray(xy, dtype=float)
    n = len(xy)
    return Trajectory(
        time_s=np.arange(n) * DT,
        base_xy_m=xy,
        base_height_above_terrain_m=np.broadcast_to(np.asarray(height, dtype=float), (n,)).copy(),
        roll_rad=np.broadcast_to(np.asarray(roll, dtype=float), (n,)).copy(),
        pitch_rad=np.broadcast_to(np.asarray(pitch, dtype=float), (n,)).copy(),
    )


def _walk(speed_mps, duration_s):
    t = np.arange(int(duration_s / DT)) * DT
    return np.stack([speed_mps * t, np.zeros_like(t)], axis=1)


def test_standing_still_is_stuck_not_success():
    result = score_attempt(_trajectory(np.zeros((400, 2))), GOAL)
    assert not result.success
    assert result.outcome == "stuck"


def test_standing_still_at_the_goal_is_success():
    result = score_attempt(_trajectory(np.full((400, 2), [4.0, 0.0])), GOAL)
    assert result.success
    assert result.time_to_goal_s == 0.0


def test_scripted_walk_reaches_goal():
    # 0.4 m/s from x=0: the goal circle (r 0.5 around x=4) is entered at x=3.5, t = 8.75 s.
    result = score_attempt(_trajectory(_walk(0.4, 20.0)), GOAL)
    assert result.success
    assert result.time_to_goal_s == pytest.approx(8.75, abs=DT)


def test_too_slow_is_a_failure():
    # 0.15 m/s reaches only 3.0 m in 20 s; progress 0.9 m per 6 s is not stuck, so: timeout.
    result = score_attempt(_trajectory(_walk(0.15, 25.0)), GOAL)
    assert not result.success
    assert result.outcome == "timeout"


def test_a_fall_before_the_goal_is_a_failure():
    xy = _walk(0.4, 20.0)
    height = np.full(len(xy), 0.2)
    height[100:] = 0.03  # body on the ground at t = 5 s
    result = score_attempt(_trajectory(xy, height=height), GOAL)
    assert not result.success
    assert result.outcome == "fell"


def test_tipping_over_is_a_fall():
    xy = _walk(0.4, 20.0)
    roll = np.zeros(len(xy))
    roll[60:] = 2.0
    assert score_attempt(_trajectory(xy, roll=roll), GOAL).outcome == "fell"


def test_success_rate_counts_successes():
    walk = score_attempt(_trajectory(_walk(0.4, 20.0)), GOAL)
    still = score_attempt(_trajectory(np.zeros((400, 2))), GOAL)
    assert success_rate([walk, still, walk, walk]) == 0.75


def test_bad_trajectory_shape_is_rejected():
    with pytest.raises(ValueError, match="base_xy_m"):
        Trajectory(np.arange(3.0), np.zeros((3, 3)), np.zeros(3), np.zeros(3), np.zeros(3))


def test_an_external_fall_signal_is_a_fall():
    # The pose looks fine (e.g. standing on the low ground after dropping off the bridge),
    # but the runner flagged a fall at t = 2 s: a failure even though the goal comes later.
    xy = _walk(0.4, 20.0)
    flag = np.zeros(len(xy), dtype=bool)
    flag[40:] = True
    t = _trajectory(xy)
    flagged = Trajectory(t.time_s, t.base_xy_m, t.base_height_above_terrain_m, t.roll_rad, t.pitch_rad, flag)
    result = score_attempt(flagged, GOAL)
    assert result.outcome == "fell"


def test_a_nan_pose_is_a_fall():
    xy = _walk(0.4, 20.0)
    xy[50:] = np.nan  # lost odometry / diverged physics from t = 2.5 s
    assert score_attempt(_trajectory(xy), GOAL).outcome == "fell"


def test_external_fall_shape_is_checked():
    with pytest.raises(ValueError, match="external_fall"):
        Trajectory(np.arange(3.0), np.zeros((3, 2)), np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(4))


def test_score_if_decided_waits_for_an_event_or_the_time_limit():
    # 0.4 m/s: after 5 s (x = 2 m) nothing has happened yet -> undecided; the full walk succeeds.
    assert score_if_decided(_trajectory(_walk(0.4, 5.0)), GOAL) is None
    assert score_if_decided(_trajectory(_walk(0.4, 20.0)), GOAL).success
    # Standing still for 7 s is already final: stuck after the 6 s window.
    assert score_if_decided(_trajectory(np.zeros((140, 2))), GOAL).outcome == "stuck"
    # 0.15 m/s never reaches the goal; once 20 s have passed the time-out is final.
    assert score_if_decided(_trajectory(_walk(0.15, 21.0)), GOAL).outcome == "timeout"


def test_walking_past_the_goal_off_the_strip_is_off_course_not_a_fall():
    # Drifts 0.6 m sideways (misses the 0.5 m goal circle) and walks on off the strip's end.
    xy = _walk(0.4, 20.0)
    xy[:, 1] = -0.6
    left = xy[:, 0] > 5.0
    t = _trajectory(xy)
    drifted = Trajectory(
        t.time_s, t.base_xy_m, t.base_height_above_terrain_m, t.roll_rad, t.pitch_rad, left_course=left
    )
    result = score_attempt(drifted, GOAL)
    assert result.outcome == "off_course" and not result.success
    assert result.time_to_goal_s is None


def test_left_course_mask_must_match_the_samples():
    t = _trajectory(_walk(0.4, 2.0))
    with pytest.raises(ValueError, match="left_course"):
        Trajectory(
            t.time_s,
            t.base_xy_m,
            t.base_height_above_terrain_m,
            t.roll_rad,
            t.pitch_rad,
            left_course=np.zeros(3, dtype=bool),
        )


def _with_contact(trajectory, contact):
    t = trajectory
    return Trajectory(
        t.time_s,
        t.base_xy_m,
        t.base_height_above_terrain_m,
        t.roll_rad,
        t.pitch_rad,
        t.external_fall,
        t.left_course,
        base_contact=contact,
    )


def test_base_against_a_wall_is_base_contact_not_stuck():
    # Walks 1 m, then stands pressed against a wall with its base from t = 2.5 s on: without the
    # contact signal this would be "stuck" once the 6 s window has passed.
    xy = np.minimum(_walk(0.4, 20.0), 1.0)
    xy[:, 1] = 0.0
    contact = np.zeros(len(xy), dtype=bool)
    contact[50:] = True
    assert score_attempt(_trajectory(xy), GOAL).outcome == "stuck"
    result = score_attempt(_with_contact(_trajectory(xy), contact), GOAL)
    assert result.outcome == "base_contact" and not result.success
    assert result.base_contact_s == pytest.approx(2.5)
    assert result.final_distance_to_goal_m == pytest.approx(3.0)
    # A first event: once touched, it is decided, whatever happens later.
    assert score_if_decided(_with_contact(_trajectory(xy[:60]), contact[:60]), GOAL).outcome == "base_contact"


def test_a_short_touch_on_the_way_fails_the_attempt_even_if_the_goal_comes_later():
    xy = _walk(0.4, 20.0)
    contact = np.zeros(len(xy), dtype=bool)
    contact[100] = True  # one sample, at t = 5 s; the goal is reached at 8.75 s
    result = score_attempt(_with_contact(_trajectory(xy), contact), GOAL)
    assert result.outcome == "base_contact" and result.time_to_goal_s is None


def test_first_event_decides_between_base_contact_and_the_others():
    xy = _walk(0.4, 20.0)
    height = np.full(len(xy), 0.2)
    height[60:] = 0.03  # fell at t = 3 s
    contact = np.zeros(len(xy), dtype=bool)
    contact[80:] = True  # lying on its back, the base touches at t = 4 s
    fell_first = score_attempt(_with_contact(_trajectory(xy, height=height), contact), GOAL)
    assert fell_first.outcome == "fell"
    assert fell_first.base_contact_s == pytest.approx(4.0)  # reported, though the fall decided
    # The same sample: a fall stays a fall (EVENT_PRIORITY); a touch after the goal is a success.
    same = np.zeros(len(xy), dtype=bool)
    same[60:] = True
    assert score_attempt(_with_contact(_trajectory(xy, height=height), same), GOAL).outcome == "fell"
    late = np.zeros(len(xy), dtype=bool)
    late[-5:] = True
    walked = score_attempt(_with_contact(_trajectory(xy), late), GOAL)
    assert walked.success and walked.base_contact_s is not None
    assert score_attempt(_trajectory(xy), GOAL).base_contact_s is None


def test_base_contact_mask_must_match_the_samples():
    with pytest.raises(ValueError, match="base_contact"):
        _with_contact(_trajectory(_walk(0.4, 2.0)), np.zeros(3, dtype=bool))
