"""command_acceptance: the bounds both actuators put on /joint_commands, and their shared command timeout.

ROS-free: commands are built in the test (and JointTrajectory messages through the codec); time is
a number the test advances.
"""

import math

import numpy as np
import pytest
from solo12_description import constants as C
from solo12_hardware.hardware_config import default_config_path, load_config
from solo12_pd_bridge.command_acceptance import KINDS, CommandAcceptance, CommandBounds, CommandWatchdog
from solo12_pd_bridge.joint_command_codec import JointCommand, encode
from solo12_pd_bridge.safety import SafetyStateMachine, State

NAMES = list(C.JOINT_NAMES)
ZEROS = np.zeros(12)
SIM_BOUNDS = CommandBounds.for_robot()
CONFIG = load_config(default_config_path())
HARDWARE_BOUNDS = CommandBounds.for_robot(CONFIG.torque_limit_nm, CONFIG.max_joint_velocity_rad_s)


def command(q_ref=C.NOMINAL_JOINT_POS, dq_ref=ZEROS, kp=3.0, kd=0.2, tau_ff=ZEROS) -> JointCommand:
    full = np.full
    return JointCommand(np.asarray(q_ref), np.asarray(dq_ref), full(12, kp), full(12, kd), np.asarray(tau_ff))


def test_the_bounds_follow_the_robot_configuration():
    assert SIM_BOUNDS.max_kp_nm_per_rad == 10.0  # 2 x the stand-up kp 5
    assert SIM_BOUNDS.max_kd_nm_s_per_rad == pytest.approx(0.6)  # 2 x the stand-up kd 0.3
    assert SIM_BOUNDS.max_abs_tau_ff_nm == C.TORQUE_LIMIT_NM == 1.9
    assert SIM_BOUNDS.max_abs_dq_ref_rad_s == 80.0
    np.testing.assert_array_equal(SIM_BOUNDS.q_max_rad, [1.2, 2.0, 3.1] * 4)
    np.testing.assert_array_equal(SIM_BOUNDS.q_min_rad, [-1.2, -2.0, -3.1] * 4)
    assert HARDWARE_BOUNDS.max_abs_tau_ff_nm == pytest.approx(8.5 * 0.025 * 9)  # max_current_a
    assert HARDWARE_BOUNDS.max_abs_dq_ref_rad_s == CONFIG.max_joint_velocity_rad_s


@pytest.mark.parametrize("bounds", [SIM_BOUNDS, HARDWARE_BOUNDS], ids=["sim", "hardware"])
def test_every_command_the_bridge_sends_is_accepted(bounds):
    """Passive, stand-up from a pose beyond the limits, standing, walking on saturated targets, damping."""
    acceptance = CommandAcceptance(bounds)
    sm = SafetyStateMachine()
    beyond = np.array([1.3, 2.1, -3.2] * 4)  # a reading past the limits (PD overshoot, a fall)
    saturated = C.NOMINAL_JOINT_POS + np.where(np.arange(12) % 3 == 0, 1.0, 0.0)  # HAA beyond 1.2 rad
    sent, t = [], 0.0
    for request, steps in ((None, 10), ("stand_up", 400), ("walk", 80), ("damp", 20)):
        if request:
            assert sm.request(request, t)[0]
        for _ in range(steps):
            t = round(t + 0.005, 6)
            sm.on_joint_state(t, NAMES, beyond, ZEROS)
            sm.on_imu(t, (0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0))
            sm.on_targets(t, NAMES, saturated)
            sent.append(sm.step(t))
    assert [x.target for x in sm.transitions] == [
        State.STANDING_UP,
        State.STANDING,
        State.WALKING,
        State.DAMPING,
    ]
    assert all(acceptance.check(c) is c for c in sent)
    assert acceptance.rejected == 0


def test_the_issue_s_kp_1e6_and_tau_ff_1e3_are_refused_with_their_kind_and_reason():
    acceptance = CommandAcceptance(SIM_BOUNDS)
    assert acceptance.check(command(kp=1e6)) is None
    assert acceptance.last_rejection == "kp 1e+06 N m/rad on FL_HAA outside [0, 10]"
    assert acceptance.check(command(tau_ff=np.full(12, 1e3))) is None
    assert acceptance.last_rejection == "tau_ff 1e+03 N m on FL_HAA outside [-1.9, 1.9]"
    assert acceptance.rejected == 2
    assert acceptance.rejected_by_kind == {
        "source": 0,
        "malformed": 0,
        "q_ref": 0,
        "dq_ref": 0,
        "kp": 1,
        "kd": 0,
        "tau_ff": 1,
    }


@pytest.mark.parametrize(
    ("field", "joint", "value", "reason"),
    [
        ("q_ref", 5, -3.2, "q_ref -3.2 rad on FR_KFE outside [-3.1, 3.1]"),
        ("q_ref", 0, 1.21, "q_ref 1.21 rad on FL_HAA outside [-1.2, 1.2]"),
        ("dq_ref", 7, -81.0, "dq_ref -81 rad/s on HL_HFE outside [-80, 80]"),
        ("kp", 11, 10.5, "kp 10.5 N m/rad on HR_KFE outside [0, 10]"),
        ("kd", 3, 0.61, "kd 0.61 N m s/rad on FR_HAA outside [0, 0.6]"),
        ("tau_ff", 2, -1.95, "tau_ff -1.95 N m on FL_KFE outside [-1.9, 1.9]"),
    ],
)
def test_each_field_out_of_bounds_is_refused(field, joint, value, reason):
    fields = {"q_ref": C.NOMINAL_JOINT_POS, "dq_ref": ZEROS, "kp": np.full(12, 3.0), "kd": np.full(12, 0.2)}
    fields["tau_ff"] = ZEROS
    values = {k: np.array(v, dtype=float) for k, v in fields.items()}
    values[field][joint] = value
    acceptance = CommandAcceptance(SIM_BOUNDS)
    assert acceptance.check(JointCommand(**values)) is None
    assert acceptance.last_rejection == reason
    assert acceptance.rejected_by_kind[field] == 1 and acceptance.rejected == 1


def test_values_on_the_bounds_are_accepted_unchanged():
    on_bounds = JointCommand(
        q_ref=np.array([1.2, -2.0, 3.1] * 4),
        dq_ref=np.full(12, -80.0),
        kp=np.full(12, 10.0),
        kd=np.full(12, 0.6),
        tau_ff=np.full(12, 1.9),
    )
    assert CommandAcceptance(SIM_BOUNDS).check(on_bounds) is on_bounds


def test_a_command_out_in_several_fields_is_one_rejection_counted_in_each_kind():
    acceptance = CommandAcceptance(SIM_BOUNDS)
    assert acceptance.check(command(kp=1e6, tau_ff=np.full(12, 1e3))) is None
    assert acceptance.rejected == 1
    assert acceptance.rejected_by_kind["kp"] == acceptance.rejected_by_kind["tau_ff"] == 1
    assert acceptance.last_rejection == (
        "kp 1e+06 N m/rad on FL_HAA outside [0, 10]; tau_ff 1e+03 N m on FL_HAA outside [-1.9, 1.9]"
    )


def test_messages_are_decoded_and_malformed_ones_counted():
    acceptance = CommandAcceptance(SIM_BOUNDS)
    good = command()
    decoded = acceptance.accept(encode(good))
    np.testing.assert_array_equal(decoded.q_ref, good.q_ref)
    bad = encode(good)
    bad.points[0].positions = [math.nan] * 12
    assert acceptance.accept(bad) is None
    assert acceptance.rejected_by_kind["malformed"] == 1
    assert "non-finite value" in acceptance.last_rejection
    assert acceptance.accept(encode(command(kd=5.0))) is None
    assert acceptance.rejected_by_kind["kd"] == 1
    values = acceptance.diagnostic_values()
    assert values["commands_rejected"] == "2"
    assert {f"commands_rejected_{kind}" for kind in KINDS} <= set(values)
    assert values["last_rejection"].startswith("kd 5 N m s/rad")


def test_explain_names_the_last_rejection_since_the_last_accepted_command():
    acceptance = CommandAcceptance(SIM_BOUNDS)
    assert acceptance.explain("no joint_commands for 51 ms") == "no joint_commands for 51 ms"
    acceptance.check(command(kp=1e6))
    assert acceptance.explain("no joint_commands for 51 ms") == (
        "no joint_commands for 51 ms; last rejected joint_commands: "
        "kp 1e+06 N m/rad on FL_HAA outside [0, 10]"
    )
    acceptance.check(command())  # an accepted one: the old rejection explains nothing any more
    assert acceptance.explain("x") == "x"


# ----- the watchdog


def test_watchdog_holds_nothing_until_a_command_then_the_command_until_the_timeout():
    watchdog = CommandWatchdog(0.05)
    assert watchdog.poll(0.0) is None
    hold = command()
    assert watchdog.put(hold, 0.0)
    for ms in range(1, 51):  # a 1 kHz loop: exactly 50 ms old is still fine
        assert watchdog.poll(ms / 1e3) is hold
    assert watchdog.poll(0.051) is watchdog.damping and watchdog.tripped == (
        "no joint_commands for 51 ms (timeout 50 ms)"
    )
    np.testing.assert_array_equal(watchdog.damping.kd, C.SAFETY_KD_NM_S_PER_RAD)
    assert watchdog.damping.kp.sum() == 0.0


def test_a_tripped_watchdog_is_latched_until_reset():
    watchdog = CommandWatchdog(0.05, damping_kd=0.3)
    watchdog.put(command(), 0.0)
    for ms in range(1, 52):
        watchdog.poll(ms / 1e3)
    assert watchdog.tripped
    assert not watchdog.put(command(), 0.07)
    assert watchdog.poll(0.07).kd[0] == 0.3
    watchdog.reset()
    assert watchdog.tripped == "" and watchdog.poll(0.08) is None
    assert watchdog.put(command(), 0.08) and watchdog.poll(0.09) is not None


def test_a_stale_passive_command_is_dropped_not_latched():
    watchdog = CommandWatchdog(0.05)
    watchdog.put(JointCommand.passive(), 0.0)
    for ms in range(1, 51):
        assert watchdog.poll(ms / 1e3).is_passive()
    assert watchdog.poll(0.051) is None and not watchdog.tripped and watchdog.passive_timeouts == 1
    assert watchdog.put(command(), 0.06)


def test_stalls_of_the_polling_loop_do_not_age_the_command():
    watchdog = CommandWatchdog(0.05, stall_s=0.02)
    watchdog.put(command(), 0.0)
    watchdog.poll(0.01)
    assert watchdog.poll(0.31) is not None and watchdog.loop_stalls == 1  # 300 ms gap: not counted
    for ms in range(311, 350):
        assert watchdog.poll(ms / 1e3) is not None
    assert watchdog.poll(0.351) is watchdog.damping
    assert (
        watchdog.tripped == "no joint_commands for 51 ms (timeout 50 ms, 300 ms of loop stalls not counted)"
    )


def test_the_oldest_age_seen_is_reported_and_restarts():
    watchdog = CommandWatchdog(0.05)
    watchdog.put(command(), 0.0)
    watchdog.poll(0.004)
    watchdog.poll(0.012)
    watchdog.put(command(), 0.013)
    watchdog.poll(0.015)
    assert watchdog.take_max_age_s() == pytest.approx(0.012)
    assert watchdog.take_max_age_s() == 0.0


def test_bad_watchdog_settings_are_refused():
    with pytest.raises(ValueError, match="timeout_s"):
        CommandWatchdog(0.0)
