"""The learned terrain classifier (the paper's future work): a small CNN, run in numpy.

Why a CNN: under the Table III height noise (uniform +-0.1 m per cell, std 5.8 cm) a
2.5 cm stair riser or a 1.4 cm rough-slope bump is invisible cell by cell; it shows
only after averaging many cells along the structure's own extent (a riser's length, a
0.2 m bump). 3x3 convolutions with stride 2 pool exactly that way and learn where to
look; a dense layer on raw cells (the earlier MLP: 0.51 min recall on noisy maps)
cannot average an edge that may sit anywhere at any yaw.

Input (`map_channels`, shared with training/train_classifier.py): one channel per (kind, clip,
scale) triple, clipped to +-clip_m and divided by scale_m. Kind `relative`: heights
relative to the ground under the base (the class must not depend on absolute z);
with +-1 m / 0.25 m it keeps trench walls and bridge drops. Kind `plane_residual`:
heights minus the map's least-squares plane; with +-0.15 m / 0.05 m a slope is ~0
there and bumps and risers get a usable size, so the network need not learn to
subtract a plane under noise (clipping a tilted map instead distorts the noise).

Network: conv 3x3 (padding 1, stride s_i) + ReLU, ..., flatten in (row, column,
channel) order, dense + ReLU, ..., dense to the 6 class logits. The weights file is a
plain .npz (no pickle, so no code runs on load) with

    format              "solo12_terrain_cnn/1"
    classes             the class names, in output order (must equal TERRAIN_CLASSES)
    height_map_shape    (33, 21)
    input_kinds, input_clip_m, input_scale_m   per input channel
    conv_strides        (n_conv,) int
    conv{i}_w (3, 3, c_in, c_out) [float16 ok], conv{i}_b (c_out,)
    dense{i}_w (n_in, n_out) [float16 ok], dense{i}_b (n_out,)
    meta_*              free-form strings (training seed, command, ...)
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
from solo12_description.constants import HEIGHT_MAP_SHAPE, HEIGHT_MAP_X_M, HEIGHT_MAP_Y_M

from solo12_terrain_classifier.classes import TERRAIN_CLASSES
from solo12_terrain_classifier.height_map_check import check_height_maps

WEIGHTS_FORMAT = "solo12_terrain_cnn/1"
DEFAULT_WEIGHTS_PATH = Path(__file__).resolve().parent / "weights" / "terrain_cnn.npz"
# (kind, clip m, scale m) of each input channel; see the module docstring.
INPUT_CHANNELS_M = (("relative", 1.0, 0.25), ("plane_residual", 0.15, 0.05))
CHANNEL_KINDS = ("relative", "plane_residual")
# The reference height is the mean of the cells with |x| <= 0.1 m, |y| <= 0.05 m (15 cells):
# the ground under the base, averaged against noise (std 5.8 / sqrt(15) = 1.5 cm). A median of
# the whole map would do as well but np.partition costs ~15 ms for 1024 maps.
REFERENCE_HALF_SIZE_M = (0.1, 0.05)
_REFERENCE_CELLS = np.flatnonzero(
    (
        (np.abs(HEIGHT_MAP_X_M)[:, None] <= REFERENCE_HALF_SIZE_M[0] + 1e-9)
        & (np.abs(HEIGHT_MAP_Y_M)[None, :] <= REFERENCE_HALF_SIZE_M[1] + 1e-9)
    ).ravel()
)
_X, _Y = np.meshgrid(HEIGHT_MAP_X_M, HEIGHT_MAP_Y_M, indexing="ij")
# Orthonormal basis of the planes a + b x + c y over the grid: residual = z - Q (Q^T z).
_PLANE_BASIS = np.linalg.qr(np.stack([np.ones(_X.size), _X.ravel(), _Y.ravel()], axis=1))[0].astype(
    np.float32
)
# Maps per forward block: keeps the im2col buffers (~14 MB at 256 maps) in cache-sized pieces.
BLOCK_MAPS = 256


def map_channels(height_maps_m: np.ndarray, channels_m: tuple[tuple[str, float, float], ...]) -> np.ndarray:
    """(N, 693) absolute heights -> (N, 33, 21, len(channels_m)) float32 network input."""
    maps = np.asarray(height_maps_m, dtype=np.float32)
    n_maps = maps.shape[0]
    # Relative to the reference first, so float32 keeps mm resolution at any absolute z.
    relative = maps - maps[:, _REFERENCE_CELLS].mean(axis=1, keepdims=True)
    sources: dict[str, np.ndarray] = {}
    out = np.empty((n_maps, *HEIGHT_MAP_SHAPE, len(channels_m)), dtype=np.float32)
    for k, (kind, clip_m, scale_m) in enumerate(channels_m):
        if kind not in sources:
            if kind == "relative":
                source = relative
            elif kind == "plane_residual":
                source = relative - (relative @ _PLANE_BASIS) @ _PLANE_BASIS.T
            else:
                raise ValueError(f"unknown input channel kind {kind!r}; expected one of {CHANNEL_KINDS}")
            sources[kind] = source.reshape(n_maps, *HEIGHT_MAP_SHAPE)
        np.clip(sources[kind], -clip_m, clip_m, out=out[..., k])
        out[..., k] *= np.float32(1.0 / scale_m)
    return out


def conv_output_size(size: int, stride: int) -> int:
    """Output length of a 3-tap convolution with padding 1 (as torch: (size + 2 - 3) // stride + 1)."""
    return (size - 1) // stride + 1


def conv3x3_relu(x: np.ndarray, weight: np.ndarray, bias: np.ndarray, stride: int) -> np.ndarray:
    """(N, H, W, C_in) -> (N, H', W', C_out): 3x3 cross-correlation, zero padding 1, then ReLU.

    im2col (the 9 shifted views side by side) and one matmul; weight is (3, 3, C_in, C_out),
    i.e. torch's (C_out, C_in, 3, 3) permuted (2, 3, 1, 0).
    """
    n, h, w, c_in = x.shape
    h_out, w_out = conv_output_size(h, stride), conv_output_size(w, stride)
    padded = np.zeros((n, h + 2, w + 2, c_in), dtype=np.float32)
    padded[:, 1:-1, 1:-1, :] = x
    cols = np.empty((n, h_out, w_out, 3, 3, c_in), dtype=np.float32)
    span_y, span_x = stride * (h_out - 1) + 1, stride * (w_out - 1) + 1
    for ky in range(3):
        for kx in range(3):
            cols[:, :, :, ky, kx, :] = padded[:, ky : ky + span_y : stride, kx : kx + span_x : stride, :]
    out = cols.reshape(n * h_out * w_out, 9 * c_in) @ weight.reshape(9 * c_in, -1)
    out += bias
    np.maximum(out, 0.0, out=out)
    return out.reshape(n, h_out, w_out, -1)


def _float32(arrays: list[np.ndarray]) -> list[np.ndarray]:
    return [np.ascontiguousarray(a, dtype=np.float32) for a in arrays]


class LearnedClassifier:
    """Strided 3x3 CNN + dense head over `map_channels`; weights from a no-pickle .npz."""

    kind = "learned"

    def __init__(
        self,
        conv_weights: list[np.ndarray],
        conv_biases: list[np.ndarray],
        conv_strides: list[int],
        dense_weights: list[np.ndarray],
        dense_biases: list[np.ndarray],
        input_channels_m: tuple[tuple[str, float, float], ...] = INPUT_CHANNELS_M,
    ) -> None:
        channels = tuple((str(k), float(c), float(s)) for k, c, s in input_channels_m)
        if not channels or not all(k in CHANNEL_KINDS and c > 0.0 and s > 0.0 for k, c, s in channels):
            raise ValueError(
                f"input channels {channels}: need at least one, kinds in {CHANNEL_KINDS}, "
                "clip and scale positive"
            )
        if not (len(conv_weights) == len(conv_biases) == len(conv_strides)):
            raise ValueError("need one bias and one stride per convolution")
        if len(dense_weights) != len(dense_biases) or not dense_weights:
            raise ValueError("need one bias per dense layer and at least one dense layer")
        (h, w), c = HEIGHT_MAP_SHAPE, len(channels)
        for i, (kernel, b, s) in enumerate(zip(conv_weights, conv_biases, conv_strides, strict=True)):
            if kernel.shape[:3] != (3, 3, c) or kernel.ndim != 4 or b.shape != (kernel.shape[3],):
                raise ValueError(
                    f"conv {i}: weight {kernel.shape} / bias {b.shape} do not chain from {c} channels "
                    "(expected (3, 3, c_in, c_out) and (c_out,))"
                )
            if int(s) not in (1, 2):
                raise ValueError(f"conv {i}: stride {s}, expected 1 or 2")
            h, w, c = conv_output_size(h, int(s)), conv_output_size(w, int(s)), kernel.shape[3]
        width = h * w * c
        for i, (dense, b) in enumerate(zip(dense_weights, dense_biases, strict=True)):
            if dense.ndim != 2 or dense.shape[0] != width or b.shape != (dense.shape[1],):
                raise ValueError(
                    f"dense {i}: weight {dense.shape} / bias {b.shape} do not chain from width {width}"
                )
            width = dense.shape[1]
        if width != len(TERRAIN_CLASSES):
            raise ValueError(f"network has {width} outputs; expected {len(TERRAIN_CLASSES)} classes")
        for name, array in (
            *((f"conv {i}", a) for i, a in enumerate([*conv_weights, *conv_biases])),
            *((f"dense {i}", a) for i, a in enumerate([*dense_weights, *dense_biases])),
        ):
            if not np.isfinite(array).all():
                raise ValueError(f"{name}: non-finite weights")
        self.conv_weights, self.conv_biases = _float32(conv_weights), _float32(conv_biases)
        self.conv_strides = [int(s) for s in conv_strides]
        self.dense_weights, self.dense_biases = _float32(dense_weights), _float32(dense_biases)
        self.input_channels_m = channels

    @classmethod
    def from_file(cls, path: str | Path) -> LearnedClassifier:
        """Load and validate a weights file; FileNotFoundError / ValueError with the reason."""
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(
                f"learned terrain classifier weights not found at {path}; "
                "train them with `make train-classifier` (python -m training.train_classifier)"
            )
        try:
            with np.load(path, allow_pickle=False) as data:
                arrays = {key: data[key] for key in data.files}
        except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
            raise ValueError(f"{path}: not a readable .npz weights file ({exc})") from exc
        fmt = str(arrays.get("format", ""))
        if fmt != WEIGHTS_FORMAT:
            raise ValueError(f"{path}: format {fmt!r}, expected {WEIGHTS_FORMAT!r}")
        classes = tuple(str(c) for c in arrays.get("classes", ()))
        if classes != TERRAIN_CLASSES:
            raise ValueError(f"{path}: classes {classes} differ from TERRAIN_CLASSES {TERRAIN_CLASSES}")
        shape = tuple(int(v) for v in arrays.get("height_map_shape", ()))
        if shape != HEIGHT_MAP_SHAPE:
            raise ValueError(f"{path}: height map shape {shape}, expected {HEIGHT_MAP_SHAPE}")
        try:
            kinds, clips, scales = arrays["input_kinds"], arrays["input_clip_m"], arrays["input_scale_m"]
            strides = [int(s) for s in arrays["conv_strides"].ravel()]
            n_dense = sum(1 for key in arrays if key.startswith("dense") and key.endswith("_w"))
            conv = [(arrays[f"conv{i}_w"], arrays[f"conv{i}_b"]) for i in range(len(strides))]
            dense = [(arrays[f"dense{i}_w"], arrays[f"dense{i}_b"]) for i in range(n_dense)]
        except KeyError as exc:
            raise ValueError(f"{path}: missing array {exc}") from None
        if not (kinds.shape == clips.shape == scales.shape) or clips.ndim != 1:
            raise ValueError(
                f"{path}: input_kinds {kinds.shape}, input_clip_m {clips.shape} and "
                f"input_scale_m {scales.shape} must be equal-length vectors"
            )
        if kinds.dtype.kind != "U":
            raise ValueError(f"{path}: input_kinds must be strings, got dtype {kinds.dtype}")
        try:
            return cls(
                [w for w, _ in conv],
                [b for _, b in conv],
                strides,
                [w for w, _ in dense],
                [b for _, b in dense],
                tuple(zip(kinds.tolist(), clips.tolist(), scales.tolist(), strict=True)),
            )
        except ValueError as exc:
            raise ValueError(f"{path}: {exc}") from None

    def save(self, path: str | Path, **metadata: str) -> None:
        """Write the weights file (metadata: extra string fields such as the training seed)."""
        arrays: dict[str, np.ndarray] = {
            "format": np.array(WEIGHTS_FORMAT),
            "classes": np.array(TERRAIN_CLASSES),
            "height_map_shape": np.array(HEIGHT_MAP_SHAPE, dtype=np.int64),
            "input_kinds": np.array([k for k, _, _ in self.input_channels_m]),
            "input_clip_m": np.array([c for _, c, _ in self.input_channels_m]),
            "input_scale_m": np.array([s for _, _, s in self.input_channels_m]),
            "conv_strides": np.array(self.conv_strides, dtype=np.int64),
        }
        # Weights as float16 halve the file (logits move by ~1e-3); biases stay float32.
        for i, (w, b) in enumerate(zip(self.conv_weights, self.conv_biases, strict=True)):
            arrays[f"conv{i}_w"], arrays[f"conv{i}_b"] = w.astype(np.float16), b
        for i, (w, b) in enumerate(zip(self.dense_weights, self.dense_biases, strict=True)):
            arrays[f"dense{i}_w"], arrays[f"dense{i}_b"] = w.astype(np.float16), b
        for key, value in metadata.items():
            arrays[f"meta_{key}"] = np.array(str(value))
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(path, **arrays)

    def logits(self, height_maps_m: np.ndarray) -> np.ndarray:
        """(N, 693) absolute heights -> (N, 6) class logits."""
        maps = check_height_maps(height_maps_m)
        out = np.empty((maps.shape[0], len(TERRAIN_CLASSES)), dtype=np.float32)
        for start in range(0, maps.shape[0], BLOCK_MAPS):
            block = slice(start, start + BLOCK_MAPS)
            out[block] = self._forward(map_channels(maps[block], self.input_channels_m))
        return out

    def _forward(self, x: np.ndarray) -> np.ndarray:
        for w, b, s in zip(self.conv_weights, self.conv_biases, self.conv_strides, strict=True):
            x = conv3x3_relu(x, w, b, s)
        x = x.reshape(x.shape[0], -1)
        last = len(self.dense_weights) - 1
        for i, (w, b) in enumerate(zip(self.dense_weights, self.dense_biases, strict=True)):
            x = x @ w + b
            if i < last:
                np.maximum(x, 0.0, out=x)
        return x

    def classify(self, height_maps_m: np.ndarray) -> np.ndarray:
        return np.argmax(self.logits(height_maps_m), axis=1).astype(np.int64)
