"""SOLO12 in MuJoCo, built at run time from the example-robot-data URDF.

`build_spec()` returns an editable mujoco.MjSpec (the terrain package attaches
its heightfields to it); `build_model()` compiles one. What the URDF import
alone does not give, and this module adds:

- a free joint "root" on base_link, and a "home" keyframe: base at
  SPAWN_HEIGHT_M, joints and actuator targets at NOMINAL_JOINT_POS;
- the real joint ranges (from urdf_source), armature ARMATURE_KG_M2;
- sphere feet (geoms and sites named FL_FOOT.. as constants.FOOT_NAMES);
- base/shoulder/upper-leg collision excludes: the base hull overlaps the
  upper legs, and those contacts would triple the step time;
- 12 position actuators named and ordered as constants.JOINT_NAMES with
  kp = KP_NM_PER_RAD, kv = KD_NM_S_PER_RAD, force range +-TORQUE_LIMIT_NM,
  i.e. MuJoCo evaluates pd_law.pd_torque (with dq_ref = 0,
  tau_ff = 0) at every physics step, ctrl being q_ref;
- sensors a batched trainer can read from sensordata alone (see
  `sensor_slices`).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import mujoco
import numpy as np

from solo12_description import constants as C
from solo12_description.urdf_source import (
    SHANK_CAPSULE_BOTTOM_Z_M,
    SHANK_CAPSULE_RADIUS_M,
    SHANK_CAPSULE_TOP_Z_M,
    solo12_urdf_tree,
)

ROOT_JOINT = "root"
FLOOR_GEOM = "floor"
IMU_SITE = "imu"
HOME_KEY = "home"
# Sensor names, in sensordata order. Frame sensors of the base and feet are in
# the world frame unless the name says local; quaternions are w x y z.
BASE_SENSORS = (
    ("base_pos", mujoco.mjtSensor.mjSENS_FRAMEPOS, 3),  # world, m
    ("base_quat", mujoco.mjtSensor.mjSENS_FRAMEQUAT, 4),  # world <- base, w x y z
    ("base_linvel", mujoco.mjtSensor.mjSENS_FRAMELINVEL, 3),  # world, m/s
    ("base_linvel_local", mujoco.mjtSensor.mjSENS_VELOCIMETER, 3),  # base frame, m/s
    ("base_gyro", mujoco.mjtSensor.mjSENS_GYRO, 3),  # base frame, rad/s
    ("base_accel", mujoco.mjtSensor.mjSENS_ACCELEROMETER, 3),  # base frame, m/s^2 (specific force)
)
FOOT_SENSOR_SUFFIXES = ("_pos", "_vel", "_touch")  # world m, world m/s, normal force N
JOINT_SENSOR_SUFFIXES = ("_pos", "_vel", "_torque")  # rad, rad/s, actuator force N m

# Contact parameters. Friction 1.0 (the URDF's lateral_friction; training
# randomises 0.5-1.25 on top). condim 3: point contact with sliding friction,
# no torsional/rolling friction, which a 16 mm foot hardly produces. solref
# stays at MuJoCo's (0.02 s, 1): critically damped, time constant above 2 x the
# 5 ms step, so the contact is stable at the training step.
FRICTION = (1.0, 0.005, 0.0001)
CONDIM = 3
# A touch sensor counts the contacts inside its site: a little bigger than the
# foot so contact points at the surface of the sphere are inside.
TOUCH_SITE_RADIUS_M = 1.25 * C.FOOT_RADIUS_M
# MuJoCo's soft contacts let a loaded foot creep sideways even well inside the
# friction cone: with Kp 3 the splayed legs then slide apart and the standing
# base sinks from 0.176 m to 0.143 m over 5 s (PyBullet and the real robot
# stay at 0.176 m). Two remedies, chosen by build_spec(friction_model=...):
# "noslip": three no-slip iterations remove the creep for a few us (CPU);
# "elliptic": elliptic cones with impratio 100 slow it to < 1 mm/s, for MuJoCo
# Warp, which has no no-slip solver.
FRICTION_MODELS = ("noslip", "elliptic")
# Collision geometry of the base and legs: the URDF's meshes, or primitives
# fitted to them. A mesh against a heightfield costs MuJoCo ~0.7 s per
# 1024-robot step on rough terrain (against ~0.03 s on a plane), so rough-terrain
# training uses "primitives": a box for the base and each shoulder, capsules for
# the upper legs, and for the shanks the same capsule PyBullet uses (it ends
# above the foot sphere, so only the feet touch the ground when walking).
COLLISION_MODELS = ("meshes", "primitives")
NOSLIP_ITERATIONS = 3
# Heightfield ground. MuJoCo collides a foot sphere with every triangular prism of an hfield it
# overlaps; near a cell edge some of those contacts sit on the prisms' side walls, with normals
# tilted 30-90 degrees, beside the true upward one. The no-slip pass then pins the foot against
# those walls, and the default soft contact (3 mm deep under load) reaches more of them.
# Measured with policies/solo12_flat (trained on the plane) on a level 5 cm hfield, 10 x 20 s
# of eval-mujoco: noslip + solref 0.02: 7 falls; no noslip: 2 falls; no noslip + solref 0.01:
# 0 falls, lin_vel_err 0.053 m/s (plane: 0.035); a box floor behaves exactly like the plane.
# solref 0.01 s is 2 x the 5 ms training step, the stiffest MuJoCo keeps stable.
HFIELD_SOLREF = (0.01, 1.0)
ELLIPTIC_IMPRATIO = 100.0


def _urdf_with_mujoco_compiler() -> str:
    tree = solo12_urdf_tree(sphere_feet=True)
    robot = tree.getroot()
    extension = ET.SubElement(robot, "mujoco")
    # strippath false: keep the absolute mesh paths; fusestatic false: keep the
    # foot links as bodies (they carry the foot mass and the foot frames);
    # discardvisual: visual meshes are copies of the collision ones.
    ET.SubElement(
        extension, "compiler", strippath="false", fusestatic="false", discardvisual="true", angle="radian"
    )
    return ET.tostring(robot, encoding="unicode")


def _add_excludes(spec: mujoco.MjSpec) -> None:
    # Parent/child pairs are excluded by MuJoCo already; base/upper-leg is a
    # grandparent pair, and the hip housing meshes reach into the base.
    for leg in C.LEGS:
        spec.add_exclude(bodyname1=C.BASE_LINK, bodyname2=f"{leg}_UPPER_LEG")
        spec.add_exclude(bodyname1=C.BASE_LINK, bodyname2=f"{leg}_SHOULDER")


def _add_feet(spec: mujoco.MjSpec) -> None:
    for foot in C.FOOT_NAMES:
        body = spec.body(foot)
        geoms = [g for g in body.geoms if g.type == mujoco.mjtGeom.mjGEOM_SPHERE]
        if len(geoms) != 1:
            raise RuntimeError(f"{foot}: expected one sphere collision geom from the URDF, got {len(geoms)}")
        geom = geoms[0]
        geom.name = foot
        geom.size = [C.FOOT_RADIUS_M, 0.0, 0.0]
        geom.friction = list(FRICTION)
        geom.condim = CONDIM
        # Foot geom drawn in the usual collision colour; site the size of the touch volume.
        body.add_site(
            name=foot, pos=[0.0, 0.0, 0.0], size=[TOUCH_SITE_RADIUS_M, 0.0, 0.0], rgba=[1, 0.4, 0.1, 0.3]
        )


def _add_actuators(spec: mujoco.MjSpec) -> None:
    for name in C.JOINT_NAMES:
        joint = spec.joint(name)
        joint.armature = C.ARMATURE_KG_M2
        # MuJoCo 4 takes damping as a polynomial in the joint velocity; only the
        # linear (viscous) coefficient is used.
        joint.damping = [C.JOINT_DAMPING_NM_S_PER_RAD, 0.0, 0.0]
        joint.frictionloss = C.JOINT_FRICTION_LOSS_NM
        actuator = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        # force = kp (ctrl - q) - kv dq, clipped: pd_law.pd_torque with q_ref = ctrl.
        actuator.set_to_position(kp=C.KP_NM_PER_RAD, kv=C.KD_NM_S_PER_RAD)
        actuator.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        actuator.forcerange = [-C.TORQUE_LIMIT_NM, C.TORQUE_LIMIT_NM]
        # Targets are not clipped, exactly as pd_torque does not clip q_ref.
        actuator.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE


def _add_sensors(spec: mujoco.MjSpec) -> None:
    S = mujoco.mjtSensor
    site, joint, actuator = mujoco.mjtObj.mjOBJ_SITE, mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_ACTUATOR

    def add(name: str, kind: mujoco.mjtSensor, objtype: mujoco.mjtObj, objname: str) -> None:
        spec.add_sensor(name=name, type=kind, objtype=objtype, objname=objname)

    for name, kind, _ in BASE_SENSORS:
        add(name, kind, site, IMU_SITE)
    for foot in C.FOOT_NAMES:
        add(foot + "_pos", S.mjSENS_FRAMEPOS, site, foot)
        add(foot + "_vel", S.mjSENS_FRAMELINVEL, site, foot)
        add(foot + "_touch", S.mjSENS_TOUCH, site, foot)
    for name in C.JOINT_NAMES:
        add(name + "_pos", S.mjSENS_JOINTPOS, joint, name)
        add(name + "_vel", S.mjSENS_JOINTVEL, joint, name)
    for name in C.JOINT_NAMES:
        add(name + "_torque", S.mjSENS_ACTUATORFRC, actuator, name)


def _mesh_geoms_to_primitives(spec: mujoco.MjSpec) -> None:
    """Replace each mesh collision geom by a primitive fitted to its bounding box."""
    mesh_geoms = [g for g in spec.geoms if g.type == mujoco.mjtGeom.mjGEOM_MESH]
    for i, geom in enumerate(mesh_geoms):
        geom.name = geom.name or f"collision_{i}"
    # The compiled model knows each mesh's frame (MuJoCo re-centres meshes on
    # their inertia) and bounding box in that frame.
    model = spec.compile()
    for geom in mesh_geoms:
        body_name = geom.parent.name
        g = model.geom(geom.name)
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, g.quat)
        rot = rot.reshape(3, 3)
        centre = g.pos + rot @ model.geom_aabb[g.id][:3]
        half = model.geom_aabb[g.id][3:]
        geom.meshname = ""
        if body_name.endswith("_LOWER_LEG"):
            # Same shank capsule as PyBullet's (urdf_source), at the mesh's lateral offset.
            geom.type = mujoco.mjtGeom.mjGEOM_CAPSULE
            y = float(centre[1])
            geom.fromto = [0.0, y, SHANK_CAPSULE_TOP_Z_M, 0.0, y, SHANK_CAPSULE_BOTTOM_Z_M]
            geom.size = [SHANK_CAPSULE_RADIUS_M, 0.0, 0.0]
        elif body_name.endswith("_UPPER_LEG"):
            # Capsule along the box's long axis, as thick as the box's narrower side.
            axis = int(np.argmax(half))
            radius = float(np.min(np.delete(half, axis)))
            half_length = float(half[axis]) - radius
            direction = rot[:, axis]
            ends = np.concatenate([centre + half_length * direction, centre - half_length * direction])
            geom.type = mujoco.mjtGeom.mjGEOM_CAPSULE
            geom.fromto = ends.tolist()
            geom.size = [radius, 0.0, 0.0]
        else:  # base and shoulders: the bounding box itself
            geom.type = mujoco.mjtGeom.mjGEOM_BOX
            geom.pos = centre.tolist()
            geom.quat = list(g.quat)
            geom.size = half.tolist()


def build_spec(
    floor: bool = True,
    timestep_s: float = 0.005,
    friction_model: str = "noslip",
    collision_model: str = "meshes",
) -> mujoco.MjSpec:
    """The SOLO12 as an MjSpec: free base, actuators, sensors, optional flat floor.

    friction_model: "noslip" (CPU MuJoCo) or "elliptic" (MuJoCo Warp); see FRICTION_MODELS.
    collision_model: "meshes" or "primitives"; see COLLISION_MODELS.
    """
    if friction_model not in FRICTION_MODELS:
        raise ValueError(f"friction_model {friction_model!r}: expected one of {FRICTION_MODELS}")
    if collision_model not in COLLISION_MODELS:
        raise ValueError(f"collision_model {collision_model!r}: expected one of {COLLISION_MODELS}")
    spec = mujoco.MjSpec.from_string(_urdf_with_mujoco_compiler())
    spec.modelname = "solo12"
    spec.option.timestep = timestep_s
    # implicitfast integrates the actuator damping kv implicitly: stable PD on
    # the 30 g shanks at the 5 ms training step.
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.gravity = [0.0, 0.0, -C.GRAVITY_M_S2]
    if friction_model == "noslip":
        spec.option.noslip_iterations = NOSLIP_ITERATIONS
    else:
        spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
        spec.option.impratio = ELLIPTIC_IMPRATIO

    base = spec.body(C.BASE_LINK)
    base.add_freejoint(name=ROOT_JOINT)
    base.add_site(name=IMU_SITE, pos=[0.0, 0.0, 0.0], size=[0.01, 0.0, 0.0])
    for geom in spec.geoms:
        if geom.type == mujoco.mjtGeom.mjGEOM_MESH:
            geom.friction = list(FRICTION)
            geom.condim = CONDIM
    _add_excludes(spec)
    if collision_model == "primitives":
        _mesh_geoms_to_primitives(spec)
    _add_feet(spec)
    _add_actuators(spec)
    _add_sensors(spec)

    joint_names = [j.name for j in spec.joints if j.type == mujoco.mjtJoint.mjJNT_HINGE]
    assert tuple(joint_names) == C.JOINT_NAMES, f"MuJoCo joint order {joint_names} != {C.JOINT_NAMES}"

    if floor:
        spec.worldbody.add_geom(
            name=FLOOR_GEOM,
            type=mujoco.mjtGeom.mjGEOM_PLANE,
            size=[0.0, 0.0, 0.05],  # infinite plane; 0.05 m is the grid spacing drawn
            friction=list(FRICTION),
            condim=CONDIM,
        )
    spec.worldbody.add_light(
        name="sun", pos=[0.0, 0.0, 3.0], dir=[0.0, 0.0, -1.0], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
    )

    home_qpos = np.concatenate([[0.0, 0.0, C.SPAWN_HEIGHT_M, 1.0, 0.0, 0.0, 0.0], C.NOMINAL_JOINT_POS])
    spec.add_key(name=HOME_KEY, qpos=home_qpos.tolist(), ctrl=C.NOMINAL_JOINT_POS.tolist())
    return spec


def use_heightfield_contacts(spec: mujoco.MjSpec, geom_name: str) -> None:
    """Contact settings for a heightfield ground geom (see HFIELD_SOLREF): no no-slip pass, and the
    geom's stiffer solref, friction and condim decide its contacts (priority over the robot's)."""
    geom = spec.geom(geom_name)
    if geom is None or geom.type != mujoco.mjtGeom.mjGEOM_HFIELD:
        raise ValueError(f"{geom_name!r} is not a heightfield geom of this spec")
    use_ground_contacts(spec, [geom_name])


def use_ground_contacts(spec: mujoco.MjSpec, geom_names: list[str]) -> None:
    """The heightfield's contact settings for every ground geom named (the hfield itself and the
    terrain's boxes standing in it), so a foot meets a stair tread as it meets the field."""
    spec.option.noslip_iterations = 0
    for name in geom_names:
        geom = spec.geom(name)
        if geom is None:
            raise ValueError(f"no geom {name!r} in this spec")
        set_ground_contact(geom)


def set_ground_contact(geom) -> None:
    """Ground contact parameters on one MjsGeom: priority over the robot's, HFIELD_SOLREF, friction."""
    geom.priority = 1
    geom.solref = list(HFIELD_SOLREF)
    geom.friction = list(FRICTION)
    geom.condim = CONDIM


def build_model(**kw) -> mujoco.MjModel:
    """Compiled SOLO12 model; keyword arguments as build_spec."""
    return build_spec(**kw).compile()


def reset_to_home(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """Base at SPAWN_HEIGHT_M, nominal joint pose and nominal actuator targets."""
    mujoco.mj_resetDataKeyframe(model, data, model.key(HOME_KEY).id)
    mujoco.mj_forward(model, data)


def sensor_slices(model: mujoco.MjModel) -> dict[str, slice]:
    """Sensor name -> slice of data.sensordata, for readers of sensordata only."""
    slices = {}
    for i in range(model.nsensor):
        start = int(model.sensor_adr[i])
        slices[model.sensor(i).name] = slice(start, start + int(model.sensor_dim[i]))
    return slices


def joint_qpos_indices(model: mujoco.MjModel) -> np.ndarray:
    """qpos addresses of the 12 joints in constants order."""
    return np.array([model.jnt_qposadr[model.joint(n).id] for n in C.JOINT_NAMES])


def joint_dof_indices(model: mujoco.MjModel) -> np.ndarray:
    """qvel addresses of the 12 joints in constants order."""
    return np.array([model.jnt_dofadr[model.joint(n).id] for n in C.JOINT_NAMES])
