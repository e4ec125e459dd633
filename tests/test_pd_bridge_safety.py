"""safety.SafetyStateMachine: every request rule, every fault, on a hand-driven clock (seconds)."""

import math

import numpy as np
import pytest
from solo12_description import constants as C
from solo12_pd_bridge.safety import SafetyConfig, SafetyStateMachine, State, roll_pitch_from_quat_xyzw

NAMES = list(C.JOINT_NAMES)
UPRIGHT = (0.0, 0.0, 0.0, 1.0)
LYING = np.array([0.0, 1.5, -3.0] * 4)  # a folded pose, inside the limits
ZERO_GYRO = (0.0, 0.0, 0.0)


def feed_sensors(sm: SafetyStateMachine, now_s: float, q=LYING, quat=UPRIGHT) -> None:
    assert sm.on_joint_state(now_s, NAMES, q, np.zeros(12)) is None
    assert sm.on_imu(now_s, quat, ZERO_GYRO) is None


def standing_machine(now_s: float = 0.0) -> SafetyStateMachine:
    """A machine that stood up from LYING at now_s and reached `standing` at now_s + 1.5."""
    sm = SafetyStateMachine()
    feed_sensors(sm, now_s)
    assert sm.request("stand_up", now_s)[0]
    t = now_s
    while t < now_s + 1.5:
        t = round(t + 0.005, 6)
        feed_sensors(sm, t)
        sm.step(t)
    assert sm.state is State.STANDING
    return sm


def walking_machine(target=C.NOMINAL_JOINT_POS) -> tuple[SafetyStateMachine, float]:
    sm = standing_machine()
    t = 1.5
    assert sm.on_targets(t, NAMES, target) is None
    accepted, message = sm.request("walk", t)
    assert accepted, message
    return sm, t


def test_starts_passive_with_free_joints():
    sm = SafetyStateMachine()
    assert sm.state is State.PASSIVE
    assert sm.step(0.0).is_passive()
    # No sensors in passive is no fault: nothing to protect.
    assert sm.step(10.0).is_passive() and sm.state is State.PASSIVE


def test_stand_up_needs_fresh_joint_states_imu_and_an_upright_base():
    sm = SafetyStateMachine()
    accepted, message = sm.request("stand_up", 0.0)
    assert not accepted and "joint_states stale (never received" in message
    sm.on_joint_state(0.0, NAMES, LYING, np.zeros(12))
    accepted, message = sm.request("stand_up", 0.0)
    assert not accepted and "imu stale" in message
    # Lying on its side: roll 1.2 rad > 1.0 limit. quat for a rotation about x = (sin(r/2), 0, 0, cos(r/2))
    sm.on_imu(0.0, (math.sin(0.6), 0.0, 0.0, math.cos(0.6)), ZERO_GYRO)
    accepted, message = sm.request("stand_up", 0.0)
    assert not accepted and "tilt: roll +1.20" in message
    assert sm.state is State.PASSIVE


def test_stand_up_interpolates_from_measured_pose_to_nominal_with_standup_gains():
    sm = SafetyStateMachine()
    feed_sensors(sm, 10.0)
    assert sm.request("stand_up", 10.0) == (True, "passive -> standing_up")
    feed_sensors(sm, 10.75)
    cmd = sm.step(10.75)  # half of 1.5 s: q_ref = (LYING + NOMINAL) / 2
    assert sm.state is State.STANDING_UP
    # FL: LYING (0, 1.5, -3.0), NOMINAL (0.3, 0.9, -1.64) -> (0.15, 1.2, -2.32)
    np.testing.assert_allclose(cmd.q_ref[:3], [0.15, 1.2, -2.32])
    np.testing.assert_array_equal(cmd.kp, C.STANDUP_KP_NM_PER_RAD)
    np.testing.assert_array_equal(cmd.kd, C.STANDUP_KD_NM_S_PER_RAD)
    feed_sensors(sm, 11.5)
    cmd = sm.step(11.5)
    assert sm.state is State.STANDING
    assert sm.transitions[-1].reason == "stand-up complete"
    np.testing.assert_allclose(cmd.q_ref, C.NOMINAL_JOINT_POS)
    np.testing.assert_array_equal(cmd.kp, C.STANDUP_KP_NM_PER_RAD)


def test_walk_only_from_standing_and_only_with_fresh_targets():
    sm = SafetyStateMachine()
    accepted, message = sm.request("walk", 0.0)
    assert not accepted and "walk only from standing (state is passive)" in message
    sm = standing_machine()
    accepted, message = sm.request("walk", 1.5)
    assert not accepted and "no fresh joint_targets (never received)" in message
    sm.on_targets(1.40, NAMES, C.NOMINAL_JOINT_POS)  # 100 ms old at 1.5 s: stale
    assert not sm.request("walk", 1.5)[0]
    sm.on_targets(1.49, NAMES, C.NOMINAL_JOINT_POS)
    assert sm.request("walk", 1.5) == (True, "standing -> walking")
    assert sm.request("walk", 1.5) == (True, "already walking")


def test_walking_forwards_targets_clipped_to_limits_with_policy_gains():
    sm, t = walking_machine()
    target = C.NOMINAL_JOINT_POS.copy()
    target[0] = 1.5  # FL_HAA beyond its +1.2 rad limit (1.2 rad from 0.3: within the rate limit)
    target[2] = -1.0
    t += 0.01
    assert sm.on_targets(t, NAMES, target) is None
    feed_sensors(sm, t)
    cmd = sm.step(t)
    assert cmd.q_ref[0] == pytest.approx(1.2)
    assert cmd.q_ref[2] == pytest.approx(-1.0)
    np.testing.assert_array_equal(cmd.kp, C.KP_NM_PER_RAD)
    np.testing.assert_array_equal(cmd.kd, C.KD_NM_S_PER_RAD)
    np.testing.assert_array_equal(cmd.tau_ff, 0.0)


def test_targets_map_by_name_in_any_order():
    sm, t = walking_machine()
    target = C.NOMINAL_JOINT_POS + 0.01 * np.arange(12)
    order = [5, 0, 11, 3, 7, 1, 9, 2, 10, 4, 8, 6]
    assert sm.on_targets(t, [NAMES[i] for i in order], target[order]) is None
    feed_sensors(sm, t)
    np.testing.assert_allclose(sm.step(t).q_ref, target)


def test_stale_targets_while_walking_latch_damping():
    sm, t = walking_machine()  # last target at 1.5 s
    feed_sensors(sm, 1.549)
    sm.step(1.549)  # 49 ms: still fine
    assert sm.state is State.WALKING
    feed_sensors(sm, 1.551)
    cmd = sm.step(1.551)  # 51 ms > 50 ms
    assert sm.state is State.DAMPING
    assert sm.last_fault.startswith("joint_targets stale (51 ms old > 50 ms)")
    np.testing.assert_array_equal(cmd.kp, 0.0)
    np.testing.assert_array_equal(cmd.kd, C.SAFETY_KD_NM_S_PER_RAD)
    # Latched: fresh targets do not bring walking back, nor does a walk request.
    sm.on_targets(1.56, NAMES, C.NOMINAL_JOINT_POS)
    feed_sensors(sm, 1.56)
    sm.step(1.56)
    assert sm.state is State.DAMPING
    assert not sm.request("walk", 1.56)[0]


@pytest.mark.parametrize("state_name", ["standing_up", "standing", "walking"])
def test_stale_joint_states_in_every_active_state_latch_damping(state_name):
    if state_name == "standing_up":
        sm = SafetyStateMachine()
        feed_sensors(sm, 0.0)
        sm.request("stand_up", 0.0)
        t = 0.0
    elif state_name == "standing":
        sm, t = standing_machine(), 1.5
    else:
        sm, t = walking_machine()
    assert sm.state.value == state_name
    sm.on_imu(t + 0.021, UPRIGHT, ZERO_GYRO)
    sm.on_targets(t + 0.021, NAMES, C.NOMINAL_JOINT_POS)
    sm.step(t + 0.019)
    assert sm.state.value == state_name  # 19 ms: fine
    sm.step(t + 0.021)  # 21 ms > 20 ms
    assert sm.state is State.DAMPING
    assert sm.last_fault.startswith("joint_states stale (21 ms old > 20 ms)")


def test_stale_imu_latches_damping():
    sm = standing_machine()  # imu last at 1.5 s
    for t in (1.505, 1.51, 1.515, 1.52, 1.525, 1.53, 1.535, 1.54, 1.545, 1.549):
        sm.on_joint_state(t, NAMES, C.NOMINAL_JOINT_POS, np.zeros(12))
        sm.step(t)
    assert sm.state is State.STANDING  # 49 ms
    sm.on_joint_state(1.552, NAMES, C.NOMINAL_JOINT_POS, np.zeros(12))
    sm.step(1.552)  # 52 ms > 50 ms
    assert sm.state is State.DAMPING
    assert sm.last_fault == "imu stale (52 ms old > 50 ms)"


def test_a_late_step_does_not_blame_inputs_that_may_wait_unread():
    # The bridge itself slept 100 ms (step due at 1.505 s ran at 1.6 s): joint states sent
    # meanwhile may sit in its queue, so this one check allows the 95 ms of oversleep.
    sm = standing_machine()  # last step and sensors at 1.5 s
    sm.step(1.6)
    assert sm.state is State.STANDING
    feed_sensors(sm, 1.601)  # the queued messages are read right after
    sm.step(1.605)
    assert sm.state is State.STANDING
    # Had nothing come, the next on-time step catches it: one step later, never missed.
    sm = standing_machine()
    sm.step(1.6)
    sm.step(1.605)
    assert sm.state is State.DAMPING
    assert sm.last_fault.startswith("joint_states stale (105 ms old > 20 ms)")


@pytest.mark.parametrize("axis", [0, 1])
def test_tilt_beyond_limit_latches_damping(axis):
    sm, t = walking_machine()
    t += 0.005
    quat = [0.0, 0.0, 0.0, math.cos(0.55)]
    quat[axis] = -math.sin(0.55)  # -1.1 rad about x (roll) or y (pitch)
    sm.on_targets(t, NAMES, C.NOMINAL_JOINT_POS)
    sm.on_joint_state(t, NAMES, C.NOMINAL_JOINT_POS, np.zeros(12))
    sm.on_imu(t, quat, ZERO_GYRO)
    sm.step(t)
    assert sm.state is State.DAMPING
    expected = "roll -1.10 rad, pitch +0.00" if axis == 0 else "roll +0.00 rad, pitch -1.10"
    assert expected in sm.last_fault


def test_bad_targets_are_rejected_never_forwarded_and_persisting_ones_latch_damping():
    sm, t = walking_machine()
    good = C.NOMINAL_JOINT_POS + 0.05
    t += 0.01
    sm.on_targets(t, NAMES, good)
    nan_target = good.copy()
    nan_target[4] = math.nan
    bad_messages = [
        (NAMES, nan_target, "position: non-finite value for ['FR_HFE']"),
        ([*NAMES, "EXTRA_HAA"], [*good, 0.0], "expected 12 joint names, got 13"),
        ([*NAMES[:11], "FL_HIP"], good, "unknown joint name(s) ['FL_HIP']"),
        (NAMES, good[:11], "position: expected 12 values, got 11"),
    ]
    for names, position, reason in bad_messages:
        t += 0.01
        assert sm.on_targets(t, names, position) == reason
        feed_sensors(sm, t)
        cmd = sm.step(t)
        assert sm.state is State.WALKING
        np.testing.assert_allclose(cmd.q_ref, good)  # the last good target, not the bad one
    assert sm.rejected_counts["joint_targets"] == 4
    # Only bad targets since 1.51 s: at 1.559 s the good one is 49 ms old (still walking); at 1.562 s stale.
    feed_sensors(sm, 1.559)
    sm.step(1.559)
    assert sm.state is State.WALKING
    feed_sensors(sm, 1.562)
    sm.step(1.562)
    assert sm.state is State.DAMPING
    assert "last rejected joint_targets: position: expected 12 values, got 11" in sm.last_fault


def test_bad_joint_states_and_imu_are_rejected():
    sm = SafetyStateMachine()
    q = C.NOMINAL_JOINT_POS.copy()
    q[0] = math.inf
    assert sm.on_joint_state(0.0, NAMES, q, np.zeros(12)) == "position: non-finite value for ['FL_HAA']"
    nominal = C.NOMINAL_JOINT_POS
    assert sm.on_joint_state(0.0, NAMES, nominal, np.zeros(11)).startswith("velocity: expected 12")
    assert sm.on_joint_state(0.0, [*NAMES[:11], "FL_HAA"], q, np.zeros(12)).startswith("duplicate joint name")
    assert sm.on_imu(0.0, (0.0, 0.0, 0.0, 0.0), ZERO_GYRO).startswith("orientation is not a unit quaternion")
    assert sm.on_imu(0.0, (0.0, 0.0, 0.0, math.nan), ZERO_GYRO).startswith("non-finite orientation")
    assert sm.on_imu(0.0, UPRIGHT, (0.0, 0.0)).startswith("expected 4 + 3 values")
    # None of them counts as fresh: stand-up stays refused.
    assert not sm.request("stand_up", 0.0)[0]
    assert sm.rejected_counts == {"joint_states": 3, "imu": 3, "joint_targets": 0}


def test_damp_from_any_state_and_the_operator_reset_from_damping():
    sm, t = walking_machine()
    assert sm.request("damp", t) == (True, "walking -> damping")
    assert sm.request("damp", t) == (True, "already damping")
    assert sm.state is State.DAMPING
    # stand_up from damping is the operator's reset: interpolate from where the joints are now.
    feed_sensors(sm, t, q=LYING)
    assert sm.request("stand_up", t) == (True, "damping -> standing_up")
    np.testing.assert_allclose(sm.step(t).q_ref, LYING)
    assert sm.request("passive", t) == (True, "standing_up -> passive")
    assert sm.request("damp", t) == (True, "passive -> damping")
    assert sm.request("passive", t) == (True, "damping -> passive")


def test_passive_refused_while_walking_and_stand_up_stops_walking():
    sm, t = walking_machine()
    accepted, message = sm.request("passive", t)
    assert not accepted and "request damp first" in message
    bent = C.NOMINAL_JOINT_POS + 0.2
    feed_sensors(sm, t, q=bent)
    assert sm.request("stand_up", t) == (True, "walking -> standing_up")
    np.testing.assert_allclose(sm.step(t).q_ref, bent)  # starts where the joints are
    with pytest.raises(ValueError, match="unknown request 'jump'"):
        sm.request("jump", t)


def test_every_transition_has_a_reason_and_reaches_the_callback():
    seen = []
    sm = SafetyStateMachine(on_transition=seen.append)
    feed_sensors(sm, 0.0)
    sm.request("stand_up", 0.0)
    feed_sensors(sm, 1.5)
    sm.step(1.5)
    sm.on_targets(1.5, NAMES, C.NOMINAL_JOINT_POS)
    sm.request("walk", 1.5)
    t = 1.5
    while sm.state is State.WALKING and t < 2.0:  # no more input: joint states go stale first
        t = round(t + 0.005, 6)
        sm.step(t)
    path = [(tr.source.value, tr.target.value) for tr in seen]
    assert path == [
        ("passive", "standing_up"),
        ("standing_up", "standing"),
        ("standing", "walking"),
        ("walking", "damping"),
    ]
    assert [tr.reason for tr in seen][:3] == ["stand_up requested", "stand-up complete", "walk requested"]
    assert seen[-1].reason == "joint_states stale (25 ms old > 20 ms)"
    assert list(sm.transitions) == seen


def test_roll_pitch_from_quaternion_hand_values():
    # 0.5 rad about x: (sin 0.25, 0, 0, cos 0.25); 0.3 rad about y: (0, sin 0.15, 0, cos 0.15).
    s, c = math.sin, math.cos
    assert roll_pitch_from_quat_xyzw(np.array([s(0.25), 0, 0, c(0.25)])) == pytest.approx((0.5, 0))
    assert roll_pitch_from_quat_xyzw(np.array([0, s(0.15), 0, c(0.15)])) == pytest.approx((0, 0.3))
    # Pure yaw tilts nothing.
    assert roll_pitch_from_quat_xyzw(np.array([0, 0, s(1.0), c(1.0)])) == pytest.approx((0, 0))


def test_config_rejects_non_positive_or_non_finite_values():
    with pytest.raises(ValueError, match="target_timeout_s"):
        SafetyConfig(target_timeout_s=0.0)
    with pytest.raises(ValueError, match="tilt_limit_rad"):
        SafetyConfig(tilt_limit_rad=math.nan)


def walk_targets(sm: SafetyStateMachine, t: float, targets, period_s: float = 0.01) -> float:
    """Feed targets (and fresh sensors) one policy period apart, stepping; the last time."""
    for target in targets:
        t = round(t + period_s, 6)
        sm.on_targets(t, NAMES, target)
        feed_sensors(sm, t)
        sm.step(t)
    return t


def test_a_target_faster_than_the_joint_velocity_limit_latches_damping_on_arrival():
    """80 rad/s over at least 20 ms: 1.6 rad between two targets 10 ms apart is the limit."""
    sm, t = walking_machine()
    target = C.NOMINAL_JOINT_POS.copy()
    target[2] += 1.6  # FL_KFE 1.6 rad in 10 ms: exactly the limit
    t = walk_targets(sm, t, [target])
    assert sm.state is State.WALKING
    target = target.copy()
    target[2] += 1.61
    reason = sm.on_targets(t + 0.01, NAMES, target)
    assert (
        reason
        == "implausible joint_targets: FL_KFE moved 1.61 rad in 10 ms (limit 80 rad/s over at least 20 ms)"
    )
    assert sm.state is State.DAMPING and sm.last_fault == reason  # on arrival, not at the next step
    assert sm.transitions[-1].reason == reason
    assert sm.rejected_counts["joint_targets"] == 1
    np.testing.assert_array_equal(sm.step(t + 0.01).kp, 0.0)


def test_after_a_gap_the_rate_allows_the_distance_a_joint_can_cover():
    sm, t = walking_machine()  # last target at 1.5 s
    target = C.NOMINAL_JOINT_POS.copy()
    target[1] -= 3.0  # FL_HFE 3 rad after 45 ms: 80 rad/s x 45 ms = 3.6 rad allowed
    feed_sensors(sm, 1.545)
    assert sm.on_targets(1.545, NAMES, target) is None
    assert sm.step(1.545) is not None and sm.state is State.WALKING


def test_1e6_targets_latch_damping_at_the_first_one():
    sm, t = walking_machine()
    t = walk_targets(sm, t, [C.NOMINAL_JOINT_POS] * 3)
    assert "implausible joint_targets" in sm.on_targets(t + 0.01, NAMES, np.full(12, 1e6))
    assert sm.state is State.DAMPING
    np.testing.assert_array_equal(sm.step(t + 0.01).q_ref, 0.0)  # damping: nothing of the 1e6 forwarded


def test_implausible_targets_before_walking_are_rejected_and_not_kept():
    sm = standing_machine()
    assert sm.on_targets(1.5, NAMES, C.NOMINAL_JOINT_POS) is None
    assert sm.on_targets(1.51, NAMES, np.full(12, 1e6)) is not None
    assert sm.state is State.STANDING  # targets drive nothing while standing: rejected, no fault
    # The next target is judged against the rejected one: rejected too; then they are plausible again.
    assert sm.on_targets(1.52, NAMES, C.NOMINAL_JOINT_POS) is not None
    assert sm.on_targets(1.53, NAMES, C.NOMINAL_JOINT_POS) is None
    assert sm.rejected_counts["joint_targets"] == 2


def test_persistent_saturation_while_walking_latches_damping():
    """A target beyond its limit for more than 0.5 s of walking; shorter stretches are normal walking."""
    sm, t = walking_machine()
    pinned = C.NOMINAL_JOINT_POS.copy()
    pinned[6] = 1.25  # HL_HAA beyond its 1.2 rad limit, as the flat policy does for up to 59 ms
    t = walk_targets(sm, t, [pinned] * 20 + [C.NOMINAL_JOINT_POS])  # 0.2 s, then inside again
    t = walk_targets(sm, t, [pinned] * 50)  # saturated since the first of these, 0.49 s ago
    assert sm.state is State.WALKING
    t = walk_targets(sm, t, [pinned] * 2)
    assert sm.state is State.DAMPING
    assert sm.last_fault == (
        "joint_targets saturated: HL_HAA target 1.25 rad beyond its +1.2 rad limit for 0.50 s (limit 0.5 s)"
    )


def test_saturation_counts_from_the_start_of_walking():
    sm = standing_machine()
    pinned = C.NOMINAL_JOINT_POS.copy()
    pinned[2] = -3.3  # FL_KFE beyond -3.1 while standing (the policy runs, its targets drive nothing)
    t = walk_targets(sm, 1.5, [pinned] * 100)
    assert sm.request("walk", t)[0]
    t = walk_targets(sm, t, [pinned] * 49)
    assert sm.state is State.WALKING  # 0.49 s of walking, though saturated for 1.5 s
    t = walk_targets(sm, t, [pinned] * 2)
    assert sm.state is State.DAMPING and "FL_KFE target -3.3 rad beyond its -3.1 rad limit" in sm.last_fault
