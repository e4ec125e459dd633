"""JointCommand <-> trajectory_msgs/JointTrajectory, the /joint_commands wire format.

What the actuator layer (sim_node, hardware_node) executes, per joint, is the
PD law's inputs: q_ref, dq_ref, kp, kd, tau_ff. No standard message carries
exactly that, so /joint_commands packs it into a JointTrajectory
(docs/interfaces.md):

    joint_names = the 12 joints (any order; matched by name)
    points[0]:  positions = q_ref (rad), velocities = dq_ref (rad/s), effort = tau_ff (N m)
    points[1]:  positions = kp (N m/rad), velocities = kd (N m s/rad)

Encode and decode only here. Decoding validates everything (names, counts,
finiteness, non-negative gains) and raises CommandError with a one-line
reason, so a consumer can log it and keep its last good command.
This module imports message types but no rclpy, so it works without a node.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from solo12_description import constants as C
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from solo12_pd_bridge.joint_order import JointNameError, name_permutation, ordered

FIELDS = ("q_ref", "dq_ref", "kp", "kd", "tau_ff")


class CommandError(ValueError):
    """A joint command that must not reach the actuators; str() is a one-line reason."""


@dataclass(frozen=True)
class JointCommand:
    """PD-law inputs for the 12 joints, each a float64 (12,) array in constants.JOINT_NAMES order."""

    q_ref: np.ndarray  # rad
    dq_ref: np.ndarray  # rad/s
    kp: np.ndarray  # N m / rad
    kd: np.ndarray  # N m s / rad
    tau_ff: np.ndarray  # N m

    def __post_init__(self) -> None:
        for field in FIELDS:
            value = np.array(getattr(self, field), dtype=np.float64)  # a copy: frozen means frozen
            if value.shape != (C.NUM_JOINTS,):
                raise CommandError(f"{field}: expected shape ({C.NUM_JOINTS},), got {value.shape}")
            if not np.all(np.isfinite(value)):
                raise CommandError(f"{field}: non-finite value")
            value.setflags(write=False)
            object.__setattr__(self, field, value)
        if np.any(self.kp < 0.0) or np.any(self.kd < 0.0):
            raise CommandError("negative kp or kd")

    @classmethod
    def passive(cls) -> JointCommand:
        """Zero gains and zero torque: the joints are free."""
        zeros = np.zeros(C.NUM_JOINTS)
        return cls(zeros, zeros, zeros, zeros, zeros)

    @classmethod
    def damping(cls, kd: float = C.SAFETY_KD_NM_S_PER_RAD) -> JointCommand:
        """Safety mode: no position gain, pure damping towards zero velocity."""
        zeros = np.zeros(C.NUM_JOINTS)
        return cls(zeros, zeros, zeros, np.full(C.NUM_JOINTS, kd), zeros)

    @classmethod
    def position(cls, q_ref: np.ndarray, kp: float, kd: float) -> JointCommand:
        """Hold positions q_ref with uniform gains, no feed-forward."""
        zeros = np.zeros(C.NUM_JOINTS)
        return cls(q_ref, zeros, np.full(C.NUM_JOINTS, kp), np.full(C.NUM_JOINTS, kd), zeros)

    def is_passive(self) -> bool:
        return not (np.any(self.kp) or np.any(self.kd) or np.any(self.tau_ff))

    def is_damping(self) -> bool:
        """The bridge's damping mode: kp 0, kd > 0 on every joint, no feed-forward, dq_ref 0."""
        no_drive = not (np.any(self.kp) or np.any(self.tau_ff) or np.any(self.dq_ref))
        return bool(no_drive and np.all(self.kd > 0.0))

    def describe(self) -> str:
        """One line: 'damping (kp 0, kd 0.1)', 'passive' or 'position (kp 3, kd 0.2)' (max per field)."""
        if self.is_passive():
            return "passive"
        gains = f"kp {float(np.max(self.kp)):g}, kd {float(np.max(self.kd)):g}"
        if self.is_damping():
            return f"damping ({gains})"
        tau = f", tau_ff {float(np.max(np.abs(self.tau_ff))):g}" if np.any(self.tau_ff) else ""
        return f"position ({gains}{tau})"


def encode(command: JointCommand, stamp=None, frame_id: str = "") -> JointTrajectory:
    """The JointTrajectory for a command; `stamp` is a builtin_interfaces/Time (or None)."""
    msg = JointTrajectory()
    if stamp is not None:
        msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.joint_names = list(C.JOINT_NAMES)
    references = JointTrajectoryPoint()
    references.positions = command.q_ref.tolist()
    references.velocities = command.dq_ref.tolist()
    references.effort = command.tau_ff.tolist()
    gains = JointTrajectoryPoint()
    gains.positions = command.kp.tolist()
    gains.velocities = command.kd.tolist()
    msg.points = [references, gains]
    return msg


def decode(msg: JointTrajectory) -> JointCommand:
    """The JointCommand a JointTrajectory carries; raises CommandError with a one-line reason."""
    try:
        perm = name_permutation(msg.joint_names)
    except JointNameError as error:
        raise CommandError(f"joint_names: {error}") from None
    if len(msg.points) != 2:
        raise CommandError(f"expected 2 points (references, gains), got {len(msg.points)}")
    references, gains = msg.points
    n = len(msg.joint_names)
    try:
        return JointCommand(
            q_ref=ordered(references.positions, perm, n, "points[0].positions (q_ref)"),
            dq_ref=ordered(references.velocities, perm, n, "points[0].velocities (dq_ref)"),
            kp=ordered(gains.positions, perm, n, "points[1].positions (kp)"),
            kd=ordered(gains.velocities, perm, n, "points[1].velocities (kd)"),
            tau_ff=ordered(references.effort, perm, n, "points[0].effort (tau_ff)"),
        )
    except CommandError:
        raise
    except ValueError as error:
        raise CommandError(str(error)) from None
