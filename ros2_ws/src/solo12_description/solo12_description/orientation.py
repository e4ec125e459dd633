"""Base yaw, roll and pitch from a world <- base quaternion, in either storage order (one function
for every user).

ROS messages and PyBullet store quaternions x y z w, MuJoCo w x y z (docs/interfaces.md,
"Frames and conventions"). The height map is yaw-aligned, so the height-map node, the sampler,
the training env and the evaluators all need the base yaw; the bridge's tilt limit, the demo's
fall count, the evaluators' scoring and the training's terminations need roll and pitch. They
take them from here, naming the order they hold, so a swapped order cannot slip in silently.
numpy in, numpy out (float64); torch tensors stay torch, on their device (solo12_description.arrays).
"""

from __future__ import annotations

import numpy as np

from solo12_description.arrays import as_float, namespace

QUATERNION_ORDERS = ("wxyz", "xyzw")


def quaternion_components(
    quat: np.ndarray, order: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(w, x, y, z) of quaternions (..., 4) stored in `order` ("wxyz": MuJoCo, "xyzw": ROS)."""
    q = as_float(namespace(quat), quat)
    if tuple(q.shape[-1:]) != (4,):
        raise ValueError(f"quaternion has shape {tuple(q.shape)}, expected (..., 4) in {order} order")
    if order == "wxyz":
        w, x, y, z = (q[..., i] for i in range(4))
    elif order == "xyzw":
        x, y, z, w = (q[..., i] for i in range(4))
    else:
        raise ValueError(f"quaternion order {order!r}: expected one of {QUATERNION_ORDERS}")
    return w, x, y, z


def yaw_from_quaternion(quat: np.ndarray, order: str) -> np.ndarray:
    """Yaw (rad, ZYX Euler, in (-pi, pi]) of world <- base quaternions (..., 4) -> (...).

    The homogeneous form atan2(2 (w z + x y), w^2 + x^2 - y^2 - z^2) equals the usual
    1 - 2 (y^2 + z^2) denominator on unit quaternions and ignores the length, so an IMU
    quaternion that drifted off unit length gives the same yaw.
    """
    w, x, y, z = quaternion_components(quat, order)
    return namespace(quat).atan2(2.0 * (w * z + x * y), w * w + x * x - y * y - z * z)


def roll_pitch_yaw(quat: np.ndarray, order: str) -> np.ndarray:
    """(..., 3) roll, pitch, yaw (rad, ZYX Euler) of world <- base quaternions (..., 4) in `order`.

    Roll and pitch take a unit quaternion (normalise a measured one first); the yaw is
    yaw_from_quaternion's, the one the height map turns with.
    """
    xp = namespace(quat)
    w, x, y, z = quaternion_components(quat, order)
    roll = xp.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = xp.asin(xp.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    return xp.stack([roll, pitch, yaw_from_quaternion(quat, order)], axis=-1)
