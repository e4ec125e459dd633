"""hardware_loop: motor <-> joint mapping, calibration gate, limits and watchdogs, one cycle at a time.

A FakeAdapter stands in for the robot: the test sets what the encoders read
(motor order) and looks at what the loop sent (motor order). Expectations use
the shipped config's mapping, worked out by hand:

    motor_numbers      [0, 3, 2, 1, 5, 4, 6, 9, 8, 7, 11, 10]
    reverse_polarities [T, F, T, T, F, F, T, F, T, T, F, F]
    offsets            [0.184, -0.370, -0.005, -0.150, 0.000, 0.310, ...]
"""

from dataclasses import replace

import numpy as np
import pytest
from solo12_description import constants as C
from solo12_hardware.hardware_config import default_config_path, load_config
from solo12_hardware.hardware_loop import HardwareLoop, LoopState, MotorJointMap, RobotReading
from solo12_pd_bridge.joint_command_codec import JointCommand

CONFIG = load_config(default_config_path())


class FakeAdapter:
    is_simulated = False

    def __init__(self) -> None:
        self.motor_q = np.zeros(12)
        self.motor_dq = np.zeros(12)
        self.motor_tau = np.zeros(12)
        self.sent: list[tuple[np.ndarray, ...]] = []
        self.safety_calls = 0
        self.error = ""

    def read(self) -> RobotReading:
        return RobotReading(
            self.motor_q.copy(),
            self.motor_dq.copy(),
            self.motor_tau.copy(),
            np.array([0.0, 0.0, 0.0, 1.0]),
            np.zeros(3),
            np.array([0.0, 0.0, 9.81]),
        )

    def send(self, q_ref, dq_ref, kp, kd, tau_ff) -> None:
        self.sent.append(tuple(np.array(x) for x in (q_ref, dq_ref, kp, kd, tau_ff)))

    def enter_safety(self) -> None:
        self.safety_calls += 1

    def has_error(self) -> bool:
        return bool(self.error)

    def error_reason(self) -> str:
        return self.error


def make_loop(config=CONFIG, calibrated=True, require_measured=False, at_nominal=True):
    adapter = FakeAdapter()
    loop = HardwareLoop(adapter, config, require_measured_offsets=require_measured)
    if calibrated:
        loop.mark_calibrated()
    if at_nominal:  # encoders reading the nominal pose, well inside the limits
        adapter.motor_q = loop.map.motor_positions(C.NOMINAL_JOINT_POS)
    return loop, adapter


def hold(q=C.NOMINAL_JOINT_POS, kp=3.0, kd=0.2):
    return JointCommand.position(np.asarray(q, dtype=float), kp, kd)


def test_motor_readings_map_to_joint_order_with_signs_and_offsets():
    loop, adapter = make_loop(at_nominal=False)
    adapter.motor_q = 0.01 * np.arange(12)  # motor m reads 0.01 m rad
    adapter.motor_dq = 1.0 + np.arange(12)  # motor m turns at (1 + m) rad/s
    out = loop.step(0.0)
    q, dq = out.joint_positions_rad, out.joint_velocities_rad_s
    # FL_HAA: motor 0, reversed, offset 0.184      -> -0.00 + 0.184 = 0.184
    # FL_HFE: motor 3, direct, offset -0.370       -> 0.03 - 0.370 = -0.340
    # FR_HAA: motor 1, reversed, offset -0.150     -> -0.01 - 0.150 = -0.160
    # HR_KFE: motor 10, direct, offset -0.175      -> 0.10 - 0.175 = -0.075
    assert q[0] == pytest.approx(0.184)
    assert q[1] == pytest.approx(-0.340)
    assert q[3] == pytest.approx(-0.160)
    assert q[11] == pytest.approx(-0.075)
    # Velocities: sign and permutation, no offset. FL_HAA <- -(1 + 0); FL_HFE <- +(1 + 3); FR_HAA <- -(1 + 1)
    assert dq[[0, 1, 3, 11]] == pytest.approx([-1.0, 4.0, -2.0, 11.0])


def test_joint_commands_map_back_to_motor_order():
    loop, adapter = make_loop()
    q_ref = C.NOMINAL_JOINT_POS.copy()
    q_ref[1] = 0.5  # FL_HFE
    tau_ff = np.zeros(12)
    tau_ff[3] = 0.4  # FR_HAA
    kp = np.arange(12, dtype=float) * 0.1
    command = JointCommand(q_ref, np.zeros(12), kp, np.full(12, 0.2), tau_ff)
    assert loop.set_command(command, 0.0)
    loop.step(0.0)
    motor_q, _, motor_kp, _, motor_tau = adapter.sent[-1]
    # FL_HFE (motor 3, direct, offset -0.370): 0.5 - (-0.370) = 0.870
    assert motor_q[3] == pytest.approx(0.870)
    # FL_HAA 0.3 (motor 0, reversed, offset 0.184): -(0.3 - 0.184) = -0.116
    assert motor_q[0] == pytest.approx(-0.116)
    # FR_HAA tau 0.4 on motor 1, reversed: -0.4
    assert motor_tau[1] == pytest.approx(-0.4)
    # Gains follow their joint without a sign: motor 3 carries joint 1's kp 0.1, motor 1 joint 3's 0.3.
    assert motor_kp[3] == pytest.approx(0.1) and motor_kp[1] == pytest.approx(0.3)


def test_mapping_round_trip():
    mapping = MotorJointMap.from_config(CONFIG)
    q = np.random.default_rng(0).uniform(-1, 1, 12)
    assert mapping.joint_positions(mapping.motor_positions(q)) == pytest.approx(q)
    assert mapping.joint_rates(mapping.motor_rates(q)) == pytest.approx(q)


def test_calibration_offsets_shift_positions_by_exactly_the_offset():
    zero_offsets = replace(CONFIG, position_offsets_rad=np.zeros(12))
    loop_a, adapter_a = make_loop(config=zero_offsets, at_nominal=False)
    loop_b, adapter_b = make_loop(at_nominal=False)
    adapter_a.motor_q = adapter_b.motor_q = np.full(12, 0.05)
    diff = loop_b.step(0.0).joint_positions_rad - loop_a.step(0.0).joint_positions_rad
    assert diff == pytest.approx(CONFIG.position_offsets_rad)


def test_torque_refused_before_calibration():
    loop, adapter = make_loop(calibrated=False)
    assert loop.state is LoopState.TORQUE_OFF
    assert not loop.set_command(hold(), 0.0)
    out = loop.step(0.0)
    assert loop.commands_ignored == 1
    assert out.sent.is_passive()
    _, _, kp, kd, tau = adapter.sent[-1]
    assert not kp.any() and not kd.any() and not tau.any()
    loop.mark_calibrated()
    assert loop.set_command(hold(), 0.001)
    assert loop.step(0.001).state is LoopState.ACTIVE
    assert adapter.sent[-1][2] == pytest.approx(np.full(12, 3.0))


def test_placeholder_offsets_keep_torque_off_on_hardware():
    loop, _ = make_loop(require_measured=True)  # shipped config: offsets_measured false
    assert not loop.torque_enabled
    assert "offsets_measured" in loop.torque_off_reason
    assert not loop.set_command(hold(), 0.0)


def test_command_timeout_switches_to_damping_within_one_cycle():
    loop, adapter = make_loop()
    loop.set_command(hold(), 0.0)
    assert loop.step(0.050).state is LoopState.ACTIVE  # exactly 50 ms: still fine
    out = loop.step(0.051)  # first cycle past the timeout
    assert out.state is LoopState.SAFETY
    assert "no joint_commands for 51 ms" in out.safety_reason
    _, _, kp, kd, _ = adapter.sent[-1]
    assert not kp.any() and kd == pytest.approx(np.full(12, CONFIG.safety_damping_nm_s_per_rad))
    assert adapter.safety_calls == 1
    # Latched: a fresh command changes nothing.
    assert not loop.set_command(hold(), 0.052)
    assert loop.step(0.052).state is LoopState.SAFETY


def run_cycles(loop: HardwareLoop, first_ms: int, last_ms: int) -> LoopState:
    """Cycles 1 ms apart from first_ms to last_ms (inclusive); the last cycle's state."""
    for ms in range(first_ms, last_ms + 1):
        state = loop.step(ms * 1e-3).state
    return state


def test_a_stall_of_the_loop_itself_does_not_age_the_command():
    """A 300 ms gap between cycles (the process descheduled): nobody could take a command in."""
    loop, _ = make_loop()
    loop.set_command(hold(), 0.0)
    run_cycles(loop, 1, 10)
    out = loop.step(0.310)  # 300 ms gap: the command is 10 ms old in loop time, not 310 ms
    assert out.state is LoopState.ACTIVE and loop.loop_stalls == 1
    assert run_cycles(loop, 311, 349) is LoopState.ACTIVE  # 10 + 39 = 49 ms: still fine
    out = loop.step(0.351)  # 51 ms of running loop without a command: the bridge is gone
    assert out.state is LoopState.SAFETY
    assert out.safety_reason == (
        "no joint_commands for 51 ms (timeout 50 ms, 300 ms of loop stalls not counted)"
    )


def test_a_command_taken_in_during_a_stall_ages_from_its_arrival():
    loop, _ = make_loop()
    loop.set_command(hold(), 0.0)
    loop.step(0.010)
    loop.set_command(hold(), 0.200)  # the ROS thread ran during the loop's 300 ms gap
    # Not counted: 0.310 - 0.200 = 110 ms of the gap after the arrival; age 0 at 0.310.
    assert loop.step(0.310).state is LoopState.ACTIVE
    assert run_cycles(loop, 311, 359) is LoopState.ACTIVE  # 49 ms
    assert loop.step(0.361).state is LoopState.SAFETY  # 51 ms of running loop since 0.310


def test_gaps_up_to_20_ms_are_cycles_and_age_the_command():
    loop, _ = make_loop()
    loop.set_command(hold(), 0.0)
    for now_s in (0.0, 0.020, 0.040):  # 20 ms gaps: late cycles, not stalls
        assert loop.step(now_s).state is LoopState.ACTIVE
    assert loop.step(0.051).state is LoopState.SAFETY and loop.loop_stalls == 0


def test_a_stale_passive_command_is_dropped_not_a_safety_stop():
    """Zero gains and torque hold nothing: its timeout makes the loop passive, not latched."""
    loop, adapter = make_loop()
    loop.set_command(JointCommand.passive(), 0.0)
    assert run_cycles(loop, 1, 50) is LoopState.ACTIVE
    out = loop.step(0.051)
    assert out.state is LoopState.PASSIVE and out.sent.is_passive() and loop.passive_timeouts == 1
    # The bridge is back: its next command is executed, and its own timeout latches safety.
    assert loop.set_command(hold(), 0.060)
    assert loop.step(0.060).state is LoopState.ACTIVE
    assert adapter.sent[-1][2] == pytest.approx(np.full(12, 3.0))
    assert run_cycles(loop, 61, 110) is LoopState.ACTIVE
    assert loop.step(0.111).state is LoopState.SAFETY


def test_no_command_yet_is_passive_not_safety():
    loop, adapter = make_loop()
    out = loop.step(10.0)
    assert out.state is LoopState.PASSIVE and out.sent.is_passive()


def test_position_limit_breach_switches_to_damping_within_one_cycle():
    loop, adapter = make_loop()
    loop.set_command(hold(), 0.0)
    assert loop.step(0.001).state is LoopState.ACTIVE
    q = C.NOMINAL_JOINT_POS.copy()
    q[2] = -3.2  # FL_KFE beyond its -3.1 rad limit
    adapter.motor_q = loop.map.motor_positions(q)
    out = loop.step(0.002)
    assert out.state is LoopState.SAFETY
    assert "FL_KFE" in out.safety_reason and "outside" in out.safety_reason
    assert adapter.sent[-1][3] == pytest.approx(np.full(12, CONFIG.safety_damping_nm_s_per_rad))
    assert not adapter.sent[-1][2].any()


def test_pd_overshoot_at_a_limit_is_not_a_breach_but_0_06_rad_is():
    """References are clipped to the limits; a joint tracking one there overshoots by mrads."""
    loop, adapter = make_loop()
    loop.set_command(hold(), 0.0)
    q = C.NOMINAL_JOINT_POS.copy()
    q[0] = 1.2 + 0.04  # FL_HAA 0.04 rad past its 1.2 rad limit: within the 0.05 rad tolerance
    adapter.motor_q = loop.map.motor_positions(q)
    assert loop.step(0.001).state is LoopState.ACTIVE
    q[0] = 1.2 + 0.06
    adapter.motor_q = loop.map.motor_positions(q)
    out = loop.step(0.002)
    assert out.state is LoopState.SAFETY
    assert out.safety_reason == "joint FL_HAA at 1.260 rad outside [-1.20, 1.20] by more than 0.05"


def test_velocity_limit_breach_goes_to_safety():
    loop, adapter = make_loop()
    adapter.motor_dq[4] = 81.0  # motor 4 drives FR_KFE (joint 5), limit 80 rad/s
    out = loop.step(0.0)
    assert out.state is LoopState.SAFETY and "FR_KFE velocity 81.0" in out.safety_reason


def test_adapter_error_goes_to_safety_with_its_reason():
    loop, adapter = make_loop()
    loop.set_command(hold(), 0.0)
    adapter.error = "master board communication timed out"
    out = loop.step(0.001)
    assert out.state is LoopState.SAFETY
    assert out.safety_reason == "robot error: master board communication timed out"


def test_non_finite_reading_goes_to_safety():
    loop, adapter = make_loop()
    adapter.motor_dq[7] = np.nan
    out = loop.step(0.0)
    assert out.state is LoopState.SAFETY and "non-finite" in out.safety_reason
    assert all(np.all(np.isfinite(x)) for x in adapter.sent[-1])


def test_commands_outside_the_bounds_are_refused_counted_and_never_sent():
    """The shared command_acceptance bounds, from the config: 8.5 A x 0.025 x 9 = 1.9125 N m."""
    loop, adapter = make_loop()
    assert loop.set_command(hold(), 0.0)
    q_ref = C.NOMINAL_JOINT_POS.copy()
    q_ref[0] = 2.0  # FL_HAA beyond its 1.2 rad limit
    assert not loop.set_command(JointCommand.position(q_ref, 3.0, 0.2), 0.001)
    tau_ff = np.full(12, 1.95)  # above the current limit's 1.9125 N m
    assert not loop.set_command(
        JointCommand(C.NOMINAL_JOINT_POS, np.zeros(12), np.full(12, 3.0), np.full(12, 0.2), tau_ff), 0.002
    )
    assert not loop.set_command(hold(kp=1e6), 0.003)
    assert loop.acceptance.rejected == 3
    assert loop.acceptance.rejected_by_kind == {
        "source": 0,  # the loop has no graph: command_source is the node's (hardware_node)
        "malformed": 0,
        "q_ref": 1,
        "dq_ref": 0,
        "kp": 1,
        "kd": 0,
        "tau_ff": 1,
    }
    assert loop.acceptance.last_rejection == "kp 1e+06 N m/rad on FL_HAA outside [0, 10]"
    assert loop.commands_ignored == 0  # refused, not ignored: those are for torque off / safety
    out = loop.step(0.004)
    assert out.state is LoopState.ACTIVE
    assert out.sent.q_ref == pytest.approx(C.NOMINAL_JOINT_POS) and out.sent.kp == pytest.approx(3.0)
    # Only refused commands since 0.0: the timeout fires and names the last refusal.
    assert run_cycles(loop, 5, 50) is LoopState.ACTIVE
    out = loop.step(0.051)
    assert out.state is LoopState.SAFETY
    assert out.safety_reason == (
        "no joint_commands for 51 ms (timeout 50 ms); "
        "last rejected joint_commands: kp 1e+06 N m/rad on FL_HAA outside [0, 10]"
    )


def test_feed_forward_up_to_the_current_limit_is_sent():
    loop, adapter = make_loop()
    tau_ff = np.full(12, 1.9)
    assert loop.set_command(
        JointCommand(C.NOMINAL_JOINT_POS, np.zeros(12), np.full(12, 3.0), np.full(12, 0.2), tau_ff), 0.0
    )
    assert loop.step(0.0).sent.tau_ff == pytest.approx(tau_ff)
