"""The learned classifier: input channels and numpy convolution checked by hand, numpy inference
against torch, weights-file errors, and the shipped weights on hand-built and noisy generated maps."""

import numpy as np
import pytest
from solo12_description.constants import HEIGHT_MAP_SIZE, HEIGHT_MAP_X_M, HEIGHT_MAP_Y_M
from solo12_terrain_classifier.classes import BRIDGE, FLAT, SLOPE, STAIRS, TERRAIN_CLASSES, TRENCH
from solo12_terrain_classifier.classifier import make_classifier
from solo12_terrain_classifier.dataset import TABLE_III_HEIGHT_NOISE_M, add_height_noise, draw_dataset
from solo12_terrain_classifier.learned_classifier import (
    DEFAULT_WEIGHTS_PATH,
    INPUT_CHANNELS_M,
    LearnedClassifier,
    conv3x3_relu,
    map_channels,
)

X, Y = np.meshgrid(HEIGHT_MAP_X_M, HEIGHT_MAP_Y_M, indexing="ij")
N_CLASSES = len(TERRAIN_CLASSES)
RELATIVE = (("relative", 1.0, 0.25),)


def as_batch(*grids: np.ndarray) -> np.ndarray:
    return np.stack([g.reshape(HEIGHT_MAP_SIZE) for g in grids]).astype(np.float32)


def test_relative_channel_is_relative_to_the_ground_under_the_base():
    # A map at 2.0 m with cell (0, 0) (x = -0.8, y = -0.5) at 2.5 m: the reference (mean of the
    # 15 cells |x| <= 0.1, |y| <= 0.05) is 2.0, so that cell reads 0.5 / 0.25 = 2.0, the rest 0.
    grid = np.full(X.shape, 2.0)
    grid[0, 0] = 2.5
    channels = map_channels(as_batch(grid), RELATIVE)
    assert channels.shape == (1, 33, 21, 1)
    assert channels[0, 0, 0, 0] == pytest.approx(2.0)
    assert np.count_nonzero(channels[0, ..., 0]) == 1
    # Clipped at +-1 m: a 3 m wall reads 1.0 / 0.25 = 4.
    grid[0, 0] = 5.0
    assert map_channels(as_batch(grid), RELATIVE)[0, 0, 0, 0] == pytest.approx(4.0)


def test_plane_residual_channel_removes_slopes_and_keeps_steps():
    residual = (("plane_residual", 0.15, 0.05),)
    plane = map_channels(as_batch(0.3 * X + 0.1 * Y + 7.0), residual)
    assert np.abs(plane).max() == pytest.approx(0.0, abs=1e-4)
    # A 0.1 m step at x > 0 (16 of 33 rows up): the plane fit of a step is a tilted plane, but the
    # residual jumps by the step height across the riser minus the fitted rise over one 0.05 m row.
    # Fitted slope = sum x z / sum x^2 = 0.1 * 0.05 * 136 / (0.0025 * 2 * 1496) = 0.0909 m/m.
    step = np.where(X > 0.025, 0.1, 0.0)
    r = map_channels(as_batch(step), residual)[0, :, 0, 0] * 0.05
    slope = np.sum((X[:, 0] - X[:, 0].mean()) * step[:, 0]) / np.sum((X[:, 0] - X[:, 0].mean()) ** 2)
    assert r[17] - r[16] == pytest.approx(0.1 - slope * 0.05, abs=1e-5)
    assert slope == pytest.approx(0.0909, abs=1e-4)


def test_conv3x3_matches_a_hand_computed_cross_correlation():
    # One 5 x 4 input channel with a single 1 at (2, 1); kernel value k[ky, kx] = 10 ky + kx.
    # out[y, x] = sum k[ky, kx] in[y + ky - 1, x + kx - 1] (zero padding), so out[y, x] = k[3 - y, 2 - x]
    # where that tap exists: out[1, 0] = k[2, 2] = 22, out[2, 1] = k[1, 1] = 11, out[3, 2] = k[0, 0] = 0;
    # then the bias -1 and ReLU.
    x = np.zeros((1, 5, 4, 1), np.float32)
    x[0, 2, 1, 0] = 1.0
    kernel = (10 * np.arange(3)[:, None] + np.arange(3)[None, :]).astype(np.float32).reshape(3, 3, 1, 1)
    out = conv3x3_relu(x, kernel, np.array([-1.0], np.float32), stride=1)[0, :, :, 0]
    assert out.shape == (5, 4)
    assert out[1, 0] == 21 and out[2, 1] == 10 and out[3, 2] == 0  # 22 - 1, 11 - 1, relu(0 - 1)
    assert out[1, 2] == 19  # k[2, 0] - 1
    # Stride 2 keeps every other output of stride 1: (5, 4) -> (3, 2).
    strided = conv3x3_relu(x, kernel, np.array([-1.0], np.float32), stride=2)[0, :, :, 0]
    assert strided.shape == (3, 2)
    assert np.array_equal(strided, out[::2, ::2])


def hand_network() -> LearnedClassifier:
    """Conv: centre tap copies the relative channel (stride 2, so output (0, 0) = input (0, 0));
    dense: flat logit 1.5 (bias), trench logit = that corner value."""
    kernel = np.zeros((3, 3, 1, 1), np.float32)
    kernel[1, 1, 0, 0] = 1.0
    dense = np.zeros((17 * 11, N_CLASSES), np.float32)
    dense[0, TRENCH] = 1.0
    bias = np.zeros(N_CLASSES, np.float32)
    bias[FLAT] = 1.5
    return LearnedClassifier([kernel], [np.zeros(1, np.float32)], [2], [dense], [bias], RELATIVE)


def test_numpy_inference_matches_the_hand_computed_network(tmp_path):
    high_corner = np.zeros(X.shape)
    high_corner[0, 0] = 0.5  # channel 2.0 -> trench logit 2.0 beats flat's 1.5
    low_corner = np.zeros(X.shape)
    low_corner[0, 0] = 0.25  # channel 1.0 -> trench 1.0 loses to flat 1.5
    maps = as_batch(high_corner, low_corner, np.zeros(X.shape))
    net = hand_network()
    assert net.logits(maps)[:, TRENCH].tolist() == pytest.approx([2.0, 1.0, 0.0])
    assert net.classify(maps).tolist() == [TRENCH, FLAT, FLAT]
    path = tmp_path / "hand.npz"
    net.save(path, note="hand-made")
    assert make_classifier("learned", path).classify(maps).tolist() == [TRENCH, FLAT, FLAT]


def test_numpy_inference_equals_the_torch_network():
    torch = pytest.importorskip("torch")
    from training.train_classifier import build_network, to_classifier, to_torch_input

    torch.manual_seed(3)
    network = build_network()
    maps = np.random.default_rng(0).normal(1.0, 0.3, (300, HEIGHT_MAP_SIZE)).astype(np.float32)
    with torch.no_grad():
        expected = network(to_torch_input(maps)).numpy()
    got = to_classifier(network).logits(maps)  # 300 maps: more than one forward block of 256
    assert np.abs(got - expected).max() < 1e-4 * max(1.0, np.abs(expected).max())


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

    def broken(name: str, **changes: np.ndarray) -> str:
        path = tmp_path / f"{name}.npz"
        np.savez(path, **{**arrays, **changes})
        return str(path)

    cases = [
        (broken("old_format", format=np.array("solo12_terrain_mlp/1")), "format"),
        (broken("wrong_classes", classes=np.array(["a", "b", "c", "d", "e", "f"])), "differ from"),
        (broken("wrong_grid", height_map_shape=np.array([32, 21])), "height map shape"),
        (broken("wrong_dense", dense0_w=np.zeros((10, N_CLASSES), np.float32)), "do not chain"),
        (broken("wrong_conv", conv0_w=np.zeros((3, 3, 2, 1), np.float32)), "do not chain"),
        (broken("bad_stride", conv_strides=np.array([3])), "stride 3"),
        (broken("bad_kind", input_kinds=np.array(["gradient"])), "kinds in"),
        (broken("nan", dense0_b=np.full(N_CLASSES, np.nan, np.float32)), "non-finite"),
        (broken("pickled", conv0_w=np.array([{"code": "runs on load"}], dtype=object)), "not a readable"),
    ]
    for path, message in cases:
        with pytest.raises(ValueError, match=message):
            make_classifier("learned", path)
    missing = {k: v for k, v in arrays.items() if k != "conv_strides"}
    np.savez(tmp_path / "missing_key.npz", **missing)
    with pytest.raises(ValueError, match="missing array"):
        make_classifier("learned", tmp_path / "missing_key.npz")


def test_shipped_weights_are_small_and_load():
    assert DEFAULT_WEIGHTS_PATH.is_file(), "run make train-classifier"
    assert DEFAULT_WEIGHTS_PATH.stat().st_size < 1024 * 1024
    learned = make_classifier("learned")
    assert learned.kind == "learned"
    assert learned.input_channels_m == INPUT_CHANNELS_M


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


def test_shipped_weights_beat_the_rule_on_noisy_generated_maps():
    # 60 maps per class from a seed neither training (1000, 2000) nor evaluation (9000) uses,
    # with the Table III noise. Under that noise the rule calls nearly everything rough (its
    # residual threshold is 2 cm; the noise alone has 5.8 cm RMS), the network does not.
    drawn = draw_dataset(60, seed=31337)
    noisy = add_height_noise(drawn.maps_m, TABLE_III_HEIGHT_NOISE_M, np.random.default_rng(5))
    scores = {}
    for kind in ("rule", "learned"):
        predicted = make_classifier(kind).classify(noisy)
        recall = [np.mean(predicted[drawn.labels == c] == c) for c in range(N_CLASSES)]
        scores[kind] = (float(np.mean(predicted == drawn.labels)), float(min(recall)))
    assert scores["learned"][0] > scores["rule"][0] + 0.2
    assert scores["learned"][1] > scores["rule"][1]
    # Trench and bridge stay unmistakable under noise (0.8 m walls, 2 m drop vs +-0.1 m).
    predicted = make_classifier("learned").classify(noisy)
    for cls in (TRENCH, BRIDGE):
        assert np.mean(predicted[drawn.labels == cls] == cls) >= 0.95
    # And on the same maps without noise, nearly every map is right.
    assert np.mean(make_classifier("learned").classify(drawn.maps_m) == drawn.labels) >= 0.93
