"""HeightField: bilinear heights, nearest labels, edge clamping, validation (hand-computed values)."""

import numpy as np
import pytest
from solo12_terrain_classifier.classes import CLASS_ID
from solo12_terrain_classifier.heightfield import HeightField, flat_field


def small_field() -> HeightField:
    # 3 x 2 vertices, cell 0.5 m, vertex [0, 0] at world (1, 2):
    #   x = 1.0: heights 0, 1     (y = 2.0, 2.5)
    #   x = 1.5: heights 2, 3
    #   x = 2.0: heights 4, 5
    heights = np.array([[0.0, 1.0], [2.0, 3.0], [4.0, 5.0]])
    labels = np.array([[0, 1], [2, 3], [4, 5]])
    return HeightField(heights, 0.5, (1.0, 2.0), labels)


def test_height_at_vertices_and_bilinear_between():
    field = small_field()
    assert field.height_at(1.5, 2.5) == pytest.approx(3.0)
    # centre of the first cell: mean of 0, 1, 2, 3
    assert field.height_at(1.25, 2.25) == pytest.approx(1.5)
    # quarter along x, three quarters along y in the second cell: 2 + 0.25 * 2 + 0.75 * 1
    assert field.height_at(1.625, 2.375) == pytest.approx(3.25)
    # vectorised and broadcasting
    heights = field.height_at(np.array([1.0, 2.0]), np.array([[2.0], [2.5]]))
    np.testing.assert_allclose(heights, [[0.0, 4.0], [1.0, 5.0]])


def test_outside_the_grid_clamps_to_the_edge():
    field = small_field()
    assert field.height_at(-10.0, 2.0) == pytest.approx(0.0)
    assert field.height_at(10.0, 10.0) == pytest.approx(5.0)
    assert field.height_at(1.75, 100.0) == pytest.approx(4.0)  # halfway between 3 and 5
    assert field.label_at(10.0, -10.0) == 4
    assert not field.contains(2.01, 2.0) and field.contains(2.0, 2.5)


def test_label_at_is_the_nearest_vertex():
    field = small_field()
    assert field.label_at(1.2, 2.3) == 1  # nearest vertex [0, 1]
    assert field.label_at(1.8, 2.1) == 4  # nearest vertex [2, 0]
    assert field.labels.dtype == np.uint8


def test_bounds_and_arrays_are_read_only():
    field = small_field()
    assert field.bounds_m == (1.0, 2.0, 2.0, 2.5)
    assert field.heights_m.dtype == np.float32
    with pytest.raises(ValueError):
        field.heights_m[0, 0] = 1.0


@pytest.mark.parametrize(
    "heights, labels, cell, match",
    [
        (np.zeros((3, 3)), np.zeros((3, 2)), 0.05, "labels shape"),
        (np.full((3, 3), np.nan), np.zeros((3, 3)), 0.05, "NaN"),
        (np.zeros((3, 3)), np.full((3, 3), 6), 0.05, "class id"),
        (np.zeros((3, 3)), np.zeros((3, 3)), 0.0, "cell_size_m"),
        (np.zeros(3), np.zeros(3), 0.05, "2-D"),
    ],
)
def test_bad_fields_are_refused(heights, labels, cell, match):
    with pytest.raises(ValueError, match=match):
        HeightField(heights, cell, (0.0, 0.0), labels)


def test_flat_field_is_centred_and_level():
    field = flat_field(10.0)
    assert field.bounds_m == pytest.approx((-5.0, 5.0, -5.0, 5.0))
    assert field.height_range_m == (0.0, 0.0)
    assert np.all(field.labels == CLASS_ID["flat"])
