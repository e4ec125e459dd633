"""MLP inference for the policy: a float64 reference and the fast float32 path the node runs.

The actor is a plain MLP: h = act(h @ W_i + b_i) for the hidden layers, a
linear output layer, after an optional observation normaliser
(obs - mean) / std. W_i has shape (in_features, out_features), i.e. torch's
Linear.weight transposed.

Why the fast path looks the way it does (measured on the 2-core Xeon of this
project, see `make bench-policy`): at batch 1 the cost is reading the 2.2 MB
of float32 weights, not arithmetic, and numpy's per-call overhead (~0.5 us
per ufunc) is the rest. So: one BLAS gemv per layer into preallocated
buffers, the bias folded into the matrix (the input buffer carries a trailing
1.0), and activations in place with no temporaries. torch (set_num_threads(1),
inference_mode, TorchScript) measures slower at batch 1 here.

The floor: one core has 2 MB of L2. The 741x512 layer alone (1.5 MB) runs
from L2 in ~16-20 us; all four layers (2.18 MB) no longer fit, so part of
every call streams from L3 (~30 GB/s) and the gemvs together take ~40 us.
Splitting the first layer into chunks visited in alternating order gained
under 5 %, not worth the code. Fewer bytes would need fp16 or bf16 weights: on a
random bundle of the real shape they miss the float64 reference by 4e-5 and
4e-4 (tolerance 1e-5), and numpy has no fp16 BLAS to run them fast anyway.
"""

import ctypes
from collections.abc import Sequence
from pathlib import Path

import numpy as np

ACTIVATIONS = ("elu", "relu", "tanh")


def limit_blas_threads(num_threads: int = 1) -> bool:
    """Make numpy's OpenBLAS use `num_threads` threads; True when it could.

    For a 741x512 gemv OpenBLAS starts a second thread by default; on a
    2-core machine shared with the sim that trades a few us of median for
    a p99 in the milliseconds. Same effect as OPENBLAS_NUM_THREADS=1 set
    before numpy is imported, but callable from a node that already imported it.
    """
    maps = Path("/proc/self/maps")
    if not maps.is_file():
        return False
    libraries = {line.split()[-1] for line in maps.read_text().splitlines() if "openblas" in line.lower()}
    for library in sorted(libraries):
        try:
            handle = ctypes.CDLL(library)
        except OSError:
            continue
        for symbol in ("openblas_set_num_threads64_", "openblas_set_num_threads"):
            setter = getattr(handle, symbol, None)
            if setter is not None:
                setter(ctypes.c_int(num_threads))
                return True
    return False


def check_activation(activation: str) -> str:
    if activation not in ACTIVATIONS:
        raise ValueError(f"unknown activation {activation!r}; supported: {list(ACTIVATIONS)}")
    return activation


def _activate_reference(h: np.ndarray, activation: str) -> np.ndarray:
    if activation == "elu":
        return np.where(h > 0.0, h, np.expm1(np.minimum(h, 0.0)))
    if activation == "relu":
        return np.maximum(h, 0.0)
    return np.tanh(h)


def reference_forward(
    layers: Sequence[tuple[np.ndarray, np.ndarray]],
    obs: np.ndarray,
    activation: str = "elu",
    obs_mean: np.ndarray | None = None,
    obs_std: np.ndarray | None = None,
) -> np.ndarray:
    """The MLP in float64, written for clarity: what every fast path must reproduce."""
    check_activation(activation)
    h = np.asarray(obs, dtype=np.float64)
    if obs_mean is not None:
        h = (h - obs_mean) / obs_std
    for i, (weight, bias) in enumerate(layers):
        h = h @ np.asarray(weight, dtype=np.float64) + bias
        if i < len(layers) - 1:
            h = _activate_reference(h, activation)
    return h


class FastMlp:
    """float32 MLP with preallocated buffers; `forward_one` for batch 1, `forward` for any batch.

    Not thread-safe: `forward_one` reuses its buffers, and returns a view into them
    that the next call overwrites (copy it if you keep it).
    """

    def __init__(
        self,
        layers: Sequence[tuple[np.ndarray, np.ndarray]],
        activation: str = "elu",
        obs_mean: np.ndarray | None = None,
        obs_std: np.ndarray | None = None,
    ) -> None:
        self.activation = check_activation(activation)
        self.layer_sizes = [int(layers[0][0].shape[0])] + [int(w.shape[1]) for w, _ in layers]
        self.input_size, self.output_size = self.layer_sizes[0], self.layer_sizes[-1]
        self._weights = [np.ascontiguousarray(w, dtype=np.float32) for w, _ in layers]
        self._biases = [np.ascontiguousarray(b, dtype=np.float32) for _, b in layers]
        # Bias folded into the matrix: [W; b] times [h, 1]; saves one ufunc call per layer.
        self._augmented = [
            np.ascontiguousarray(np.vstack([w, b[None, :]]))
            for w, b in zip(self._weights, self._biases, strict=True)
        ]
        # buffers[i] = [input of layer i, 1.0]; the output of layer i is written into buffers[i + 1][:-1].
        self._buffers = [np.ones(size + 1, dtype=np.float32) for size in self.layer_sizes]
        self._outputs = [self._buffers[i + 1][:-1] for i in range(len(layers))]
        self._scratch = [np.empty(size, dtype=np.float32) for size in self.layer_sizes[1:]]
        self._input = self._buffers[0][:-1]
        if obs_mean is None:
            self._mean = self._inv_std = None
        else:
            self._mean = np.ascontiguousarray(obs_mean, dtype=np.float32)
            self._inv_std = (1.0 / np.asarray(obs_std, dtype=np.float64)).astype(np.float32)

    def _activate_inplace(self, h: np.ndarray, scratch: np.ndarray) -> None:
        if self.activation == "elu":
            # ELU(h) = max(h, expm1(min(h, 0))), as expm1(h) > h for h < 0: three ufunc calls,
            # about half the time of a mask plus expm1(where=) here.
            np.minimum(h, 0.0, out=scratch)
            np.expm1(scratch, out=scratch)
            np.maximum(h, scratch, out=h)
        elif self.activation == "relu":
            np.maximum(h, 0.0, out=h)
        else:
            np.tanh(h, out=h)

    def forward_one(self, obs: np.ndarray) -> np.ndarray:
        """One observation (input_size,) -> action (output_size,), a view of an internal buffer."""
        x = self._input
        x[...] = obs  # casts to float32; numpy raises on a wrong shape
        if self._mean is not None:
            np.subtract(x, self._mean, out=x)
            np.multiply(x, self._inv_std, out=x)
        last = len(self._augmented) - 1
        for i, matrix in enumerate(self._augmented):
            out = self._outputs[i]
            np.dot(self._buffers[i], matrix, out=out)
            if i < last:
                self._activate_inplace(out, self._scratch[i])
        return self._outputs[last]

    def forward(self, obs: np.ndarray) -> np.ndarray:
        """Batched observations (..., input_size) -> actions (..., output_size), a new array."""
        h = np.asarray(obs, dtype=np.float32)
        if self._mean is not None:
            h = (h - self._mean) * self._inv_std
        last = len(self._weights) - 1
        for i, (weight, bias) in enumerate(zip(self._weights, self._biases, strict=True)):
            h = h @ weight
            h += bias
            if i < last:
                if self.activation == "elu":
                    np.maximum(h, np.expm1(np.minimum(h, 0.0)), out=h)
                elif self.activation == "relu":
                    np.maximum(h, 0.0, out=h)
                else:
                    np.tanh(h, out=h)
        return h
