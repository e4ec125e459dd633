"""Map named joint arrays from messages onto constants.JOINT_NAMES order, and joint limits.

Messages name their joints and may list them in any order; inside the code
every (12,) array is in `constants.JOINT_NAMES` order. `name_permutation`
is the one place that checks a list of names (count, unknown, duplicate,
missing) and says in one line what is wrong. ROS-free: the codec, the safety
state machine, the sim and the hardware driver all use it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from solo12_description import constants as C

_INDEX = {name: i for i, name in enumerate(C.JOINT_NAMES)}


class JointNameError(ValueError):
    """A list of joint names that cannot be mapped onto the 12 SOLO12 joints."""


def name_permutation(names: Sequence[str]) -> np.ndarray:
    """Indices `perm` such that `values[perm]` puts a message's array in JOINT_NAMES order.

    Raises JointNameError with a one-line reason when the names are not exactly
    the 12 SOLO12 joints, each once.
    """
    names = list(names)
    if len(names) != C.NUM_JOINTS:
        raise JointNameError(f"expected {C.NUM_JOINTS} joint names, got {len(names)}")
    unknown = [n for n in names if n not in _INDEX]
    if unknown:
        raise JointNameError(f"unknown joint name(s) {unknown[:3]}")
    if len(set(names)) != len(names):
        duplicates = sorted({n for n in names if names.count(n) > 1})
        raise JointNameError(f"duplicate joint name(s) {duplicates}")
    # 12 distinct known names: none can be missing. Position in the message of each joint:
    perm = np.empty(C.NUM_JOINTS, dtype=np.intp)
    for message_index, name in enumerate(names):
        perm[_INDEX[name]] = message_index
    return perm


def ordered(values: Sequence[float], perm: np.ndarray, names_count: int, field: str) -> np.ndarray:
    """`values` (one per named joint) as a finite float64 (12,) array in JOINT_NAMES order.

    Raises ValueError with a one-line reason on a wrong count or a non-finite value.
    """
    array = np.asarray(values, dtype=np.float64)
    if array.shape != (names_count,):
        raise ValueError(f"{field}: expected {names_count} values, got {array.size}")
    array = array[perm]
    if not np.all(np.isfinite(array)):
        bad = [C.JOINT_NAMES[i] for i in np.flatnonzero(~np.isfinite(array))]
        raise ValueError(f"{field}: non-finite value for {bad[:3]}")
    return array


def clip_to_joint_limits(q_rad: np.ndarray) -> np.ndarray:
    """Joint positions clipped to the real SOLO12 limits (constants, not the URDF's +-10 rad)."""
    return np.clip(q_rad, C.JOINT_LOWER_LIMITS, C.JOINT_UPPER_LIMITS)
