"""The paper's terrain rule, vectorised over N height maps, plus the classes the reward tables need.

Trench and bridge follow the paper (Fig. 4): compare the mean heights of the
two longitudinal side stripes (|y| >= 0.2 m) with the middle stripe
(|y| <= 0.15 m). Trench when *both* sides stand well above the middle, bridge
when the middle stands well above *both* sides; the paper code's thresholds
work out to about 0.12 m and 0.3 m on mean heights (here 0.25 m and 0.3 m, see
RuleThresholds). Requiring both sides (not their average) keeps a single wall
or a step seen side-on from reading as a trench. The stripes are averaged over
the rows near the base (|x| <= x_window_m), so the label flips as the base,
not the map's front edge, enters the corridor. Every other feature uses the
same rows.

The other classes come from a plane fit z = a + b x + c y of those rows:
- stairs: the height changes in discrete jumps (most neighbour differences of
  the map are ~0, several are large), the jumps mostly share one sign (a
  flight goes one way) and there are several per metre (steps, not the edge
  of one box);
- rough: the residual of the plane fit is large, or the map has jumps that
  are not a staircase (boxes, stepping stones);
- slope: a significant plane gradient with a small residual;
- flat: everything else.

Given torch tensors (the training env on MuJoCo Warp) `classify` runs on their device: the same
features from the same precomputed matrix (a device copy made once), thresholded by the same
`classify_features` (written once for both, against the array namespace). `features` has a
second body for tensors: it computes the step statistics for every map and keeps them where the
numpy body would compute them (the numpy one picks those maps out first, a data-dependent subset
a device would have to be asked for), and its sums over a map run in float64 (numpy's are
float32 matmul/einsum; float64 also keeps a GPU's TF32 matmul out). A feature that sits within
float32 rounding of a threshold can so fall on the other side of it than in numpy: measured in
tests/test_terrain_device.py. torch is never imported here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from solo12_description.arrays import is_tensor, namespace
from solo12_description.constants import HEIGHT_MAP_SHAPE, HEIGHT_MAP_SIZE, HEIGHT_MAP_X_M, HEIGHT_MAP_Y_M

from solo12_terrain_classifier.classes import BRIDGE, FLAT, ROUGH, SLOPE, STAIRS, TRENCH
from solo12_terrain_classifier.height_map_check import check_height_maps

GRID_STEP_M = float(HEIGHT_MAP_X_M[1] - HEIGHT_MAP_X_M[0])  # 0.05 m


@dataclass(frozen=True)
class RuleThresholds:
    """Thresholds of the rule (m unless named otherwise).

    Tuned on generated maps (dataset.py, seeds 4242/4343, never the evaluation's): a grid
    search for the best minimum recall on clean maps with trench and bridge recall and
    precision >= 0.97. The paper code's trench threshold (~0.12 m) lets stepping stones
    (1 m pits between stones) read as trenches (trench precision 0.97); the generator's
    trench walls give >= 0.34 m in 99 % of corridor poses, so 0.25 m keeps recall at 1.0
    and lifts precision to 0.996. The bridge threshold stays at the paper's 0.3 m
    (bridge maps >= 0.6 m, nothing else above 0.22 m).
    """

    side_min_abs_y_m: float = 0.2  # side stripes |y| >= this (paper)
    middle_max_abs_y_m: float = 0.15  # middle stripe |y| <= this (paper)
    x_window_m: float = 0.4  # every feature uses only rows |x| <= this (the body's length)
    trench_wall_m: float = 0.25  # min(side means) - middle mean above this -> trench (paper ~0.12)
    bridge_drop_m: float = 0.3  # middle mean - max(side means) above this -> bridge (paper ~0.3)
    slope_min_gradient: float = 0.045  # |grad z| of the plane fit (m/m, ~2.6 deg) for a slope
    smooth_residual_rms_m: float = 0.004  # plane-fit residual RMS below this: smooth surface
    jump_m: float = 0.025  # a neighbour difference above this is a jump (step edge)
    flat_step_m: float = 0.006  # a neighbour difference below this is "no change" (a tread)
    stairs_min_tread_fraction: float = 0.5  # share of neighbour differences that are treads
    stairs_min_monotony: float = 0.8  # net rise / total variation along the flight's axis
    stairs_min_jumps_per_m: float = 2.5  # step edges crossed per metre along that axis
    rough_residual_rms_m: float = 0.02  # residual RMS above this -> rough (if not stairs)


class RuleClassifier:
    """Hand-written classifier; see the module docstring for the rule."""

    kind = "rule"

    def __init__(self, thresholds: RuleThresholds | None = None) -> None:
        self.thresholds = thresholds if thresholds is not None else RuleThresholds()
        t = self.thresholds
        rows = np.flatnonzero(np.abs(HEIGHT_MAP_X_M) <= t.x_window_m + 1e-9)
        self._rows = slice(int(rows[0]), int(rows[-1]) + 1)  # the window's rows, contiguous
        x, y = HEIGHT_MAP_X_M[self._rows], HEIGHT_MAP_Y_M
        self._window_shape = (len(x), len(y))
        ones = np.ones((len(x), 1), dtype=bool)
        stripes = {
            "left": ones & (y >= t.side_min_abs_y_m - 1e-9)[None, :],
            "right": ones & (y <= -t.side_min_abs_y_m + 1e-9)[None, :],
            "middle": ones & (np.abs(y) <= t.middle_max_abs_y_m + 1e-9)[None, :],
        }
        # Every linear feature in one (cells, 8) matrix, so one matmul gives them all:
        # the three stripe means, the plane gradient (b, c) of z = a + b x + c y, and the
        # coordinates of the map in an orthonormal basis of that plane space (for the
        # residual energy |z|^2 - |Q^T z|^2 without forming the residual).
        xx, yy = np.meshgrid(x, y, indexing="ij")
        design = np.stack([np.ones(xx.size), xx.ravel(), yy.ravel()], axis=1)  # (cells, 3)
        plane_pinv = np.linalg.pinv(design)  # (3, cells)
        basis, _ = np.linalg.qr(design)  # (cells, 3), orthonormal columns
        columns = [mask.ravel() / mask.sum() for mask in stripes.values()]
        columns += [plane_pinv[1], plane_pinv[2], basis[:, 0], basis[:, 1], basis[:, 2]]
        self._linear = np.stack(columns, axis=1).astype(np.float32)  # (cells, 8)
        self._center_row = HEIGHT_MAP_SHAPE[0] // 2
        self._center_col = HEIGHT_MAP_SHAPE[1] // 2
        self._device_linear: dict = {}  # device -> self._linear as a float64 tensor

    def features(self, height_maps_m: np.ndarray) -> dict[str, np.ndarray]:
        """The quantities the rule thresholds, one value per map (for tuning and tests)."""
        if is_tensor(height_maps_m):
            return self._features_tensor(height_maps_m)
        maps = check_height_maps(height_maps_m)
        t = self.thresholds
        n_maps = maps.shape[0]
        grid = maps.reshape(n_maps, *HEIGHT_MAP_SHAPE)
        center = grid[:, self._center_row, self._center_col]
        # The window's heights relative to the centre cell, in float32: the class does not depend
        # on absolute z, and without the offset |z|^2 - |Q^T z|^2 would cancel badly in float32.
        window = np.subtract(grid[:, self._rows, :], center[:, None, None], dtype=np.float32)
        rel = window.reshape(n_maps, -1)
        lin = rel @ self._linear  # (N, 8)
        left, right, middle = lin[:, 0], lin[:, 1], lin[:, 2]
        gradient = np.hypot(lin[:, 3], lin[:, 4])
        energy = np.einsum("ij,ij->i", rel, rel)
        residual_energy = np.maximum(energy - np.einsum("ij,ij->i", lin[:, 5:], lin[:, 5:]), 0.0)
        residual_rms = np.sqrt(residual_energy / rel.shape[1])

        features = {
            "side_minus_middle_m": np.minimum(left, right) - middle,
            "middle_minus_side_m": middle - np.maximum(left, right),
            "gradient": gradient,
            "residual_rms_m": residual_rms,
            "tread_fraction": np.zeros(n_maps, np.float32),
            "jumps_per_m": np.zeros(n_maps, np.float32),
            "monotony": np.zeros(n_maps, np.float32),
        }
        # Step statistics cost most; a smooth map (a plane to within smooth_residual_rms_m)
        # has no steps and trench/bridge win before stairs, so only the others get them.
        trench_or_bridge = (features["side_minus_middle_m"] > t.trench_wall_m) | (
            features["middle_minus_side_m"] > t.bridge_drop_m
        )
        uneven = np.flatnonzero((residual_rms > t.smooth_residual_rms_m) & ~trench_or_bridge)
        if uneven.size:
            step = self._step_features(window[uneven])
            for key, value in step.items():
                features[key][uneven] = value
        return features

    def _features_tensor(self, height_maps_m) -> dict:
        """features() for torch tensors, on their device (float32 features, as numpy's). No finite
        check (it would wait for the device): a non-finite map classifies as flat."""
        t = self.thresholds
        n_maps = height_maps_m.shape[0]
        if tuple(height_maps_m.shape[1:]) not in ((HEIGHT_MAP_SIZE,), HEIGHT_MAP_SHAPE):
            raise ValueError(
                f"height maps must have shape (N, {HEIGHT_MAP_SIZE}); got {tuple(height_maps_m.shape)}"
            )
        grid = height_maps_m.float().reshape(n_maps, *HEIGHT_MAP_SHAPE)
        center = grid[:, self._center_row, self._center_col]
        window = grid[:, self._rows, :] - center[:, None, None]  # float32, as numpy's
        rel = window.reshape(n_maps, -1).double()
        lin = rel @ self._linear_on(rel)  # (N, 8) float64
        residual_energy = ((rel * rel).sum(dim=1) - (lin[:, 5:] * lin[:, 5:]).sum(dim=1)).clamp(min=0.0)
        lin = lin.float()
        left, right, middle = lin[:, 0], lin[:, 1], lin[:, 2]
        residual_rms = (residual_energy / rel.shape[1]).sqrt().float()
        features = {
            "side_minus_middle_m": left.minimum(right) - middle,
            "middle_minus_side_m": middle - left.maximum(right),
            "gradient": lin[:, 3].hypot(lin[:, 4]),
            "residual_rms_m": residual_rms,
        }
        trench_or_bridge = (features["side_minus_middle_m"] > t.trench_wall_m) | (
            features["middle_minus_side_m"] > t.bridge_drop_m
        )
        uneven = (residual_rms > t.smooth_residual_rms_m) & ~trench_or_bridge
        for key, value in self._step_features(window).items():
            features[key] = value.float().where(uneven, 0.0)
        return features

    def _linear_on(self, like):
        linear = self._device_linear.get(like.device)
        if linear is None:
            xp = namespace(like)
            linear = xp.asarray(np.array(self._linear), dtype=xp.float64, device=like.device)
            self._device_linear[like.device] = linear
        return linear

    def _step_features(self, grid: np.ndarray) -> dict[str, np.ndarray]:
        """Tread fraction, step edges per metre and monotony of the flight, for (M, rows, 21) windows
        (numpy or torch: one formula, numpy's own functions for numpy, the counts divided in
        float64 as numpy's int / int is)."""
        t = self.thresholds
        xp = namespace(grid)
        dx = grid[:, 1:, :] - grid[:, :-1, :]  # (M, rows - 1, 21), along x
        dy = grid[:, :, 1:] - grid[:, :, :-1]  # (M, rows, 20), along y
        abs_dx, abs_dy = xp.abs(dx), xp.abs(dy)
        n_diffs = dx[0].numel() + dy[0].numel() if is_tensor(dx) else dx[0].size + dy[0].size

        def count(flags):
            return xp.astype(xp.count_nonzero(flags, axis=(1, 2)), xp.float64)

        tread_fraction = (count(abs_dx < t.flat_step_m) + count(abs_dy < t.flat_step_m)) / n_diffs
        is_jump_x, is_jump_y = abs_dx > t.jump_m, abs_dy > t.jump_m
        # Edges crossed per metre along each axis, averaged over the grid lines on that axis.
        jumps_per_m_x = count(is_jump_x) / (dx.shape[2] * GRID_STEP_M * dx.shape[1])
        jumps_per_m_y = count(is_jump_y) / (dy.shape[1] * GRID_STEP_M * dy.shape[2])
        # A flight goes one way: along each grid line the net rise equals the total variation.
        # (Smaller differences add to the variation too, so rough ground scores low.)
        net_x = xp.sum(xp.abs(grid[:, -1, :] - grid[:, 0, :]), axis=1)
        net_y = xp.sum(xp.abs(grid[:, :, -1] - grid[:, :, 0]), axis=1)
        monotony_x = net_x / xp.maximum(xp.sum(abs_dx, axis=(1, 2)), 1e-9)
        monotony_y = net_y / xp.maximum(xp.sum(abs_dy, axis=(1, 2)), 1e-9)
        along_x = jumps_per_m_x >= jumps_per_m_y  # the flight's axis has more edges per metre
        return {
            "tread_fraction": tread_fraction,
            "jumps_per_m": xp.where(along_x, jumps_per_m_x, jumps_per_m_y),
            "monotony": xp.where(along_x, monotony_x, monotony_y),
        }

    def classify_features(self, f: dict[str, np.ndarray]) -> np.ndarray:
        """Class ids from `features`; the first matching rule wins (trench, bridge, stairs, rough, slope)."""
        t = self.thresholds
        trench = f["side_minus_middle_m"] > t.trench_wall_m
        bridge = f["middle_minus_side_m"] > t.bridge_drop_m
        stairs = (
            (f["tread_fraction"] >= t.stairs_min_tread_fraction)
            & (f["monotony"] >= t.stairs_min_monotony)
            & (f["jumps_per_m"] >= t.stairs_min_jumps_per_m)
        )
        has_jumps = f["jumps_per_m"] > 0.0
        rough = (f["residual_rms_m"] > t.rough_residual_rms_m) | (
            has_jumps & (f["residual_rms_m"] > t.smooth_residual_rms_m)
        )
        slope = (f["gradient"] >= t.slope_min_gradient) & (f["residual_rms_m"] <= t.rough_residual_rms_m)
        # np.select's rule as nested where, from the last rule to the first (numpy or torch; for
        # numpy the same ids as np.select, in half its time at batch 1 and 1024, measured).
        xp = namespace(trench)
        ids = xp.where(slope, SLOPE, FLAT)
        for rule, class_id in ((rough, ROUGH), (stairs, STAIRS), (bridge, BRIDGE), (trench, TRENCH)):
            ids = xp.where(rule, class_id, ids)
        return xp.astype(ids, xp.int64)

    def classify(self, height_maps_m: np.ndarray) -> np.ndarray:
        return self.classify_features(self.features(height_maps_m))
