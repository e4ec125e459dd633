"""What crosses between the host's numpy and the env's arrays on the physics device.

With the CPU backend the env's arrays are numpy and every function here is the plain numpy
operation. With MuJoCo Warp they are torch tensors on the physics device (`device` a torch
device string): the host keeps its numpy Generator for resets, commands and pushes, and sends
only the rows it drew (`put_rows`); what the host must read comes back through `to_host`.
"""

import numpy as np
import torch

# The env's array kinds: numpy on the host (float64, as the CPU env always computed) and torch on
# the device (float32, the precision of MuJoCo Warp's physics).
_DTYPES = {float: (np.float64, torch.float32), bool: (bool, torch.bool), int: (np.int64, torch.int64)}


def zeros(shape: tuple[int, ...], device: str | None, kind: type = float):
    """Zeros of kind float, bool or int: numpy (device None) or torch on `device`."""
    host, dev = _DTYPES[kind]
    return np.zeros(shape, dtype=host) if device is None else torch.zeros(shape, dtype=dev, device=device)


def full(shape: tuple[int, ...], value, device: str | None, kind: type = float):
    host, dev = _DTYPES[kind]
    return (
        np.full(shape, value, dtype=host)
        if device is None
        else torch.full(shape, value, dtype=dev, device=device)
    )


def to_device(values: np.ndarray, like, dtype=None):
    """Host values as an array on the device of `like`, in `dtype` (default like's; numpy like:
    the values themselves)."""
    if isinstance(like, np.ndarray):
        return values
    return torch.as_tensor(np.asarray(values)).to(
        device=like.device, dtype=like.dtype if dtype is None else dtype
    )


def ids_on(env_ids: np.ndarray, like):
    """Host env ids to index `like` with (numpy: the ids themselves)."""
    if isinstance(like, np.ndarray):
        return env_ids
    return torch.as_tensor(np.asarray(env_ids, dtype=np.int64)).to(like.device)


def put_rows(target, env_ids: np.ndarray, values) -> None:
    """target[env_ids] = values, for host values (numpy rows or a scalar) and a host or device target."""
    if isinstance(target, np.ndarray):
        target[env_ids] = values
        return
    if isinstance(values, np.ndarray):
        values = to_device(values, target)
    target[ids_on(env_ids, target)] = values


def to_host(values) -> np.ndarray:
    """A numpy array of host or device values (a device read waits for the device)."""
    if isinstance(values, np.ndarray):
        return values
    return values.detach().cpu().numpy()


def to_torch(values) -> torch.Tensor:
    """What rsl_rl takes: a numpy array as a CPU tensor (shared memory), a tensor as it is."""
    return torch.from_numpy(values) if isinstance(values, np.ndarray) else values


def from_host(values: np.ndarray, device: str | None):
    """Host values as the env's array on `device` (None: the values themselves); floats become
    the device's float32."""
    if device is None:
        return values
    tensor = torch.as_tensor(np.asarray(values))
    return tensor.to(device=device, dtype=torch.float32 if tensor.is_floating_point() else tensor.dtype)


class StagedUpload:
    """A small host array sent to the device every step without waiting for the device: from a
    pinned buffer with a non-blocking copy on CUDA (a copy from pageable memory would first wait
    for all the work queued before it, the step's physics included); a plain copy elsewhere.

    The buffer is rewritten on the next call: the env reads the device once per step after the
    copy was queued, so the copy is done by then."""

    def __init__(self, shape: tuple[int, ...], dtype: torch.dtype, device: str) -> None:
        self.cuda = str(device).startswith("cuda")
        self.buffer = torch.empty(shape, dtype=dtype, pin_memory=self.cuda)
        self.device = device

    def __call__(self, values: np.ndarray) -> torch.Tensor:
        self.buffer.numpy()[...] = values
        if self.cuda:
            return self.buffer.to(self.device, non_blocking=True)
        return self.buffer.clone()
