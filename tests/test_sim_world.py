"""solo12_sim.world: the PyBullet SOLO12 under the PD law at 1 kHz (ROS-free)."""

import numpy as np
import pytest
from solo12_description import constants as C
from solo12_pd_bridge.joint_command_codec import JointCommand
from solo12_sim.world import FALL_BASE_HEIGHT_M, PHYSICS_DT_S, SimWorld, WorldConfig
from solo12_terrain_classifier.courses import load_course

STAND = JointCommand.position(C.NOMINAL_JOINT_POS, C.STANDUP_KP_NM_PER_RAD, C.STANDUP_KD_NM_S_PER_RAD)


@pytest.fixture
def world():
    with SimWorld(WorldConfig()) as w:
        yield w


def test_standing_command_stands_for_two_seconds(world):
    world.set_command(STAND)
    world.step(300)  # spawned at 0.25 m: let it land
    heights = []
    for _ in range(17):  # then 1.7 s more, sampled every 0.1 s: 2 s in all
        world.step(100)
        state = world.read_state()
        heights.append(state.base_pos_m[2])
        assert not state.fallen
    assert world.time_s == pytest.approx(2.0)
    # Nominal base height is 0.215 m at kp 5; gravity sags it a little, never to the ground.
    assert min(heights) > 0.15
    assert max(heights) - min(heights) < 0.02  # settled, not bouncing
    np.testing.assert_allclose(state.joint_pos_rad, C.NOMINAL_JOINT_POS, atol=0.2)
    # At rest the IMU reads +g up and no rotation; the orientation is upright.
    np.testing.assert_allclose(state.imu_accel_m_s2, [0.0, 0.0, C.GRAVITY_M_S2], atol=0.2)
    np.testing.assert_allclose(state.imu_gyro_rad_s, 0.0, atol=0.02)
    np.testing.assert_allclose(state.imu_quat_xyzw, [0.0, 0.0, 0.0, 1.0], atol=0.02)
    np.testing.assert_allclose(state.base_lin_vel_body_m_s, 0.0, atol=0.02)


@pytest.mark.parametrize("command", [JointCommand.passive(), None], ids=["zero_gains", "no_command"])
def test_zero_gains_collapse(world, command):
    world.set_command(command)
    world.step(2000)
    state = world.read_state()
    assert state.base_pos_m[2] < FALL_BASE_HEIGHT_M
    assert state.fallen
    np.testing.assert_array_equal(state.joint_effort_nm, 0.0)


def test_base_contact_on_its_back_not_when_standing(world):
    world.set_command(STAND)
    world.step(1000)
    state = world.read_state()
    assert not state.base_contact and not state.fallen
    # Dropped on its back with the legs held up at the nominal pose: the base lands on the ground.
    pos, _ = world.start_pose()
    world._robot.reset_state(pos, (1.0, 0.0, 0.0, 0.0), None)  # roll pi
    world.step(1000)
    state = world.read_state()
    assert state.base_contact and world.base_contact() and state.fallen


def test_torques_never_exceed_the_limit(world):
    # kp 100 towards a pose 1 rad away asks for ~100 N m: the PD law must saturate at 1.9 N m.
    far = JointCommand.position(C.NOMINAL_JOINT_POS + np.array([0.5, 1.0, -1.0] * 4), kp=100.0, kd=1.0)
    world.set_command(far)
    world.step(1)
    state = world.read_state()
    assert np.max(np.abs(state.joint_effort_nm)) == pytest.approx(C.TORQUE_LIMIT_NM)
    world.step(500)
    assert world.max_abs_torque_nm == pytest.approx(C.TORQUE_LIMIT_NM)  # reached, never passed
    assert np.max(np.abs(world.read_state().joint_effort_nm)) <= C.TORQUE_LIMIT_NM


def test_effort_is_the_pd_law_of_the_measured_state(world):
    # One step from rest at the nominal pose: dq = 0, so tau = kp (q_ref - q) = 2 * 0.1 = 0.2 N m each.
    world.set_command(JointCommand.position(C.NOMINAL_JOINT_POS + 0.1, kp=2.0, kd=0.0))
    world.step(1)
    np.testing.assert_allclose(world.read_state().joint_effort_nm, 0.2, atol=1e-9)


def test_reset_returns_to_the_start_pose_at_rest(world):
    world.set_command(JointCommand.passive())
    world.step(500)
    world.reset()
    state = world.read_state()
    assert state.time_s == 0.0
    # The flat course (courses/flat.yaml) starts at x = 2 m, y = 0, yaw 0, on ground at z = 0.
    np.testing.assert_allclose(state.base_pos_m, [2.0, 0.0, C.SPAWN_HEIGHT_M], atol=1e-9)
    np.testing.assert_allclose(state.base_quat_xyzw, [0.0, 0.0, 0.0, 1.0], atol=1e-9)
    np.testing.assert_allclose(state.joint_pos_rad, C.NOMINAL_JOINT_POS, atol=1e-9)
    np.testing.assert_allclose(state.joint_vel_rad_s, 0.0, atol=1e-9)
    assert world.max_abs_torque_nm == 0.0
    assert PHYSICS_DT_S == 0.001


def test_sensor_noise_has_the_configured_spread():
    with SimWorld(WorldConfig(sensor_noise=True, seed=3)) as noisy:
        samples = np.array([noisy.read_state().joint_pos_rad for _ in range(400)])  # same true state
        gyros = np.array([noisy.read_state().imu_gyro_rad_s for _ in range(400)])
        std = noisy.config.noise
    # The robot stands still at t = 0 (nothing stepped), so the spread is the noise alone.
    assert np.std(samples - C.NOMINAL_JOINT_POS) == pytest.approx(std.joint_pos_rad, rel=0.1)
    assert np.std(gyros) == pytest.approx(std.gyro_rad_s, rel=0.1)
    with SimWorld(WorldConfig(sensor_noise=False)) as clean:
        np.testing.assert_array_equal(clean.read_state().joint_pos_rad, C.NOMINAL_JOINT_POS)


def test_heightfield_course_starts_at_its_start_pose_and_stands():
    with SimWorld(WorldConfig(course="trench_bridge")) as w:
        course = load_course("trench_bridge")
        x, y, _ = course.start_pose
        start_pos, _ = w.start_pose()
        assert start_pos == pytest.approx((x, y, course.start_height_m + C.SPAWN_HEIGHT_M))
        w.set_command(STAND)
        w.step(1000)
        state = w.read_state()
        assert not state.fallen
        assert state.base_pos_m[2] - course.start_height_m > 0.15  # stands on the heightfield


def test_unknown_course_is_a_clear_error():
    with pytest.raises((ValueError, FileNotFoundError, KeyError)) as info:
        SimWorld(WorldConfig(course="no_such_course"))
    assert "no_such_course" in str(info.value)


def test_course_ground_is_the_physics_field_and_its_boxes():
    with SimWorld(WorldConfig(course="trench_bridge")) as w:
        course = load_course("trench_bridge")
        assert len(w._ground_ids) == 1 + len(course.boxes)  # heightfield, 2 walls, deck
        # terrain_height_m is the physics surface: vertical faces at +-0.16 m (walls), +-0.21 m (deck).
        assert w.terrain_height_m(3.5, 0.155) == pytest.approx(0.0, abs=1e-6)
        assert w.terrain_height_m(3.5, 0.165) == pytest.approx(0.8)
        assert w.terrain_height_m(8.0, 0.205) == pytest.approx(0.0, abs=1e-6)
        assert w.terrain_height_m(8.0, 0.215) == pytest.approx(-2.0)
    with SimWorld(WorldConfig(course="planar_obstacles")) as w:  # level, but with boxes: no plane
        assert len(w._ground_ids) == 1 + len(load_course("planar_obstacles").boxes)
    with SimWorld(WorldConfig(course="planar")) as w:  # level and no boxes: the plane
        assert len(w._ground_ids) == 1 and w.terrain_height_m(3.0, 1.0) == 0.0
