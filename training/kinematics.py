"""Batched rotation helpers for MuJoCo's w x y z quaternions (world <- base), numpy or torch
(solo12_description.arrays: numpy stays float64 numpy, tensors stay on their device)."""

import numpy as np
from solo12_description.arrays import as_float, namespace
from solo12_description.orientation import roll_pitch_yaw


def quat_wxyz_to_rpy(quat_wxyz: np.ndarray) -> np.ndarray:
    """(N, 3) roll, pitch, yaw (rad, ZYX Euler) of (N, 4) MuJoCo world <- base quaternions."""
    return roll_pitch_yaw(quat_wxyz, "wxyz")


def rotate_world_to_base(quat_wxyz: np.ndarray, vec_world: np.ndarray) -> np.ndarray:
    """R^T v for (N, 4) world <- base quaternions and (N, 3) world vectors."""
    xp = namespace(quat_wxyz, vec_world)
    q = as_float(xp, quat_wxyz)
    w = q[:, :1]
    u = -q[:, 1:]  # conjugate: base <- world
    v = as_float(xp, vec_world, like=q)
    t = 2.0 * xp.linalg.cross(u, v)
    return v + w * t + xp.linalg.cross(u, t)
