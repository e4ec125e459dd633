"""Training tiles' vertical faces as boxes: they agree with the sampled field, risers are vertical,
corridor widths are exact, and every row of a type has the same boxes (one kit serves them all)."""

import numpy as np
import pytest
from solo12_terrain_classifier.solids import Box, surface_height
from solo12_terrain_classifier.terrain import (
    RADIAL_CORRIDORS,
    STEP_WIDTH_M,
    WALL_LINER_THICKNESS_M,
    _tile_grid,
    build_tile,
    tile_parameters,
)

CELL_M = 0.05
TYPES_WITH_BOXES = ("stairs_up", "stairs_down", "trench", "bridge")


def near_a_face(box: Box, x: np.ndarray, y: np.ndarray, distance_m: float) -> np.ndarray:
    """Points within distance_m of one of the box's vertical faces (inside or outside)."""
    hx, hy, hz = box.half_size_m
    grown = Box(box.center_m, (hx + distance_m, hy + distance_m, hz), box.yaw_rad).covers_xy(x, y)
    if min(hx, hy) <= distance_m:
        return grown
    shrunk = Box(box.center_m, (hx - distance_m, hy - distance_m, hz), box.yaw_rad).covers_xy(x, y)
    return grown & ~shrunk


@pytest.mark.parametrize("type_name", TYPES_WITH_BOXES)
@pytest.mark.parametrize("difficulty", [0.0, 0.5, 0.9])
def test_physics_surface_equals_the_sampled_field_away_from_the_faces(type_name, difficulty):
    tile = build_tile(type_name, difficulty, np.random.default_rng(0))
    x, y = _tile_grid(8.0, CELL_M)
    surface = surface_height(tile.physics_heights_m, x, y, tile.boxes)
    excused = np.zeros(x.shape, dtype=bool)
    for box in tile.boxes:
        excused |= near_a_face(box, x, y, np.sqrt(2) * CELL_M + 1e-6)
    # Bands along the faces (a pit ring's four sides also have faces inside each other), but the
    # middle of every stair tread along the axis is compared.
    assert excused.mean() < 0.6
    if type_name.startswith("stairs"):
        treads = np.round((4.0 - (np.arange(8) + 0.5) * STEP_WIDTH_M) / CELL_M).astype(int)
        assert not np.any(excused[80 - treads, 80])
    np.testing.assert_allclose(surface[~excused], tile.heights_m[~excused], atol=1e-5)


@pytest.mark.parametrize("type_name, climbs", [("stairs_down", True), ("stairs_up", False)])
def test_stair_risers_are_vertical_faces(type_name, climbs):
    difficulty = 0.5
    step = tile_parameters(difficulty).step_height_m
    tile = build_tile(type_name, difficulty, np.random.default_rng(0))
    # From the tile edge (x = -3.99 m) onto the platform (|x| <= 1.5 m) along y = 0, every millimetre.
    x = np.arange(-3.99, -1.5, 0.001)
    y = np.zeros_like(x)
    field = np.interp(x, _tile_grid(8.0, CELL_M)[0][:, 0], tile.physics_heights_m[:, 80])
    surface = surface_height(field, x, y, tile.boxes)
    rise = np.diff(surface) * (1 if climbs else -1)
    jumps = np.flatnonzero(rise > 0.9 * step)
    # 8 treads of 0.30 m between the edge and the top (or bottom) tread at r <= 1.6 m: 8 risers,
    # each one a jump of one step within a millimetre, one tread width apart; treads are level.
    assert len(jumps) == 8
    np.testing.assert_allclose(np.diff(x[jumps]), STEP_WIDTH_M, atol=0.002)
    assert np.all(np.abs(np.delete(rise, jumps)) < 1e-6)


@pytest.mark.parametrize("type_name", ["trench", "bridge"])
@pytest.mark.parametrize("difficulty", [0.0, 0.9])
def test_corridor_boxes_give_the_exact_width_on_all_eight_axes(type_name, difficulty):
    p = tile_parameters(difficulty)
    width = p.trench_width_m if type_name == "trench" else p.bridge_width_m
    tile = build_tile(type_name, difficulty, np.random.default_rng(0))
    assert len(tile.boxes) == 2 * RADIAL_CORRIDORS
    for k in range(RADIAL_CORRIDORS):
        yaw = k * 2 * np.pi / RADIAL_CORRIDORS
        pair = tile.boxes[2 * k : 2 * k + 2]
        lateral = [-np.sin(yaw) * b.center_m[0] + np.cos(yaw) * b.center_m[1] for b in pair]
        half = [b.half_size_m[1] for b in pair]
        if type_name == "trench":  # inner faces of the two wall liners
            assert half == [WALL_LINER_THICKNESS_M / 2] * 2
            gap = (lateral[0] - half[0]) - (lateral[1] + half[1])
        else:  # outer faces of the two half decks
            gap = (lateral[0] + half[0]) - (lateral[1] - half[1])
        assert gap == pytest.approx(width, abs=1e-9)
        assert all(b.yaw_rad == pytest.approx(yaw) for b in pair)


@pytest.mark.parametrize("type_name", TYPES_WITH_BOXES)
def test_every_row_has_the_same_boxes_but_their_places(type_name):
    shapes = set()
    for difficulty in np.arange(10) / 10:
        boxes = build_tile(type_name, difficulty, np.random.default_rng(0)).boxes
        shapes.add(tuple((b.half_size_m, b.yaw_rad) for b in boxes))
    assert len(shapes) == 1


@pytest.mark.parametrize("difficulty", [0.0, 0.9])
def test_raised_obstacles_are_boxes_with_faces_halfway_between_vertices(difficulty):
    tile = build_tile("discrete_obstacles", difficulty, np.random.default_rng(2))
    x, y = _tile_grid(8.0, CELL_M)
    assert len(tile.boxes) > 10
    # The physics surface is the sampled field at every vertex (no vertex on a face), the field
    # under a box is the level ground, and holes stay in the field.
    surface = surface_height(tile.physics_heights_m, x, y, tile.boxes)
    np.testing.assert_allclose(surface, tile.heights_m, atol=1e-6)
    assert np.all(tile.physics_heights_m <= 0.0) and np.any(tile.physics_heights_m < 0.0)
    for box in tile.boxes[:10]:
        edge = box.center_m[0] + box.half_size_m[0]  # a face, halfway between two vertices
        assert (edge / CELL_M) % 1.0 == pytest.approx(0.5, abs=1e-6)


def test_other_tiles_have_no_boxes_and_one_field():
    for type_name in ("flat", "smooth_slope", "rough_slope", "stepping_stones"):
        tile = build_tile(type_name, 0.5, np.random.default_rng(1))
        assert tile.boxes == ()
        np.testing.assert_array_equal(tile.physics_heights_m, tile.heights_m)
