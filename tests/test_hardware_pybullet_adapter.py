"""PyBulletRobotAdapter through HardwareLoop: the mapping must undo the simulated wiring exactly."""

import numpy as np
import pytest
from solo12_description import constants as C
from solo12_hardware.hardware_config import default_config_path, load_config
from solo12_hardware.hardware_loop import HardwareLoop, LoopState
from solo12_hardware.pybullet_robot_adapter import PyBulletRobotAdapter
from solo12_pd_bridge.joint_command_codec import JointCommand

CONFIG = load_config(default_config_path())


@pytest.fixture
def sim():
    adapter = PyBulletRobotAdapter(CONFIG)
    adapter.initialise()
    assert adapter.wait_until_ready(1.0)
    yield adapter
    adapter.close()


def test_positions_are_right_only_after_calibration(sim):
    loop = HardwareLoop(sim, CONFIG, require_measured_offsets=not sim.is_simulated)
    # Before calibration the encoders count from power-on: every joint reads its offset, not its angle.
    before = loop.step(0.0).joint_positions_rad
    assert before == pytest.approx(CONFIG.position_offsets_rad, abs=1e-3)
    assert sim.calibrate()
    loop.mark_calibrated()
    after = loop.step(0.001).joint_positions_rad
    assert after == pytest.approx(sim.true_joint_positions(), abs=1e-9)


def test_hold_command_stands_the_robot_and_safety_damps(sim):
    sim.calibrate()
    loop = HardwareLoop(sim, CONFIG, require_measured_offsets=False)
    loop.mark_calibrated()
    hold = JointCommand.position(C.NOMINAL_JOINT_POS, C.STANDUP_KP_NM_PER_RAD, C.STANDUP_KD_NM_S_PER_RAD)
    for i in range(1000):  # 1 s of simulated time
        loop.set_command(hold, i * 1e-3)
        out = loop.step(i * 1e-3)
    assert out.state is LoopState.ACTIVE
    assert np.abs(out.joint_positions_rad - C.NOMINAL_JOINT_POS).max() < 0.2
    assert sim.ground_truth().position_m[2] > 0.15
    # Gravity through the IMU: an upright robot at rest reads about +9.81 m/s^2 along base z.
    assert out.imu_accel_m_s2[2] == pytest.approx(C.GRAVITY_M_S2, abs=0.5)
    # A driver fault: damping from the next cycle on, and the robot sinks instead of holding.
    sim.inject_fault("simulated encoder error")
    for i in range(1000, 2000):
        loop.set_command(hold, i * 1e-3)
        out = loop.step(i * 1e-3)
    assert out.state is LoopState.SAFETY and "simulated encoder error" in out.safety_reason
    assert not out.sent.kp.any()
    assert sim.ground_truth().position_m[2] < 0.12


class FakeClock:
    """A settable clock (s) for the wall-clock mode: tests decide when time passes."""

    def __init__(self) -> None:
        self.now_s = 100.0

    def __call__(self) -> float:
        return self.now_s

    def advance(self, seconds: float) -> None:
        self.now_s += seconds


@pytest.fixture
def wall_sim():
    clock = FakeClock()
    adapter = PyBulletRobotAdapter(CONFIG, lock_to_wall_clock=True, clock=clock)
    adapter.initialise()
    adapter.calibrate()
    yield adapter, clock
    adapter.close()


def send_zero(adapter: PyBulletRobotAdapter) -> int:
    """One passive send; returns how many physics steps it ran."""
    before = adapter.steps
    zeros = np.zeros(C.NUM_JOINTS)
    adapter.send(zeros, zeros, zeros, zeros, zeros)
    return adapter.steps - before


def test_default_mode_runs_exactly_one_step_per_send(sim):
    for _ in range(5):
        assert send_zero(sim) == 1
    assert sim.physics_stats().steps == 5


def test_wall_clock_mode_steps_the_elapsed_whole_milliseconds(wall_sim):
    adapter, clock = wall_sim
    assert send_zero(adapter) == 1  # the drivers start with the first command
    clock.advance(0.003)
    assert send_zero(adapter) == 3  # 3 ms elapsed: 3 steps of 1 ms
    clock.advance(0.0004)
    assert send_zero(adapter) == 0  # 0.4 ms: not a whole step yet...
    clock.advance(0.0006)
    assert send_zero(adapter) == 1  # ...0.4 + 0.6 = 1 ms: the fraction was kept, not lost
    stats = adapter.physics_stats()
    assert stats.steps == 5 and stats.sim_time_s == pytest.approx(0.005)
    assert stats.dropped_s == 0.0 and stats.lag_events == 0 and stats.lag_s == 0.0


def test_wall_clock_mode_catches_up_at_most_ten_steps_per_send(wall_sim):
    adapter, clock = wall_sim
    send_zero(adapter)
    clock.advance(0.025)  # a 25 ms late cycle: 25 steps owed, 10 per send
    assert [send_zero(adapter) for _ in range(4)] == [10, 10, 5, 0]
    assert adapter.physics_stats().lag_events == 0  # under the 50 ms bound: nothing dropped


def test_wall_clock_mode_drops_a_host_stall_beyond_50_ms(wall_sim):
    adapter, clock = wall_sim
    send_zero(adapter)
    clock.advance(0.200)  # 200 ms stall: 50 ms is kept (caught up), 150 ms dropped
    assert send_zero(adapter) == 10
    stats = adapter.physics_stats()
    assert stats.lag_events == 1 and stats.dropped_s == pytest.approx(0.150)
    assert stats.lag_s == pytest.approx(0.040)  # 50 owed - 10 run
    assert sum(send_zero(adapter) for _ in range(4)) == 40
    assert adapter.physics_stats().lag_s == 0.0
    # 1 + 10 + 40 steps of physics for 201 ms of wall time: the 150 ms stall is the only loss.
    assert adapter.steps == 51


def test_a_500_hz_loop_still_gets_real_time_physics(wall_sim):
    """A master loop at half its rate (a busy host) must not slow the robot down: 1 s is 1 s."""
    adapter, clock = wall_sim
    loop = HardwareLoop(adapter, CONFIG, require_measured_offsets=False)
    loop.mark_calibrated()
    hold = JointCommand.position(C.NOMINAL_JOINT_POS, C.STANDUP_KP_NM_PER_RAD, C.STANDUP_KD_NM_S_PER_RAD)
    for _ in range(500):  # 500 cycles 2 ms apart
        loop.set_command(hold, clock())
        out = loop.step(clock())
        clock.advance(0.002)
    # First cycle 1 step, then 2 per cycle: 1 + 499 * 2 = 999 steps for 998 ms elapsed + the first.
    assert adapter.steps == 999
    assert out.state is LoopState.ACTIVE and adapter.ground_truth().position_m[2] > 0.15


def test_wall_clock_bounds_are_checked():
    with pytest.raises(ValueError, match="max_steps_per_send"):
        PyBulletRobotAdapter(CONFIG, lock_to_wall_clock=True, max_steps_per_send=0)
    with pytest.raises(ValueError, match="max_lag_s"):
        PyBulletRobotAdapter(CONFIG, lock_to_wall_clock=True, max_steps_per_send=10, max_lag_s=0.005)
