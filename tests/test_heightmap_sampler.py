"""Height-map sampler: grid layout, yaw alignment and agreement with HeightField.height_at."""

import numpy as np
import pytest
from solo12_description.constants import HEIGHT_MAP_SHAPE, HEIGHT_MAP_SIZE
from solo12_terrain_classifier.heightfield import HeightField
from solo12_terrain_classifier.heightmap import HeightMapSampler, grid_offsets_m, sample_height_map
from solo12_terrain_classifier.terrain import generate_terrain_matrix


def step_field() -> HeightField:
    """4 m x 4 m around the origin, 0.05 m cells; 0.1 m high for x >= 0.3 m (vertex 46 is at x = 0.3)."""
    x = -2.0 + 0.05 * np.arange(81)
    heights = np.where(x >= 0.3 - 1e-9, 0.1, 0.0)[:, None] * np.ones((1, 81))
    return HeightField(heights, 0.05, (-2.0, -2.0), np.zeros((81, 81)))


def test_step_edge_lands_in_the_right_cells_for_yaw_0():
    maps = sample_height_map(step_field(), np.array([[0.0, 0.0]]), np.array([0.0]))
    assert maps.shape == (1, HEIGHT_MAP_SIZE)
    grid = maps[0].reshape(HEIGHT_MAP_SHAPE)  # [ix, iy]: ix forward from x = -0.8, iy left from y = -0.5
    # Grid x = -0.8 + 0.05 ix, so x >= 0.3 from ix = 22 on; every column alike.
    np.testing.assert_allclose(grid[22:], 0.1, atol=1e-5)
    np.testing.assert_allclose(grid[:22], 0.0, atol=1e-5)


def test_step_edge_lands_in_the_right_cells_for_yaw_90_deg():
    maps = sample_height_map(step_field(), np.array([[0.0, 0.0]]), np.array([np.pi / 2]))
    grid = maps[0].reshape(HEIGHT_MAP_SHAPE)
    # Facing +y, a grid point (gx, gy) sits at world (-gy, gx): world x >= 0.3 means gy <= -0.3,
    # i.e. iy <= 4 (gy = -0.5 + 0.05 iy), on the robot's right, in every row.
    np.testing.assert_allclose(grid[:, :5], 0.1, atol=1e-5)
    np.testing.assert_allclose(grid[:, 5:], 0.0, atol=1e-5)


def test_shifted_base_moves_the_edge():
    # Base at x = 0.1: the edge is 0.2 m ahead, first at ix = 20 (gx = 0.2).
    grid = sample_height_map(step_field(), np.array([[0.1, 0.37]]), np.array([0.0]))[0].reshape(
        HEIGHT_MAP_SHAPE
    )
    np.testing.assert_allclose(grid[20:], 0.1, atol=1e-5)
    np.testing.assert_allclose(grid[:20], 0.0, atol=1e-5)


def test_matches_height_at_on_the_terrain_matrix_for_many_robots():
    field = generate_terrain_matrix(rows=2, cols=20, seed=3).field
    rng = np.random.default_rng(0)
    x_min, x_max, y_min, y_max = field.bounds_m
    # Some bases near and beyond the edge, to exercise clamping.
    base = rng.uniform([x_min - 1.0, y_min - 1.0], [x_max + 1.0, y_max + 1.0], size=(300, 2))
    yaw = rng.uniform(-np.pi, np.pi, size=300)
    maps = HeightMapSampler(field).sample(base, yaw)
    offsets = grid_offsets_m()
    cos, sin = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    world_x = base[:, :1] + cos * offsets[:, 0] - sin * offsets[:, 1]
    world_y = base[:, 1:] + sin * offsets[:, 0] + cos * offsets[:, 1]
    # 1e-4 m: float32 rounding of positions on 2 m / 0.05 m drops (bridge tiles).
    np.testing.assert_allclose(maps, field.height_at(world_x, world_y), atol=1e-4)
    assert maps.dtype == np.float32 and np.all(np.isfinite(maps))


@pytest.mark.parametrize(
    "base, yaw",
    [
        (np.zeros((2, 3)), np.zeros(2)),
        (np.zeros((2, 2)), np.zeros(3)),
        (np.array([[np.nan, 0.0]]), np.zeros(1)),
    ],
)
def test_bad_poses_are_refused(base, yaw):
    with pytest.raises(ValueError):
        sample_height_map(step_field(), base, yaw)
