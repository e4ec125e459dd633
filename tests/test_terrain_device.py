"""The terrain matrix's lookups, height-map sampler and rule classifier on torch tensors (the env on
MuJoCo Warp computes them on the physics device) against their numpy code, on random base poses.

Both get the same float32 poses (the physics' precision); numpy gets them as float64 copies, as the
CPU env and the numpy bookkeeping do. The sampler does numpy's per-robot float64 and per-point
float32 operations in the same order, so only cos/sin of the yaw (another libm) could differ, by
one float64 ulp before the float32 rounding: measured equal bit for bit on the CPU (2026-12-17,
4000 poses); bound 1e-6 m (a float32 ulp at 8 m). height_at computes numpy's float64 bilinear and
rounds it to float32: bound one float32 rounding of heights < 2 m, 2.4e-7 m (measured 6e-8).
label_at uses the same float64 indices and round-half-even: equal.

The classifier's sums run in float64 on the device, numpy's in float32 (matmul, einsum): their
difference is numpy's float32 rounding of sums over the window's 357 cells: bound 1e-5 of the
map's relief (~170 float32 ulps) for the stripe means and the gradient (measured 6e-7 and 2.7e-6),
and for the float32 cancellation in numpy's residual energy |z|^2 - |Q^T z|^2 1e-5 of |z|^2
(measured 3.3e-6; up to 1.3e-4 m of residual RMS on maps of 0.5 m relief, 4000 maps). The step
statistics are float32 elementwise as numpy's (measured: counts equal, monotony 4e-7). A class may differ
only where numpy's and torch's value of some feature lie on the two sides of its threshold; that
is checked map by map, and that it happens at most for 0.5 % of maps (measured: none of 4000).
"""

import numpy as np
import pytest
import torch
from solo12_terrain_classifier.rule_classifier import RuleClassifier

from training.terrain_curriculum import MatrixTerrain

N_POSES = 4000

# Features, each with the thresholds it is compared with (RuleThresholds' names).
THRESHOLDS = {
    "side_minus_middle_m": ("trench_wall_m",),
    "middle_minus_side_m": ("bridge_drop_m",),
    "gradient": ("slope_min_gradient",),
    "residual_rms_m": ("smooth_residual_rms_m", "rough_residual_rms_m"),
    "tread_fraction": ("stairs_min_tread_fraction",),
    "monotony": ("stairs_min_monotony",),
    "jumps_per_m": ("stairs_min_jumps_per_m",),
}


@pytest.fixture(scope="module")
def terrain():
    return MatrixTerrain(seed=5)


@pytest.fixture(scope="module")
def poses(terrain):
    """float32 base x y over the whole matrix and a metre past its edges, and tilted quaternions."""
    rng = np.random.default_rng(0)
    x0, x1, y0, y1 = terrain.field.bounds_m
    xy = np.stack([rng.uniform(x0 - 1, x1 + 1, N_POSES), rng.uniform(y0 - 1, y1 + 1, N_POSES)], axis=1)
    yaw = rng.uniform(-np.pi, np.pi, N_POSES)
    tilt = 0.05 * rng.standard_normal((N_POSES, 2))
    quat = np.stack([np.cos(yaw / 2), tilt[:, 0], tilt[:, 1], np.sin(yaw / 2)], axis=1)
    return xy.astype(np.float32), quat.astype(np.float32)


def test_the_sampler_on_tensors_gives_numpys_heights(terrain, poses):
    xy, quat = poses
    numpy_maps = terrain.sample_height_map(xy.astype(np.float64), quat.astype(np.float64))
    maps = terrain.sample_height_map(torch.from_numpy(xy), torch.from_numpy(quat))
    assert isinstance(maps, torch.Tensor) and maps.dtype == torch.float32 and maps.shape == (N_POSES, 693)
    np.testing.assert_allclose(maps.numpy(), numpy_maps, rtol=0, atol=1e-6)
    edge = ~terrain.field.contains(xy[:, 0], xy[:, 1])
    assert edge.sum() > 10  # the edge clamp was exercised


def test_height_and_label_lookups_on_tensors(terrain, poses):
    xy, _ = poses
    heights = terrain.height_at(torch.from_numpy(xy))
    assert heights.dtype == torch.float32
    np.testing.assert_allclose(heights.numpy(), terrain.height_at(xy.astype(np.float64)), rtol=0, atol=2.4e-7)
    labels = terrain.label_at(torch.from_numpy(xy))
    assert labels.dtype == torch.int64
    np.testing.assert_array_equal(labels.numpy(), terrain.label_at(xy.astype(np.float64)))


def test_the_rule_classifier_on_tensors(terrain, poses):
    xy, quat = poses
    maps = terrain.sample_height_map(xy.astype(np.float64), quat.astype(np.float64))
    classifier = terrain.classifier
    ids = terrain.classify(torch.from_numpy(maps))
    numpy_ids = terrain.classify(maps)
    assert ids.dtype == torch.int64 and len(set(numpy_ids.tolist())) >= 5  # most classes present
    f_np = classifier.features(maps)
    f_t = {k: v.numpy() for k, v in classifier.features(torch.from_numpy(maps)).items()}
    assert set(f_t) == set(f_np) and all(v.dtype == np.float32 for v in f_t.values())
    rel = maps - maps[:, 346:347]  # relief around the centre cell (the classifier's reference)
    relief = np.abs(rel).max(axis=1) + 1e-3
    for key in ("side_minus_middle_m", "middle_minus_side_m", "gradient"):
        assert np.all(np.abs(f_t[key] - f_np[key]) <= 1e-5 * relief), key
    window = rel.reshape(N_POSES, 33, 21)[:, classifier._rows, :]  # the rows |x| <= 0.4 m
    energy, cells = (window.astype(np.float64) ** 2).sum(axis=(1, 2)), window[0].size
    assert np.all(
        np.abs(f_t["residual_rms_m"] ** 2 - f_np["residual_rms_m"] ** 2) * cells <= 1e-5 * energy + 1e-9
    )
    for key in ("tread_fraction", "jumps_per_m", "monotony"):  # float32 elementwise, as numpy's
        np.testing.assert_allclose(f_t[key], f_np[key], rtol=1e-6, atol=1e-7)
    differ = np.flatnonzero(ids.numpy() != numpy_ids)
    assert len(differ) <= 0.005 * N_POSES
    t = classifier.thresholds
    for i in differ:  # only where a feature crosses a threshold between numpy and torch
        assert any(
            (f_np[key][i] - getattr(t, name)) * (f_t[key][i] - getattr(t, name)) <= 0
            for key, names in THRESHOLDS.items()
            for name in names
        ), i


def test_the_numpy_rule_is_np_select_and_numpys_step_features():
    """classify_features' nested where is np.select's rule; numpy in stays numpy (the ROS node)."""
    classifier = RuleClassifier()
    rng = np.random.default_rng(1)
    n = 5000
    f = {
        "side_minus_middle_m": rng.uniform(0, 0.5, n).astype(np.float32),
        "middle_minus_side_m": rng.uniform(0, 0.6, n).astype(np.float32),
        "gradient": rng.uniform(0, 0.1, n).astype(np.float32),
        "residual_rms_m": rng.uniform(0, 0.04, n).astype(np.float32),
        "tread_fraction": rng.uniform(0, 1, n).astype(np.float32),
        "jumps_per_m": rng.choice([0.0, 1.0, 3.0, 6.0], n).astype(np.float32),
        "monotony": rng.uniform(0, 1, n).astype(np.float32),
    }
    t = classifier.thresholds
    trench = f["side_minus_middle_m"] > t.trench_wall_m
    bridge = f["middle_minus_side_m"] > t.bridge_drop_m
    stairs = (
        (f["tread_fraction"] >= t.stairs_min_tread_fraction)
        & (f["monotony"] >= t.stairs_min_monotony)
        & (f["jumps_per_m"] >= t.stairs_min_jumps_per_m)
    )
    rough = (f["residual_rms_m"] > t.rough_residual_rms_m) | (
        (f["jumps_per_m"] > 0) & (f["residual_rms_m"] > t.smooth_residual_rms_m)
    )
    slope = (f["gradient"] >= t.slope_min_gradient) & (f["residual_rms_m"] <= t.rough_residual_rms_m)
    expected = np.select([trench, bridge, stairs, rough, slope], [5, 4, 3, 2, 1], default=0)
    from solo12_terrain_classifier.classes import BRIDGE, FLAT, ROUGH, SLOPE, STAIRS, TRENCH

    expected = np.choose(expected, [FLAT, SLOPE, ROUGH, STAIRS, BRIDGE, TRENCH])
    ids = classifier.classify_features(f)
    assert isinstance(ids, np.ndarray) and ids.dtype == np.int64
    np.testing.assert_array_equal(ids, expected)
    ids_t = classifier.classify_features({k: torch.from_numpy(v) for k, v in f.items()})
    np.testing.assert_array_equal(ids_t.numpy(), expected)
