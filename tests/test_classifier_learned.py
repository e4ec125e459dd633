"""The learned classifier: numpy inference checked against a hand-made network, weights-file
errors, and the shipped weights on hand-built maps."""

import numpy as np
import pytest
from solo12_description.constants import HEIGHT_MAP_SIZE, HEIGHT_MAP_X_M, HEIGHT_MAP_Y_M
from solo12_terrain_classifier.classes import BRIDGE, FLAT, SLOPE, STAIRS, TERRAIN_CLASSES, TRENCH
from solo12_terrain_classifier.classifier import make_classifier
from solo12_terrain_classifier.learned_classifier import (
    DEFAULT_WEIGHTS_PATH,
    FEATURE_SIZE,
    LearnedClassifier,
    map_features,
)

X, Y = np.meshgrid(HEIGHT_MAP_X_M, HEIGHT_MAP_Y_M, indexing="ij")
N_CLASSES = len(TERRAIN_CLASSES)


def as_batch(*grids: np.ndarray) -> np.ndarray:
    return np.stack([g.reshape(HEIGHT_MAP_SIZE) for g in grids]).astype(np.float32)


def test_features_relative_to_the_ground_under_the_base():
    # A map at 2.0 m with cell 0 (x = -0.8, y = -0.5) at 2.5 m: the reference (mean of the
    # 15 cells |x| <= 0.1, |y| <= 0.05) is 2.0, so feature 0 = 0.5 / 0.25 = 2.0, the rest 0.
    grid = np.full(X.shape, 2.0)
    grid[0, 0] = 2.5
    features = map_features(as_batch(grid))
    assert features.shape == (1, FEATURE_SIZE)
    assert features[0, 0] == pytest.approx(2.0)
    assert np.count_nonzero(features[0, 1:HEIGHT_MAP_SIZE]) == 0
    # Second differences: a plane has none; a 0.1 m step along x has |d2z| = 0.1 on both
    # sides of the riser (0.4 in feature units), per column: 2 x 21 nonzero entries.
    plane = map_features(as_batch(0.3 * X + 0.1 * Y))
    assert np.abs(plane[0, HEIGHT_MAP_SIZE:]).max() == pytest.approx(0.0, abs=1e-5)
    step = map_features(as_batch(np.where(X > 0.025, 0.1, 0.0)))[0, HEIGHT_MAP_SIZE:]
    assert np.count_nonzero(np.abs(step) > 1e-4) == 2 * 21
    assert np.abs(step).max() == pytest.approx(0.4, abs=1e-5)


def hand_network() -> LearnedClassifier:
    """Hidden unit 0 = relu(feature 0); logits: flat 1.5 (bias), trench = hidden 0."""
    w0 = np.zeros((FEATURE_SIZE, 2), np.float32)
    w0[0, 0] = 1.0
    b0 = np.zeros(2, np.float32)
    w1 = np.zeros((2, N_CLASSES), np.float32)
    w1[0, TRENCH] = 1.0
    b1 = np.zeros(N_CLASSES, np.float32)
    b1[FLAT] = 1.5
    return LearnedClassifier([w0, w1], [b0, b1])


def test_numpy_inference_matches_the_hand_computed_network(tmp_path):
    high_corner = np.zeros(X.shape)
    high_corner[0, 0] = 0.5  # feature 2.0 -> trench logit 2.0 beats flat's 1.5
    low_corner = np.zeros(X.shape)
    low_corner[0, 0] = 0.25  # feature 1.0 -> trench 1.0 loses to flat 1.5
    maps = as_batch(high_corner, low_corner, np.zeros(X.shape))
    net = hand_network()
    logits = net.logits(maps)
    assert logits[:, TRENCH].tolist() == pytest.approx([2.0, 1.0, 0.0])
    assert net.classify(maps).tolist() == [TRENCH, FLAT, FLAT]
    # Round trip through the weights file gives the same answers.
    path = tmp_path / "hand.npz"
    net.save(path, note="hand-made")
    assert make_classifier("learned", path).classify(maps).tolist() == [TRENCH, FLAT, FLAT]


def test_weights_file_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="train them with"):
        make_classifier("learned", tmp_path / "missing.npz")
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"not a zip file at all")
    with pytest.raises(ValueError, match="not a readable .npz"):
        make_classifier("learned", garbage)
    good = tmp_path / "good.npz"
    hand_network().save(good)
    arrays = dict(np.load(good, allow_pickle=False))
    wrong_classes = tmp_path / "wrong_classes.npz"
    np.savez(wrong_classes, **{**arrays, "classes": np.array(["a", "b", "c", "d", "e", "f"])})
    with pytest.raises(ValueError, match="differ from TERRAIN_CLASSES"):
        make_classifier("learned", wrong_classes)
    wrong_shape = tmp_path / "wrong_shape.npz"
    np.savez(wrong_shape, **{**arrays, "w0": np.zeros((10, 2), np.float32)})
    with pytest.raises(ValueError, match="do not chain"):
        make_classifier("learned", wrong_shape)
    pickled = tmp_path / "pickled.npz"
    np.savez(pickled, **{**arrays, "w0": np.array([{"code": "runs on load"}], dtype=object)})
    with pytest.raises(ValueError, match="not a readable .npz"):
        make_classifier("learned", pickled)


def test_shipped_weights_are_small_and_load():
    assert DEFAULT_WEIGHTS_PATH.is_file(), "run python -m solo12_terrain_classifier.train_classifier"
    assert DEFAULT_WEIGHTS_PATH.stat().st_size < 400 * 1024
    assert make_classifier("learned").kind == "learned"


def test_shipped_weights_on_hand_built_maps():
    maps = as_batch(
        np.where(np.abs(Y) < 0.18, 0.0, 0.8),  # 0.36 m trench, 0.8 m walls
        np.where(np.abs(Y) < 0.24, 0.0, -2.0),  # 0.48 m bridge over a 2 m drop
        np.zeros(X.shape),  # flat
        0.2 * X,  # slope 0.2
        0.07 * np.floor((X + 1.0) / 0.3),  # 7 cm risers, 0.3 m treads
    )
    learned = make_classifier("learned")
    expected = [TRENCH, BRIDGE, FLAT, SLOPE, STAIRS]
    assert learned.classify(maps).tolist() == expected
    assert learned.classify(maps + 5.0).tolist() == expected  # absolute height does not matter
