"""Labelled height maps drawn from the generator, and the height_map message codec."""

from types import SimpleNamespace

import numpy as np
import pytest
from solo12_description.constants import HEIGHT_MAP_SIZE
from solo12_terrain_classifier.classes import CLASS_ID, TERRAIN_CLASSES
from solo12_terrain_classifier.dataset import (
    TABLE_III_HEIGHT_NOISE_M,
    add_height_noise,
    clear_label_mask,
    draw_class_maps,
    draw_dataset,
)
from solo12_terrain_classifier.height_map_msg import (
    HeightMapMessageError,
    decode_height_map_image,
    fill_height_map_image,
)
from solo12_terrain_classifier.rule_classifier import RuleClassifier


def test_clear_mask_keeps_away_from_other_classes():
    # One trench vertex at (5, 5) in a 11 x 11 flat patch, margin 0.1 m = 2 cells of 0.05 m:
    # flat vertices within 2 cells (Euclidean) of it are not clear: 12 of them, plus itself.
    labels = np.zeros((11, 11), np.uint8)
    labels[5, 5] = CLASS_ID["trench"]
    clear = clear_label_mask(labels, CLASS_ID["flat"], 0.1, 0.05)
    assert not clear[5, 5] and not clear[3, 5] and not clear[6, 6]
    assert clear[2, 5] and clear[5, 8] and clear[3, 3]  # (2, 2) off: distance sqrt(8) > 2
    assert np.count_nonzero(~clear) == 13


def test_draws_are_seeded_balanced_and_finite():
    a = draw_dataset(4, seed=5)
    b = draw_dataset(4, seed=5)
    assert a.maps_m.shape == (4 * len(TERRAIN_CLASSES), HEIGHT_MAP_SIZE)
    assert np.array_equal(a.maps_m, b.maps_m) and np.array_equal(a.labels, b.labels)
    assert np.bincount(a.labels).tolist() == [4] * len(TERRAIN_CLASSES)
    assert np.isfinite(a.maps_m).all()
    assert not np.array_equal(a.maps_m, draw_dataset(4, seed=6).maps_m)


@pytest.mark.parametrize("name", ["trench", "bridge"])
def test_corridor_maps_show_the_walls_or_the_drop(name):
    # Base on the corridor floor / deck, yaw along it: on the narrower rows (difficulty >= 0.6:
    # trench floor <= 0.40 m, bridge top <= 0.53 m) the side stripes (|y| >= 0.2 m) stand well
    # above (trench, 0.8 m walls) or below (bridge, 2 m drop) the middle one. On the wide easy
    # rows a base off the axis can have a whole stripe on the floor or deck.
    drawn = draw_class_maps(CLASS_ID[name], 60, np.random.default_rng(11))
    f = RuleClassifier().features(drawn.maps_m)
    key = "side_minus_middle_m" if name == "trench" else "middle_minus_side_m"
    narrow = drawn.difficulties >= 0.6
    assert narrow.sum() >= 10 and np.all(f[key][narrow] > 0.3)


def test_noise_is_uniform_within_the_amplitude_and_seeded():
    maps = np.zeros((50, HEIGHT_MAP_SIZE), np.float32)
    noisy = add_height_noise(maps, TABLE_III_HEIGHT_NOISE_M, np.random.default_rng(0))
    assert np.abs(noisy).max() <= TABLE_III_HEIGHT_NOISE_M
    assert np.abs(noisy).max() > 0.99 * TABLE_III_HEIGHT_NOISE_M
    assert np.array_equal(noisy, add_height_noise(maps, TABLE_III_HEIGHT_NOISE_M, np.random.default_rng(0)))
    with pytest.raises(ValueError):
        add_height_noise(maps, -0.1, np.random.default_rng(0))


def test_noise_amplitude_is_the_observation_specs():
    from solo12_policy.obs_spec import TERMS_BY_NAME

    # obs_spec gives noise in physical units (m) before scaling, as legged_gym's noise_scales.
    assert TERMS_BY_NAME["heights"].noise == pytest.approx(TABLE_III_HEIGHT_NOISE_M)


def image() -> SimpleNamespace:
    return SimpleNamespace(height=0, width=0, encoding="", is_bigendian=0, step=0, data=b"")


def test_codec_round_trip_and_row_order():
    heights = np.arange(HEIGHT_MAP_SIZE, dtype=np.float32) * 0.01
    msg = fill_height_map_image(image(), heights)
    assert (msg.height, msg.width, msg.encoding, msg.step) == (33, 21, "32FC1", 84)
    decoded = decode_height_map_image(msg)
    assert np.array_equal(decoded, heights)
    # Row 1 (x = -0.75), column 0 (y = -0.5) is flat index 21.
    assert np.frombuffer(msg.data, "<f4").reshape(33, 21)[1, 0] == pytest.approx(0.21)
    big_endian = SimpleNamespace(**{**vars(msg), "is_bigendian": 1, "data": heights.astype(">f4").tobytes()})
    assert np.array_equal(decode_height_map_image(big_endian), heights)


@pytest.mark.parametrize(
    ("change", "reason"),
    [
        ({"encoding": "mono8"}, "encoding 'mono8'"),
        ({"height": 21, "width": 33}, "size 21 rows x 33 columns"),
        ({"step": 88}, "step 88 bytes"),
        ({"data": b"\x00" * 100}, "100 data bytes"),
    ],
)
def test_codec_rejects_malformed_images(change, reason):
    msg = fill_height_map_image(image(), np.zeros(HEIGHT_MAP_SIZE))
    for key, value in change.items():
        setattr(msg, key, value)
    with pytest.raises(HeightMapMessageError, match=reason):
        decode_height_map_image(msg)


def test_codec_rejects_non_finite_heights():
    heights = np.zeros(HEIGHT_MAP_SIZE, np.float32)
    heights[7] = np.inf
    with pytest.raises(HeightMapMessageError, match="1 non-finite heights \\(first at index 7\\)"):
        decode_height_map_image(fill_height_map_image(image(), heights))
