"""joint_command_codec: JointCommand <-> JointTrajectory, and the validation of what comes in."""

import math

import numpy as np
import pytest
from solo12_description import constants as C
from solo12_pd_bridge.joint_command_codec import CommandError, JointCommand, decode, encode
from solo12_pd_bridge.joint_order import clip_to_joint_limits
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint


def _distinct_command() -> JointCommand:
    # Every field and joint different, so a swapped field or joint shows.
    i = np.arange(C.NUM_JOINTS, dtype=np.float64)
    return JointCommand(q_ref=0.1 * i, dq_ref=-0.01 * i, kp=1.0 + i, kd=0.05 * i, tau_ff=0.001 * i)


def _assert_same(a: JointCommand, b: JointCommand) -> None:
    for field in ("q_ref", "dq_ref", "kp", "kd", "tau_ff"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)


def test_round_trip_keeps_every_field_and_joint():
    cmd = _distinct_command()
    msg = encode(cmd)
    assert list(msg.joint_names) == list(C.JOINT_NAMES)
    assert len(msg.points) == 2
    # points[0] = references, points[1] = gains (docs/interfaces.md)
    assert msg.points[0].positions[3] == pytest.approx(0.3)  # q_ref of FR_HAA
    assert msg.points[1].positions[3] == pytest.approx(4.0)  # kp of FR_HAA
    assert msg.points[0].effort[11] == pytest.approx(0.011)  # tau_ff of HR_KFE
    _assert_same(decode(msg), cmd)


def test_decode_maps_any_joint_order_by_name():
    cmd = _distinct_command()
    msg = encode(cmd)
    order = list(reversed(range(C.NUM_JOINTS)))
    shuffled = JointTrajectory()
    shuffled.joint_names = [C.JOINT_NAMES[i] for i in order]
    refs, gains = JointTrajectoryPoint(), JointTrajectoryPoint()
    refs.positions = [msg.points[0].positions[i] for i in order]
    refs.velocities = [msg.points[0].velocities[i] for i in order]
    refs.effort = [msg.points[0].effort[i] for i in order]
    gains.positions = [msg.points[1].positions[i] for i in order]
    gains.velocities = [msg.points[1].velocities[i] for i in order]
    shuffled.points = [refs, gains]
    _assert_same(decode(shuffled), cmd)


def _mutated(mutate) -> JointTrajectory:
    msg = encode(_distinct_command())
    mutate(msg)
    return msg


def _set_name(msg, index, name):
    names = list(msg.joint_names)
    names[index] = name
    msg.joint_names = names


def _set_value(point, field, index, value):
    values = list(getattr(point, field))
    values[index] = value
    setattr(point, field, values)


@pytest.mark.parametrize(
    "mutate, reason_part",
    [
        (lambda m: setattr(m, "joint_names", list(m.joint_names)[:11]), "expected 12 joint names, got 11"),
        (lambda m: setattr(m, "joint_names", [*m.joint_names, "EXTRA"]), "expected 12 joint names, got 13"),
        (lambda m: _set_name(m, 0, "FL_HIP"), "unknown joint name"),
        (lambda m: _set_name(m, 1, "FL_HAA"), "duplicate joint name"),
        (lambda m: setattr(m, "points", m.points[:1]), "expected 2 points"),
        (lambda m: setattr(m.points[0], "positions", [0.0] * 11), "q_ref): expected 12 values, got 11"),
        (lambda m: setattr(m.points[0], "effort", []), "tau_ff): expected 12 values, got 0"),
        (lambda m: _set_value(m.points[0], "positions", 2, math.nan), "q_ref): non-finite value for"),
        (lambda m: _set_value(m.points[1], "velocities", 5, math.inf), "kd): non-finite value for"),
        (lambda m: _set_value(m.points[1], "positions", 0, -1.0), "negative kp or kd"),
    ],
)
def test_decode_rejects_bad_messages_with_a_one_line_reason(mutate, reason_part):
    with pytest.raises(CommandError) as info:
        decode(_mutated(mutate))
    reason = str(info.value)
    assert reason_part in reason
    assert "\n" not in reason


def test_command_refuses_non_finite_and_wrong_shape_so_encode_never_sees_them():
    good = np.zeros(C.NUM_JOINTS)
    with pytest.raises(CommandError, match="non-finite"):
        JointCommand(good, good, good, good, np.full(C.NUM_JOINTS, math.nan))
    with pytest.raises(CommandError, match="shape"):
        JointCommand(np.zeros(13), good, good, good, good)


def test_constructors_and_immutability():
    assert JointCommand.passive().is_passive()
    damping = JointCommand.damping()
    assert not damping.is_passive()
    np.testing.assert_array_equal(damping.kp, 0.0)
    np.testing.assert_array_equal(damping.kd, C.SAFETY_KD_NM_S_PER_RAD)
    source = np.ones(C.NUM_JOINTS)
    held = JointCommand.position(source, kp=3.0, kd=0.2)
    source[0] = 99.0  # the command keeps its own copy
    assert held.q_ref[0] == 1.0
    with pytest.raises(ValueError):
        held.q_ref[0] = 2.0


def test_clip_to_joint_limits_uses_the_real_limits():
    # HAA +-1.2, HFE +-2.0, KFE +-3.1 rad (constants), not the URDF's +-10.
    q = np.full(C.NUM_JOINTS, 5.0)
    clipped = clip_to_joint_limits(q)
    np.testing.assert_array_equal(clipped[:3], [1.2, 2.0, 3.1])
    np.testing.assert_array_equal(clip_to_joint_limits(-q)[:3], [-1.2, -2.0, -3.1])
