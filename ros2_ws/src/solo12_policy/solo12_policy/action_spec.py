"""The policy's action -> joint targets, the one definition training, the node and the evaluators use.

q* = NOMINAL_JOINT_POS + ACTION_SCALE_RAD * clip(a, -clip, +clip), in JOINT_NAMES order. The clipped
action is also what the next observation shows as the previous action (obs_spec term "actions"),
so both come out of one call. The scale and the nominal pose are the robot's
(solo12_description.constants, checked against every bundle on load); the clip bound is the
training config's (tasks.EnvConfig.clip_actions), recorded per bundle as metadata
action.clip (solo12_policy.bundle). numpy in, float64 numpy out; a torch tensor stays torch on its
device and dtype (the training env on the GPU; solo12_description.arrays).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from solo12_description import constants as C
from solo12_description.arrays import as_float, constant, namespace


class ActionTargets(NamedTuple):
    action: np.ndarray  # (..., 12) the clipped action: the next observation's previous action
    q_target_rad: np.ndarray  # (..., 12) joint position targets


def check_action_clip(value: object) -> float:
    """The clip bound as a float, or ValueError (one line) unless it is a finite number > 0."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating | np.integer):
        raise ValueError(f"action clip must be a number, got {value!r}")
    bound = float(value)
    if not (math.isfinite(bound) and bound > 0.0):
        raise ValueError(f"action clip must be finite and > 0, got {value!r}")
    return bound


def targets_from_action(action: np.ndarray, action_clip: float) -> ActionTargets:
    """Clipped action and joint targets for raw policy actions (..., 12) (float64 for numpy)."""
    xp = namespace(action)
    clipped = xp.clip(as_float(xp, action), -action_clip, action_clip)
    return ActionTargets(clipped, constant(C.NOMINAL_JOINT_POS, clipped) + C.ACTION_SCALE_RAD * clipped)
