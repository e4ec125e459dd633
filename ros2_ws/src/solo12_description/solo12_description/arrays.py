"""One formula for numpy arrays and torch tensors: the array namespace of the inputs.

The robot's shared formulas (orientation, observation, action targets) and the training env's
bookkeeping are written once against the Python array API (array_api_compat). numpy inputs, and
lists or scalars, get array_api_compat's numpy namespace (with numpy's own clip), whose functions
are numpy's: they keep float64 and give numpy's results bit for bit, so the ROS nodes see no
change. torch tensors get torch on their own device in their own float dtype (float32 for MuJoCo
Warp's physics), so the training env can keep its per-step arithmetic on the GPU.

torch is never imported here: a tensor can only come from a process that imported it.
"""

from __future__ import annotations

import types
from typing import Any

import array_api_compat
import numpy as np
from array_api_compat import numpy as _compat_numpy


def _make_numpy_namespace() -> types.SimpleNamespace:
    """array_api_compat's numpy namespace, but for clip numpy's own: the compat clip casts its
    bounds in Python on every call, which tripled the policy node's observation build (~100 us of
    ~200 at batch 1, measured); numpy inputs are float64 here, where the two give the same values."""
    names = {name: getattr(_compat_numpy, name) for name in dir(_compat_numpy) if not name.startswith("__")}
    return types.SimpleNamespace(**{**names, "clip": np.clip})


numpy_namespace = _make_numpy_namespace()


def is_tensor(array: Any) -> bool:
    """A torch tensor (on any device): the inputs that take the device path of a shared formula."""
    return array_api_compat.is_torch_array(array)


def namespace(*arrays: Any) -> Any:
    """torch's array namespace if any input is a torch tensor, else numpy's (lists, scalars too)."""
    tensors = [a for a in arrays if is_tensor(a)]
    return array_api_compat.array_namespace(*tensors) if tensors else numpy_namespace


def is_numpy(xp: Any) -> bool:
    return xp is numpy_namespace


def float_dtype(xp: Any, like: Any = None) -> Any:
    """The working float dtype: float64 for numpy (as the numpy code always computed), else the
    dtype of the tensor `like` if it is a float tensor, else float32."""
    if is_numpy(xp):
        return xp.float64
    if like is not None and is_tensor(like) and like.is_floating_point():
        return like.dtype
    return xp.float32


def as_float(xp: Any, value: Any, like: Any = None) -> Any:
    """value as a float array of xp: np.asarray(value, float64) for numpy, for torch a tensor of
    float_dtype on the device of `like` (or of value)."""
    if is_numpy(xp):
        return np.asarray(value, dtype=np.float64)
    ref = like if like is not None else value
    device = array_api_compat.device(ref) if is_tensor(ref) else None
    return xp.asarray(value, dtype=float_dtype(xp, ref), device=device)


_CONSTANTS: dict[tuple, tuple[Any, Any]] = {}


def constant(value: np.ndarray, like: Any, dtype: Any = None) -> Any:
    """A numpy constant (e.g. constants.NOMINAL_JOINT_POS, an index array) in the namespace and
    on the device of `like`, in `dtype` (default like's): the numpy array itself for numpy, for
    torch a tensor made once per device and dtype (a host-to-device copy every step would cost a
    synchronisation on CUDA). Constants only (module or object lifetime): each one is kept."""
    if not is_tensor(like):
        return value
    dtype = like.dtype if dtype is None else dtype
    key = (id(value), like.device, dtype)
    hit = _CONSTANTS.get(key)
    if hit is None:
        xp = array_api_compat.array_namespace(like)
        # The entry keeps `value` alive, so its id cannot name another array later.
        # A copy: on the CPU a tensor would share the (often read-only) numpy memory.
        hit = (value, xp.asarray(np.array(value), dtype=dtype, device=like.device))
        _CONSTANTS[key] = hit
    return hit[1]
