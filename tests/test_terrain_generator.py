"""Terrain matrix: determinism, column proportions, difficulty scaling, trench/bridge geometry, labels."""

import numpy as np
import pytest
from solo12_terrain_classifier.classes import CLASS_ID, CLASS_OF_TYPE, TYPE_PROPORTIONS
from solo12_terrain_classifier.terrain import (
    BRIDGE_DROP_M,
    RADIAL_INNER_M,
    RADIAL_OUTER_M,
    TRENCH_WALL_HEIGHT_M,
    column_types,
    generate_terrain_matrix,
    make_tile,
    tile_parameters,
)

CELL_M = 0.05
N = 160  # vertices per 8 m tile; the tile centre is vertex 80


def test_same_seed_same_terrain_other_seed_differs():
    a = generate_terrain_matrix(rows=3, cols=20, seed=5)
    b = generate_terrain_matrix(rows=3, cols=20, seed=5)
    c = generate_terrain_matrix(rows=3, cols=20, seed=6)
    np.testing.assert_array_equal(a.field.heights_m, b.field.heights_m)
    np.testing.assert_array_equal(a.field.labels, b.field.labels)
    assert not np.array_equal(a.field.heights_m, c.field.heights_m)


def test_columns_follow_the_paper_proportions():
    types = column_types(20)
    counts = {name: types.count(name) for name in TYPE_PROPORTIONS}
    # 0.1 x 20 = 2 columns each, trench 0.25 x 20 = 5, bridge 0.15 x 20 = 3.
    assert counts == {name: round(share * 20) for name, share in TYPE_PROPORTIONS.items()}
    assert types[:2] == ("smooth_slope", "smooth_slope") and types[-3:] == ("bridge",) * 3


def test_matrix_layout_and_size():
    matrix = generate_terrain_matrix()
    # 10 x 8 m along x, 20 x 8 m along y, 4 m border each side.
    assert matrix.field.shape == (10 * N + 160, 20 * N + 160)
    assert matrix.field.bounds_m[0] == pytest.approx(-4.0) and matrix.field.bounds_m[2] == pytest.approx(-4.0)
    assert matrix.tile_types.shape == (10, 20)
    assert matrix.tile_origin_xy(2, 3) == (20.0, 28.0)
    np.testing.assert_allclose(matrix.difficulties, np.arange(10) / 10)
    np.testing.assert_allclose(matrix.tile_centers_xy[2, 3], (20.0, 28.0))


def test_spawn_areas_are_level_and_inside_one_metre():
    matrix = generate_terrain_matrix(rows=10, cols=20, seed=1)
    rng = np.random.default_rng(0)
    for row in (0, 9):
        for col in range(20):
            points = matrix.spawn_xy(row, col, rng, n=50)
            centre = np.array(matrix.tile_origin_xy(row, col))
            assert np.all(np.abs(points - centre) <= 0.5)
            heights = matrix.field.height_at(points[:, 0], points[:, 1])
            assert np.ptp(heights) < 1e-6, (row, col, matrix.tile_types[row, col])


def test_difficulty_rises_along_rows():
    low, high = tile_parameters(0.0), tile_parameters(0.9)
    assert low.slope == 0.0 and high.slope == pytest.approx(0.675)  # paper's code: 0.75 d
    # Paper fork's 0.5 scale on upstream 0.05 + 0.18 d: 2.5 cm on row 0, 10.6 cm on row 9.
    assert low.step_height_m == pytest.approx(0.025) and high.step_height_m == pytest.approx(0.106)
    assert high.obstacle_height_m > low.obstacle_height_m
    assert high.stone_size_m < low.stone_size_m and high.stone_gap_m > low.stone_gap_m
    matrix = generate_terrain_matrix(rows=10, cols=20, seed=2)
    heights = matrix.field.heights_m
    types = list(matrix.tile_types[0])

    def tile(row: int, col: int) -> np.ndarray:
        return heights[80 + row * N : 80 + (row + 1) * N, 80 + col * N : 80 + (col + 1) * N]

    stairs = types.index("stairs_down")
    slope = types.index("smooth_slope") + 1  # the second smooth-slope column is a hill
    stair_rise = [np.max(np.abs(np.diff(tile(r, stairs)[:, 80]))) for r in range(10)]
    hill_top = [tile(r, slope)[80, 80] for r in range(10)]
    assert np.all(np.diff(stair_rise) > 0) and np.all(np.diff(hill_top) > 0)
    assert stair_rise[0] == pytest.approx(0.025, abs=1e-6) and stair_rise[9] == pytest.approx(0.106, abs=1e-6)
    # A 0.675 slope climbs from the edge (4 m out) to the 3 m platform: 0.675 x 2.5 m = 1.69 m.
    assert hill_top[9] == pytest.approx(1.6875, abs=1e-5)


def lateral_width_m(heights: np.ndarray, labels: np.ndarray, radius_m: float) -> float:
    """Width of the level corridor along +x, measured across it at radius_m from the centre."""
    ix = 80 + int(round(radius_m / CELL_M))
    level = np.abs(heights[ix, :]) < 1e-6
    # contiguous run of level vertices through the axis (iy = 80)
    left = right = 80
    while level[left - 1]:
        left -= 1
    while level[right + 1]:
        right += 1
    return (right - left + 1) * CELL_M


@pytest.mark.parametrize(
    "type_name, widths_m, off_path_m",
    [("trench", (0.60, 0.30), TRENCH_WALL_HEIGHT_M), ("bridge", (0.80, 0.40), -BRIDGE_DROP_M)],
)
def test_radial_corridor_widths_heights_and_labels(type_name, widths_m, off_path_m):
    # Row 0 (difficulty 0) is the widest, row 9 (0.9) the narrowest; widths shrink every row.
    rows = [tile_parameters(d) for d in np.arange(10) / 10]
    widths = [p.trench_width_m if type_name == "trench" else p.bridge_width_m for p in rows]
    assert np.all(np.diff(widths) < -0.03)
    for difficulty, width in zip((0.0, 0.9), widths_m, strict=True):
        heights, labels = make_tile(type_name, difficulty, np.random.default_rng(0))
        # Level vertices across the corridor: the width rounded to the 5 cm grid (+- one cell).
        assert abs(lateral_width_m(heights, labels, 2.5) - width) <= CELL_M + 1e-9
        own = CLASS_ID[CLASS_OF_TYPE[type_name]]
        # Corridor floor along all 8 axes at r = 2.5 m is level ground labelled trench/bridge.
        for k in range(8):
            angle = k * np.pi / 4
            ix = 80 + int(round(2.5 * np.cos(angle) / CELL_M))
            iy = 80 + int(round(2.5 * np.sin(angle) / CELL_M))
            assert heights[ix, iy] == 0.0 and labels[ix, iy] == own
        # Between two corridors (22.5 deg) stands the wall or lies the drop.
        ix = 80 + int(round(2.5 * np.cos(np.pi / 8) / CELL_M))
        iy = 80 + int(round(2.5 * np.sin(np.pi / 8) / CELL_M))
        assert heights[ix, iy] == pytest.approx(off_path_m) and labels[ix, iy] == own
        # Hub (r < 1.28 m) and outer ring (r > 3.68 m) are level and flat.
        for radius in (RADIAL_INNER_M - 0.1, RADIAL_OUTER_M + 0.1):
            ix = 80 + int(round(radius * np.cos(np.pi / 8) / CELL_M))
            iy = 80 + int(round(radius * np.sin(np.pi / 8) / CELL_M))
            assert heights[ix, iy] == 0.0 and labels[ix, iy] == CLASS_ID["flat"]


def test_tile_labels_carry_the_type_class_off_the_platform():
    rng = np.random.default_rng(0)
    for type_name in ("smooth_slope", "rough_slope", "stairs_up", "discrete_obstacles", "stepping_stones"):
        heights, labels = make_tile(type_name, 0.5, rng)
        assert heights.shape == labels.shape == (N, N)
        assert labels[80, 80] == CLASS_ID["flat"]  # the spawn area
        assert labels[5, 5] == CLASS_ID[CLASS_OF_TYPE[type_name]]


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="unknown terrain type"):
        make_tile("lava", 0.5, np.random.default_rng(0))
    with pytest.raises(ValueError, match="difficulty"):
        tile_parameters(1.5)
    with pytest.raises(ValueError, match="difficulty_rows"):
        generate_terrain_matrix(rows=2, cols=2, difficulty_rows=[0.1])
