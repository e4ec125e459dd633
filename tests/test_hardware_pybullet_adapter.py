"""PyBulletRobotAdapter through HardwareLoop: the mapping must undo the simulated wiring exactly."""

import numpy as np
import pytest
from solo12_description import constants as C
from solo12_pd_bridge.hardware_config import default_config_path, load_config
from solo12_pd_bridge.hardware_loop import HardwareLoop, LoopState
from solo12_pd_bridge.joint_command_codec import JointCommand
from solo12_sim.pybullet_robot_adapter import PyBulletRobotAdapter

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
