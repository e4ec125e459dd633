"""The rule classifier on hand-built 33 x 21 maps, with the stripe figures worked out by hand.

Grid: x = -0.8..0.8 (33 rows), y = -0.5..0.5 (21 columns), step 0.05 m. The rule
looks at rows |x| <= 0.4 (17 rows). Side stripes |y| >= 0.2: 7 columns each
(0.2, 0.25, ..., 0.5); middle stripe |y| <= 0.15: 7 columns (-0.15..0.15).
"""

import numpy as np
import pytest
from solo12_description.constants import HEIGHT_MAP_SIZE, HEIGHT_MAP_X_M, HEIGHT_MAP_Y_M
from solo12_terrain_classifier.classes import BRIDGE, FLAT, ROUGH, SLOPE, STAIRS, TRENCH
from solo12_terrain_classifier.classifier import class_names, make_classifier
from solo12_terrain_classifier.rule_classifier import RuleClassifier

X, Y = np.meshgrid(HEIGHT_MAP_X_M, HEIGHT_MAP_Y_M, indexing="ij")  # (33, 21) each


def as_batch(*grids: np.ndarray) -> np.ndarray:
    return np.stack([g.reshape(HEIGHT_MAP_SIZE) for g in grids])


def trench(width_m: float, wall_m: float = 0.8) -> np.ndarray:
    return np.where(np.abs(Y) < width_m / 2, 0.0, wall_m)


def bridge(width_m: float, drop_m: float = 2.0) -> np.ndarray:
    return np.where(np.abs(Y) < width_m / 2, 0.0, -drop_m)


@pytest.fixture(scope="module")
def rule() -> RuleClassifier:
    return RuleClassifier()


def test_trench_stripe_difference_is_the_wall_height(rule):
    # 0.36 m corridor: floor at |y| < 0.18 covers the whole middle stripe, walls cover both sides:
    # min(side means) - middle mean = 0.8 - 0 = 0.8 m.
    f = rule.features(as_batch(trench(0.36)))
    assert f["side_minus_middle_m"][0] == pytest.approx(0.8, abs=1e-5)
    assert rule.classify(as_batch(trench(0.36)))[0] == TRENCH


def test_narrow_trench_walls_reach_into_the_middle_stripe(rule):
    # 0.22 m corridor (paper's simulation): floor at |y| < 0.11, so the middle columns
    # y = +-0.15 are wall: middle mean = 2/7 * 0.8 = 0.2286, difference 0.8 - 0.2286 = 0.5714 m.
    f = rule.features(as_batch(trench(0.22)))
    assert f["side_minus_middle_m"][0] == pytest.approx(0.8 - 2 / 7 * 0.8, abs=1e-5)
    assert rule.classify(as_batch(trench(0.22)))[0] == TRENCH


def test_bridge_middle_above_both_sides(rule):
    # 0.48 m deck: side column y = +-0.2 is deck (0), the other 6 of 7 are 2 m down:
    # side mean = -12/7 = -1.714 m, middle - max(sides) = 1.714 m.
    f = rule.features(as_batch(bridge(0.48)))
    assert f["middle_minus_side_m"][0] == pytest.approx(12 / 7, abs=1e-5)
    assert rule.classify(as_batch(bridge(0.48)))[0] == BRIDGE


def test_one_wall_is_not_a_trench(rule):
    # Wall on the left only: min(left 0.8, right 0.0) - middle 0 = 0, far below the threshold.
    one_wall = np.where(Y >= 0.18, 0.8, 0.0)
    f = rule.features(as_batch(one_wall))
    assert f["side_minus_middle_m"][0] == pytest.approx(0.0, abs=1e-6)
    assert rule.classify(as_batch(one_wall))[0] != TRENCH


def test_trench_entrance_ahead_of_the_base_is_not_yet_a_trench(rule):
    # Walls only from x = 0.5 m on: outside the |x| <= 0.4 m window the rule averages over.
    entrance = np.where(X >= 0.5, trench(0.36), 0.0)
    assert rule.classify(as_batch(entrance))[0] == FLAT


def test_flat_and_gentle_slope_are_flat(rule):
    ids = rule.classify(as_batch(np.zeros_like(X), 0.01 * X))
    assert ids.tolist() == [FLAT, FLAT]


def test_plane_gradient_and_slope(rule):
    # z = 0.2 x + 0.1 y: gradient sqrt(0.2^2 + 0.1^2) = 0.2236, zero residual.
    plane = 0.2 * X + 0.1 * Y
    f = rule.features(as_batch(plane))
    assert f["gradient"][0] == pytest.approx(np.hypot(0.2, 0.1), abs=1e-5)
    assert f["residual_rms_m"][0] == pytest.approx(0.0, abs=1e-4)
    assert rule.classify(as_batch(plane))[0] == SLOPE


@pytest.mark.parametrize("along", ["x", "y"])
def test_stairs_along_either_axis(rule, along):
    # 0.08 m risers every 0.3 m (the generator's tread): 17 rows x 0.05 m = 0.8 m of window.
    coord = X if along == "x" else Y
    stairs = 0.08 * np.floor((coord + 1.0) / 0.3)
    f = rule.features(as_batch(stairs))
    assert f["monotony"][0] == pytest.approx(1.0, abs=1e-6)  # every riser goes up
    assert rule.classify(as_batch(stairs))[0] == STAIRS


def test_random_bumps_are_rough(rule):
    bumps = np.random.default_rng(3).uniform(-0.05, 0.05, size=X.shape)
    assert rule.classify(as_batch(bumps))[0] == ROUGH


def test_absolute_height_does_not_matter(rule):
    maps = as_batch(trench(0.36), bridge(0.48), 0.2 * X, np.zeros_like(X))
    assert rule.classify(maps + 3.7).tolist() == rule.classify(maps).tolist() == [TRENCH, BRIDGE, SLOPE, FLAT]


def test_batch_equals_one_by_one_and_accepts_grids(rule):
    grids = [trench(0.36), bridge(0.48), 0.2 * X, 0.08 * np.floor((X + 1.0) / 0.3), np.zeros_like(X)]
    batch = as_batch(*grids)
    one_by_one = [int(rule.classify(m[None, :])[0]) for m in batch]
    assert rule.classify(batch).tolist() == one_by_one
    assert rule.classify(batch.reshape(-1, 33, 21)).tolist() == one_by_one
    assert class_names(rule.classify(batch)) == ["trench", "bridge", "slope", "stairs", "flat"]


def test_bad_input_raises_clear_errors(rule):
    with pytest.raises(ValueError, match=r"shape \(N, 693\)"):
        rule.classify(np.zeros((2, 692)))
    bad = as_batch(np.zeros_like(X), np.zeros_like(X))
    bad[1, 100] = np.nan
    with pytest.raises(ValueError, match=r"non-finite values in 1 of 2 maps \(first rows \[1\]\)"):
        rule.classify(bad)


def test_make_classifier_rule_and_unknown_kind():
    assert make_classifier("rule").kind == "rule"
    with pytest.raises(ValueError, match="unknown terrain classifier kind 'cnn'"):
        make_classifier("cnn")
    with pytest.raises(ValueError, match="takes no weights"):
        make_classifier("rule", "weights.npz")
