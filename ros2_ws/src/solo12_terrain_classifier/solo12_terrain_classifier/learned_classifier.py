"""The learned terrain classifier (the paper's future work): a small MLP, run in numpy.

Input features come from `map_features`, shared with train_classifier.py so
training and inference see the same numbers: heights relative to the ground
under the base (the class must not depend on absolute z), clipped to
+-FEATURE_CLIP_M and divided by FEATURE_SCALE_M. The weights file is a plain .npz (no
pickle, so no code runs on load) with

    format          "solo12_terrain_mlp/1"
    classes         the class names, in output order (must equal TERRAIN_CLASSES)
    height_map_shape (33, 21)
    feature_clip_m, feature_scale_m   the input clip and scale used in training
    w0, b0, w1, b1, ..., wK, bK   dense layers (x @ w + b; w stored float16), ReLU
                    between them, logits out
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
from solo12_description.constants import HEIGHT_MAP_SHAPE, HEIGHT_MAP_SIZE, HEIGHT_MAP_X_M, HEIGHT_MAP_Y_M

from solo12_terrain_classifier.classes import TERRAIN_CLASSES
from solo12_terrain_classifier.classifier import check_height_maps

WEIGHTS_FORMAT = "solo12_terrain_mlp/1"
DEFAULT_WEIGHTS_PATH = Path(__file__).resolve().parent / "weights" / "terrain_mlp.npz"
# Trench walls are 0.8 m, bridge drops 2 m: +-1 m keeps both visible while one deep pit
# cannot swamp the rest of the input; dividing by 0.25 m brings a 2.5 cm step to 0.1.
FEATURE_CLIP_M = 1.0
FEATURE_SCALE_M = 0.25
# The reference height is the mean of the cells with |x| <= 0.1 m, |y| <= 0.05 m (15 cells):
# the ground under the base, averaged against noise. (A median of the whole map would do as
# well but np.partition costs ~15 ms for 1024 maps; this costs ~0.03 ms.)
REFERENCE_HALF_SIZE_M = (0.1, 0.05)
_REFERENCE_CELLS = np.flatnonzero(
    (
        (np.abs(HEIGHT_MAP_X_M)[:, None] <= REFERENCE_HALF_SIZE_M[0] + 1e-9)
        & (np.abs(HEIGHT_MAP_Y_M)[None, :] <= REFERENCE_HALF_SIZE_M[1] + 1e-9)
    ).ravel()
)


_NX, _NY = HEIGHT_MAP_SHAPE
# 693 heights + 31 x 21 |d2z/dx2| + 33 x 19 |d2z/dy2| = 1971 inputs.
FEATURE_SIZE = HEIGHT_MAP_SIZE + (_NX - 2) * _NY + _NX * (_NY - 2)


def map_features(
    height_maps_m: np.ndarray, clip_m: float = FEATURE_CLIP_M, scale_m: float = FEATURE_SCALE_M
) -> np.ndarray:
    """(N, 693) absolute heights -> (N, FEATURE_SIZE) float32 network input.

    The heights relative to the ground under the base, then the absolute second
    differences along x and along y (z[i+1] - 2 z[i] + z[i-1]), all clipped to +-clip_m
    and divided by scale_m. A dense layer on heights alone sees where things are but
    cannot count step edges or bumps that sit anywhere at any yaw; on |second
    differences| it can with one weighted sum, and a plane (a slope) is zero there, so
    bumps on a slope stand out. (With the same training budget, 3000 maps per class and 15
    epochs, |first differences| instead reached 0.91 clean validation accuracy, these 0.985.)
    """
    maps = np.asarray(height_maps_m, dtype=np.float32)
    n_maps = maps.shape[0]
    out = np.empty((n_maps, FEATURE_SIZE), dtype=np.float32)
    reference = maps[:, _REFERENCE_CELLS].mean(axis=1, keepdims=True)
    np.subtract(maps, reference, out=out[:, :HEIGHT_MAP_SIZE])
    grid = maps.reshape(n_maps, _NX, _NY)
    n_ddx = (_NX - 2) * _NY
    ddx = out[:, HEIGHT_MAP_SIZE : HEIGHT_MAP_SIZE + n_ddx].reshape(n_maps, _NX - 2, _NY)
    ddy = out[:, HEIGHT_MAP_SIZE + n_ddx :].reshape(n_maps, _NX, _NY - 2)
    np.subtract(grid[:, 2:, :], grid[:, 1:-1, :], out=ddx)
    ddx -= grid[:, 1:-1, :]
    ddx += grid[:, :-2, :]
    np.subtract(grid[:, :, 2:], grid[:, :, 1:-1], out=ddy)
    ddy -= grid[:, :, 1:-1]
    ddy += grid[:, :, :-2]
    curvature = out[:, HEIGHT_MAP_SIZE:]
    np.abs(curvature, out=curvature)
    np.clip(out, -clip_m, clip_m, out=out)
    out *= np.float32(1.0 / scale_m)
    return out


class LearnedClassifier:
    """Dense ReLU network over `map_features`; weights from a no-pickle .npz."""

    kind = "learned"

    def __init__(
        self,
        weights: list[np.ndarray],
        biases: list[np.ndarray],
        feature_clip_m: float = FEATURE_CLIP_M,
        feature_scale_m: float = FEATURE_SCALE_M,
    ) -> None:
        if len(weights) != len(biases) or not weights:
            raise ValueError("need one bias per weight matrix and at least one layer")
        width = FEATURE_SIZE
        for i, (w, b) in enumerate(zip(weights, biases, strict=True)):
            if w.ndim != 2 or w.shape[0] != width or b.shape != (w.shape[1],):
                raise ValueError(
                    f"layer {i}: weight {w.shape} / bias {b.shape} do not chain from width {width}"
                )
            if not (np.isfinite(w).all() and np.isfinite(b).all()):
                raise ValueError(f"layer {i}: non-finite weights")
            width = w.shape[1]
        if width != len(TERRAIN_CLASSES):
            raise ValueError(f"network has {width} outputs; expected {len(TERRAIN_CLASSES)} classes")
        self.weights = [np.ascontiguousarray(w, dtype=np.float32) for w in weights]
        self.biases = [np.ascontiguousarray(b, dtype=np.float32) for b in biases]
        if not (feature_clip_m > 0.0 and feature_scale_m > 0.0):
            raise ValueError(f"feature clip {feature_clip_m} and scale {feature_scale_m} must be positive")
        self.feature_clip_m = float(feature_clip_m)
        self.feature_scale_m = float(feature_scale_m)

    @classmethod
    def from_file(cls, path: str | Path) -> LearnedClassifier:
        """Load and validate a weights file; FileNotFoundError / ValueError with the reason."""
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(
                f"learned terrain classifier weights not found at {path}; "
                "train them with `python -m solo12_terrain_classifier.train_classifier`"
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
        n_layers = sum(1 for key in arrays if key.startswith("w") and key[1:].isdigit())
        try:
            weights = [arrays[f"w{i}"] for i in range(n_layers)]
            biases = [arrays[f"b{i}"] for i in range(n_layers)]
        except KeyError as exc:
            raise ValueError(f"{path}: missing layer array {exc}") from None
        try:
            clip_m, scale_m = float(arrays["feature_clip_m"]), float(arrays["feature_scale_m"])
        except KeyError as exc:
            raise ValueError(f"{path}: missing {exc}") from None
        try:
            return cls(weights, biases, feature_clip_m=clip_m, feature_scale_m=scale_m)
        except ValueError as exc:
            raise ValueError(f"{path}: {exc}") from None

    def save(self, path: str | Path, **metadata: str) -> None:
        """Write the weights file (metadata: extra string fields such as the training seed)."""
        arrays: dict[str, np.ndarray] = {
            "format": np.array(WEIGHTS_FORMAT),
            "classes": np.array(TERRAIN_CLASSES),
            "height_map_shape": np.array(HEIGHT_MAP_SHAPE, dtype=np.int64),
            "feature_clip_m": np.array(self.feature_clip_m),
            "feature_scale_m": np.array(self.feature_scale_m),
        }
        # Weight matrices as float16 halve the file (the logits move by ~1e-3); biases stay float32.
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            arrays[f"w{i}"], arrays[f"b{i}"] = w.astype(np.float16), b
        for key, value in metadata.items():
            arrays[f"meta_{key}"] = np.array(str(value))
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(path, **arrays)

    def logits(self, height_maps_m: np.ndarray) -> np.ndarray:
        """(N, 693) absolute heights -> (N, 6) class logits."""
        x = map_features(check_height_maps(height_maps_m), self.feature_clip_m, self.feature_scale_m)
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            x = x @ w + b
            if i < last:
                np.maximum(x, 0.0, out=x)
        return x

    def classify(self, height_maps_m: np.ndarray) -> np.ndarray:
        return np.argmax(self.logits(height_maps_m), axis=1).astype(np.int64)
