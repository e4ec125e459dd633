"""SOLO12 in PyBullet, loaded from the example-robot-data URDF with sphere feet.

`load_solo12(client_id)` writes the edited URDF (real limits, sphere feet,
absolute mesh paths; see urdf_source) to a temporary file, loads it with the
inertias of the file (URDF_USE_INERTIA_FROM_FILE: without it PyBullet
recomputes inertia from the collision shapes and the 2.5 kg robot gets wrong
inertias), and returns a Solo12PyBullet handle whose arrays are all in
constants.JOINT_NAMES order. Torque control needs the default velocity motors
off: call `disable_default_motors()` once, then `apply_torques(tau)` before
every stepSimulation.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pybullet as pb

from solo12_description import constants as C
from solo12_description.urdf_source import solo12_urdf_text

# Lateral friction of the feet; the ground's own friction multiplies with it
# in Bullet, and its default is 1.0.
FOOT_LATERAL_FRICTION = 1.0
# The ground's: sim_node's world and the hardware driver's PyBullet stand-in set it alike.
GROUND_LATERAL_FRICTION = 1.0


@dataclass(frozen=True)
class Solo12PyBullet:
    """One SOLO12 body in a PyBullet client; joint arrays in constants.JOINT_NAMES order."""

    client_id: int
    body_id: int
    joint_indices: tuple[int, ...]  # PyBullet joint index of each of C.JOINT_NAMES
    foot_link_indices: tuple[int, ...]  # PyBullet link index of each of C.FOOT_NAMES

    def disable_default_motors(self) -> None:
        """Switch off the velocity motors PyBullet puts on every joint, so torques act alone."""
        pb.setJointMotorControlArray(
            self.body_id,
            list(self.joint_indices),
            pb.VELOCITY_CONTROL,
            forces=[0.0] * C.NUM_JOINTS,
            physicsClientId=self.client_id,
        )

    def apply_torques(self, tau_nm: np.ndarray) -> None:
        """Joint torques (N m) for the next step; non-finite values are refused, not simulated."""
        tau = np.asarray(tau_nm, dtype=np.float64)
        if tau.shape != (C.NUM_JOINTS,) or not np.all(np.isfinite(tau)):
            raise ValueError(f"apply_torques needs 12 finite torques, got {tau!r}")
        pb.setJointMotorControlArray(
            self.body_id,
            list(self.joint_indices),
            pb.TORQUE_CONTROL,
            forces=tau.tolist(),
            physicsClientId=self.client_id,
        )

    def joint_positions(self) -> np.ndarray:
        """Joint angles (rad)."""
        states = pb.getJointStates(self.body_id, self.joint_indices, physicsClientId=self.client_id)
        return np.array([s[0] for s in states])

    def joint_velocities(self) -> np.ndarray:
        """Joint velocities (rad/s)."""
        states = pb.getJointStates(self.body_id, self.joint_indices, physicsClientId=self.client_id)
        return np.array([s[1] for s in states])

    def joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(positions rad, velocities rad/s) from one query."""
        states = pb.getJointStates(self.body_id, self.joint_indices, physicsClientId=self.client_id)
        return np.array([s[0] for s in states]), np.array([s[1] for s in states])

    def base_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """(position m in world, orientation quaternion x y z w world <- base) of base_link."""
        pos, quat = pb.getBasePositionAndOrientation(self.body_id, physicsClientId=self.client_id)
        return np.array(pos), np.array(quat)

    def base_twist_world(self) -> tuple[np.ndarray, np.ndarray]:
        """(linear m/s, angular rad/s) velocity of base_link in the world frame."""
        lin, ang = pb.getBaseVelocity(self.body_id, physicsClientId=self.client_id)
        return np.array(lin), np.array(ang)

    def base_twist_local(self) -> tuple[np.ndarray, np.ndarray]:
        """(linear m/s, angular rad/s) velocity of base_link in the base frame (ROS odom twist, IMU gyro)."""
        _, quat = self.base_pose()
        rot = np.array(pb.getMatrixFromQuaternion(quat)).reshape(3, 3)  # world <- base
        lin, ang = self.base_twist_world()
        return rot.T @ lin, rot.T @ ang

    def foot_positions(self) -> np.ndarray:
        """(4, 3) world positions (m) of the foot frames, FOOT_NAMES order."""
        states = pb.getLinkStates(self.body_id, self.foot_link_indices, physicsClientId=self.client_id)
        return np.array([s[4] for s in states])

    def reset_state(
        self,
        base_pos: Sequence[float] = (0.0, 0.0, C.SPAWN_HEIGHT_M),
        base_quat_xyzw: Sequence[float] = (0.0, 0.0, 0.0, 1.0),
        joint_pos: np.ndarray | None = None,
    ) -> None:
        """Teleport: base pose, joint angles (default nominal pose), all velocities zero."""
        q = C.NOMINAL_JOINT_POS if joint_pos is None else np.asarray(joint_pos, dtype=np.float64)
        cid = self.client_id
        pb.resetBasePositionAndOrientation(self.body_id, base_pos, base_quat_xyzw, physicsClientId=cid)
        pb.resetBaseVelocity(self.body_id, [0, 0, 0], [0, 0, 0], physicsClientId=cid)
        for index, angle in zip(self.joint_indices, q, strict=True):
            pb.resetJointState(self.body_id, index, float(angle), 0.0, physicsClientId=cid)

    def total_mass_kg(self) -> float:
        """Sum of the link masses (kg), base included."""
        cid = self.client_id
        links = range(-1, pb.getNumJoints(self.body_id, physicsClientId=cid))
        return float(sum(pb.getDynamicsInfo(self.body_id, i, physicsClientId=cid)[0] for i in links))


def _write_urdf_file() -> str:
    handle, path = tempfile.mkstemp(prefix="solo12_", suffix=".urdf")
    with os.fdopen(handle, "w") as f:
        f.write(solo12_urdf_text(sphere_feet=True, capsule_shanks=True))
    return path


def load_solo12(
    client_id: int,
    base_pos: Sequence[float] = (0.0, 0.0, C.SPAWN_HEIGHT_M),
    base_quat_xyzw: Sequence[float] = (0.0, 0.0, 0.0, 1.0),
    fixed_base: bool = False,
) -> Solo12PyBullet:
    """Load the SOLO12 into `client_id` at the nominal joint pose; raises RobotModelNotFound if missing."""
    path = _write_urdf_file()
    try:
        body_id = pb.loadURDF(
            path,
            basePosition=base_pos,
            baseOrientation=base_quat_xyzw,
            useFixedBase=fixed_base,
            flags=pb.URDF_USE_INERTIA_FROM_FILE,
            physicsClientId=client_id,
        )
    finally:
        os.unlink(path)

    joint_by_name: dict[str, int] = {}
    link_by_name: dict[str, int] = {}
    for index in range(pb.getNumJoints(body_id, physicsClientId=client_id)):
        info = pb.getJointInfo(body_id, index, physicsClientId=client_id)
        joint_by_name[info[1].decode()] = index
        link_by_name[info[12].decode()] = index
    revolute = [n for n, i in joint_by_name.items() if n in C.JOINT_NAMES]
    assert tuple(sorted(revolute, key=joint_by_name.get)) == C.JOINT_NAMES, (
        f"PyBullet joint order {revolute} != {C.JOINT_NAMES}"
    )
    robot = Solo12PyBullet(
        client_id=client_id,
        body_id=body_id,
        joint_indices=tuple(joint_by_name[n] for n in C.JOINT_NAMES),
        foot_link_indices=tuple(link_by_name[n] for n in C.FOOT_NAMES),
    )
    for index in robot.joint_indices:
        # URDF damping is 0 already; set it explicitly so the PD law alone damps.
        pb.changeDynamics(
            body_id,
            index,
            jointDamping=C.JOINT_DAMPING_NM_S_PER_RAD,
            linearDamping=0.0,
            angularDamping=0.0,
            physicsClientId=client_id,
        )
    pb.changeDynamics(body_id, -1, linearDamping=0.0, angularDamping=0.0, physicsClientId=client_id)
    for index in robot.foot_link_indices:
        pb.changeDynamics(body_id, index, lateralFriction=FOOT_LATERAL_FRICTION, physicsClientId=client_id)
    robot.reset_state(base_pos, base_quat_xyzw)
    return robot
