"""Batched rotation helpers for MuJoCo's w x y z quaternions (world <- base)."""

import numpy as np
from solo12_description.orientation import roll_pitch_yaw


def quat_wxyz_to_rpy(quat_wxyz: np.ndarray) -> np.ndarray:
    """(N, 3) roll, pitch, yaw (rad, ZYX Euler) of (N, 4) MuJoCo world <- base quaternions."""
    return roll_pitch_yaw(quat_wxyz, "wxyz")


def rotate_world_to_base(quat_wxyz: np.ndarray, vec_world: np.ndarray) -> np.ndarray:
    """R^T v for (N, 4) world <- base quaternions and (N, 3) world vectors."""
    q = np.asarray(quat_wxyz, dtype=np.float64)
    w = q[:, :1]
    u = -q[:, 1:]  # conjugate: base <- world
    v = np.asarray(vec_world, dtype=np.float64)
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)
