"""The SOLO12 model in MuJoCo and PyBullet, generated from example-robot-data.

Checks the facts every other package relies on: mass, joint order, limits,
that MuJoCo's actuators are the shared PD law, and that both engines hold the
nominal pose standing with the policy's gains, at nearly the same height.
"""

import importlib.metadata
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
import pybullet as pb
import pytest
from solo12_description import constants as C
from solo12_description import mujoco_model, pybullet_model, urdf_source
from solo12_description.orientation import roll_pitch_yaw
from solo12_description.pd_law import pd_torque
from solo12_description.urdf_source import RobotModelNotFound, solo12_urdf_path, solo12_urdf_text

SETTLE_S = 1.0
STAND_S = 5.0
PYBULLET_DT_S = 0.001


# --- URDF source --------------------------------------------------------------------------------


def test_missing_share_dir_gives_one_line_error_with_the_fix(tmp_path):
    with pytest.raises(RobotModelNotFound) as info:
        solo12_urdf_path(share_dir=tmp_path / "nowhere")
    message = str(info.value)
    assert "\n" not in message
    assert "pip install example-robot-data==6.0.0" in message and "make setup" in message


def test_uninstalled_package_gives_the_same_error(monkeypatch):
    def not_installed(name):
        raise importlib.metadata.PackageNotFoundError(name)

    monkeypatch.setattr(urdf_source.importlib.metadata, "distribution", not_installed)
    monkeypatch.setattr(urdf_source, "_share_from_ament_index", lambda: None)
    with pytest.raises(RobotModelNotFound, match="example-robot-data is not installed"):
        solo12_urdf_text()


def test_urdf_has_real_limits_sphere_feet_and_absolute_meshes():
    robot = ET.fromstring(solo12_urdf_text())
    joints = {j.get("name"): j for j in robot.findall("joint")}
    for i, name in enumerate(C.JOINT_NAMES):
        limit = joints[name].find("limit")
        assert float(limit.get("lower")) == C.JOINT_LOWER_LIMITS[i]
        assert float(limit.get("upper")) == C.JOINT_UPPER_LIMITS[i]
        assert float(limit.get("effort")) == C.TORQUE_LIMIT_NM
        assert float(limit.get("velocity")) == C.MAX_JOINT_VELOCITY_RAD_S
    # HFE limits are +-2.0 rad (the URDF's own are +-10).
    assert float(joints["HR_HFE"].find("limit").get("upper")) == 2.0
    links = {link.get("name"): link for link in robot.findall("link")}
    for foot in C.FOOT_NAMES:
        (collision,) = links[foot].findall("collision")
        assert float(collision.find("geometry/sphere").get("radius")) == C.FOOT_RADIUS_M
    meshes = [m.get("filename") for m in robot.iter("mesh")]
    assert meshes and all(Path(m).is_absolute() and Path(m).is_file() for m in meshes)


def test_mesh_feet_are_kept_on_request():
    robot = ET.fromstring(solo12_urdf_text(sphere_feet=False))
    foot = next(link for link in robot.findall("link") if link.get("name") == "FL_FOOT")
    assert foot.find("collision/geometry/mesh") is not None


# --- MuJoCo -------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def mj_model():
    return mujoco_model.build_model()


def test_mujoco_mass_joint_order_and_limits(mj_model):
    assert sum(mj_model.body_mass) == pytest.approx(C.TOTAL_MASS_KG, abs=0.01)
    hinges = [mj_model.joint(i).name for i in range(mj_model.njnt) if mj_model.jnt_type[i] == 3]
    assert tuple(hinges) == C.JOINT_NAMES
    assert mj_model.joint(0).name == mujoco_model.ROOT_JOINT and mj_model.jnt_type[0] == 0  # free
    assert tuple(mj_model.actuator(i).name for i in range(mj_model.nu)) == C.JOINT_NAMES
    qpos_adr = mujoco_model.joint_qpos_indices(mj_model)
    assert list(qpos_adr) == list(range(7, 19))  # joints follow the 7 free-joint coordinates
    joint_ids = [mj_model.joint(n).id for n in C.JOINT_NAMES]
    np.testing.assert_array_equal(mj_model.jnt_range[joint_ids, 0], C.JOINT_LOWER_LIMITS)
    np.testing.assert_array_equal(mj_model.jnt_range[joint_ids, 1], C.JOINT_UPPER_LIMITS)
    assert all(mj_model.jnt_limited[joint_ids])
    np.testing.assert_allclose(mj_model.dof_armature[6:], C.ARMATURE_KG_M2)
    np.testing.assert_allclose(mj_model.actuator_forcerange, [[-C.TORQUE_LIMIT_NM, C.TORQUE_LIMIT_NM]] * 12)
    for foot in C.FOOT_NAMES:
        assert mj_model.geom(foot).size[0] == C.FOOT_RADIUS_M
        assert mj_model.site(foot).bodyid == mj_model.body(foot).id


def test_mujoco_actuator_force_is_the_pd_law(mj_model):
    data = mujoco.MjData(mj_model)
    q = C.NOMINAL_JOINT_POS.copy()
    dq = np.zeros(12)
    q_ref = C.NOMINAL_JOINT_POS.copy()
    # FL_HAA: 3.0 * 0.2 - 0.2 * 1.0 = 0.4 N m, inside the limit.
    q[0], dq[0] = 0.1, 1.0
    q_ref[0] = 0.3
    # FL_KFE: 3.0 * 1.0 = 3.0 N m, saturated at +1.9.
    q_ref[2] = q[2] + 1.0
    # HR_KFE: 3.0 * -0.5 - 0.2 * 2.0 = -1.9 N m, just at the limit.
    q_ref[11] = q[11] - 0.5
    dq[11] = 2.0
    data.qpos[2] = 1.0
    data.qpos[3] = 1.0
    data.qpos[mujoco_model.joint_qpos_indices(mj_model)] = q
    data.qvel[mujoco_model.joint_dof_indices(mj_model)] = dq
    data.ctrl[:] = q_ref
    mujoco.mj_forward(mj_model, data)
    expected = pd_torque(q, dq, q_ref)
    assert expected[0] == pytest.approx(0.4) and expected[2] == pytest.approx(1.9)
    assert expected[11] == pytest.approx(-1.9)
    np.testing.assert_allclose(data.actuator_force, expected, atol=1e-12)
    torques = data.sensordata[
        [mujoco_model.sensor_slices(mj_model)[n + "_torque"].start for n in C.JOINT_NAMES]
    ]
    np.testing.assert_allclose(torques, expected, atol=1e-12)


def test_mujoco_sensors_at_home_in_the_air(mj_model):
    data = mujoco.MjData(mj_model)
    mujoco_model.reset_to_home(mj_model, data)
    slices = mujoco_model.sensor_slices(mj_model)
    read = {name: data.sensordata[s] for name, s in slices.items()}
    np.testing.assert_allclose(read["base_pos"], [0.0, 0.0, C.SPAWN_HEIGHT_M])
    np.testing.assert_allclose(read["base_quat"], [1.0, 0.0, 0.0, 0.0])
    for foot in C.FOOT_NAMES:
        assert read[foot + "_touch"][0] == 0.0  # in the air
        assert 0.0 < read[foot + "_pos"][2] < C.SPAWN_HEIGHT_M
    np.testing.assert_allclose([read[n + "_pos"][0] for n in C.JOINT_NAMES], C.NOMINAL_JOINT_POS)
    # Left feet at +y, front feet at +x.
    assert read["FL_FOOT_pos"][0] > 0 and read["FL_FOOT_pos"][1] > 0
    assert read["HR_FOOT_pos"][0] < 0 and read["HR_FOOT_pos"][1] < 0


def test_unknown_friction_model_is_refused():
    with pytest.raises(ValueError, match="friction_model"):
        mujoco_model.build_spec(friction_model="sticky")


def test_floor_is_optional():
    spec = mujoco_model.build_spec(floor=False)
    assert mujoco_model.FLOOR_GEOM not in [g.name for g in spec.geoms]


# --- PyBullet -----------------------------------------------------------------------------------


@pytest.fixture
def pb_client():
    client = pb.connect(pb.DIRECT)
    pb.setGravity(0, 0, -C.GRAVITY_M_S2, physicsClientId=client)
    pb.setTimeStep(PYBULLET_DT_S, physicsClientId=client)
    plane = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=client)
    pb.createMultiBody(0, plane, physicsClientId=client)
    yield client
    pb.disconnect(client)


def test_pybullet_mass_joint_order_and_limits(pb_client):
    robot = pybullet_model.load_solo12(pb_client)
    assert robot.total_mass_kg() == pytest.approx(C.TOTAL_MASS_KG, abs=0.01)
    infos = [pb.getJointInfo(robot.body_id, i, physicsClientId=pb_client) for i in robot.joint_indices]
    assert tuple(info[1].decode() for info in infos) == C.JOINT_NAMES
    assert list(robot.joint_indices) == sorted(robot.joint_indices)  # constants order = URDF order
    np.testing.assert_allclose([info[8] for info in infos], C.JOINT_LOWER_LIMITS)
    np.testing.assert_allclose([info[9] for info in infos], C.JOINT_UPPER_LIMITS)
    np.testing.assert_allclose([info[10] for info in infos], C.TORQUE_LIMIT_NM)
    feet = [
        pb.getJointInfo(robot.body_id, i, physicsClientId=pb_client)[12].decode()
        for i in robot.foot_link_indices
    ]
    assert tuple(feet) == C.FOOT_NAMES
    np.testing.assert_allclose(robot.joint_positions(), C.NOMINAL_JOINT_POS)


def test_pybullet_refuses_non_finite_torques(pb_client):
    robot = pybullet_model.load_solo12(pb_client)
    with pytest.raises(ValueError, match="12 finite torques"):
        robot.apply_torques(np.full(12, np.nan))
    with pytest.raises(ValueError):
        robot.apply_torques(np.zeros(11))


# --- Standing in both engines -------------------------------------------------------------------


def _roll_pitch(quat_xyzw: np.ndarray) -> tuple[float, float]:
    roll, pitch, _ = roll_pitch_yaw(quat_xyzw, "xyzw")
    return float(roll), float(pitch)


def _stand_mujoco(friction_model: str) -> tuple[np.ndarray, np.ndarray]:
    """(base z, (roll, pitch)) per 5 ms step over the stand, MuJoCo's actuators doing the PD."""
    model = mujoco_model.build_model(timestep_s=0.005, friction_model=friction_model)
    data = mujoco.MjData(model)
    mujoco_model.reset_to_home(model, data)  # base at 0.25 m, ctrl = nominal pose
    heights, tilts = [], []
    while data.time < SETTLE_S + STAND_S - 1e-9:
        mujoco.mj_step(model, data)
        if data.time > SETTLE_S:
            w, x, y, z = data.qpos[3:7]
            heights.append(data.qpos[2])
            tilts.append(_roll_pitch(np.array([x, y, z, w])))
    return np.array(heights), np.array(tilts)


def _stand_pybullet(client: int) -> tuple[np.ndarray, np.ndarray]:
    """(base z, (roll, pitch)) per 1 ms step in PyBullet, pd_torque applied as joint torques."""
    robot = pybullet_model.load_solo12(client)  # base at 0.25 m, nominal pose
    robot.disable_default_motors()
    heights, tilts = [], []
    for step in range(int(round((SETTLE_S + STAND_S) / PYBULLET_DT_S))):
        q, dq = robot.joint_state()
        robot.apply_torques(pd_torque(q, dq, C.NOMINAL_JOINT_POS))
        pb.stepSimulation(physicsClientId=client)
        if (step + 1) * PYBULLET_DT_S > SETTLE_S:
            pos, quat = robot.base_pose()
            heights.append(pos[2])
            tilts.append(_roll_pitch(quat))
    return np.array(heights), np.array(tilts)


@pytest.mark.parametrize("friction_model", mujoco_model.FRICTION_MODELS)
def test_robot_stands_five_seconds_in_both_engines_at_the_same_height(pb_client, friction_model):
    mj_heights, mj_tilts = _stand_mujoco(friction_model)
    pb_heights, pb_tilts = _stand_pybullet(pb_client)
    for heights, tilts in ((mj_heights, mj_tilts), (pb_heights, pb_tilts)):
        assert heights.min() > 0.15, "the base sank or fell"
        assert np.abs(tilts).max() < 0.05, "the base tipped"
        # Settled: the last second moves less than 2 mm.
        assert np.ptp(heights[-len(heights) // 5 :]) < 0.002
    assert abs(mj_heights[-1] - pb_heights[-1]) < 0.03
