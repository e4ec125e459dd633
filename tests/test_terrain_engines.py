"""The same HeightField in MuJoCo and PyBullet: ray casts find height_at within 1 cm.

Both engines triangulate a cell along one diagonal and height_at is bilinear,
so the points are grid vertices (every surface agrees there) and points inside
cells whose four corners are coplanar (flat ground, slope faces, stair treads),
where triangles and bilinear patch are the same plane. PyBullet's rays miss
the last row and column of vertices, so points stay off the far edges.
"""

import mujoco
import numpy as np
import pybullet
import pytest
from solo12_terrain_classifier.courses import load_course
from solo12_terrain_classifier.engines import (
    add_heightfield_to_mjspec,
    load_heightfield_pybullet,
    mujoco_ray_heights,
    pybullet_ray_heights,
)
from solo12_terrain_classifier.heightfield import HeightField
from solo12_terrain_classifier.terrain import make_tile

TOLERANCE_M = 0.01


def tile_field(type_name: str) -> HeightField:
    heights, labels = make_tile(type_name, 0.6, np.random.default_rng(4))
    # Cropped to 160 x 130 vertices and moved off the origin: the tiles are symmetric under
    # x <-> y, so a transposed or misplaced field would otherwise pass.
    return HeightField(heights[:, 30:], 0.05, (3.0, -7.0), labels[:, 30:])


def probe_points(field: HeightField, rng: np.random.Generator, n: int = 200) -> np.ndarray:
    """n / 2 interior vertices and n / 2 points inside planar cells, world (x, y)."""
    nx, ny = field.shape
    ix = rng.integers(1, nx - 2, n // 2)
    iy = rng.integers(1, ny - 2, n // 2)
    vertices = np.column_stack(field.vertex_xy(ix, iy))
    h = field.heights_m.astype(np.float64)
    twist = np.abs(h[:-1, :-1] + h[1:, 1:] - h[1:, :-1] - h[:-1, 1:])[:-1, :-1]
    planar = np.argwhere(twist < 1e-6)
    picks = planar[rng.integers(0, len(planar), n - n // 2)]
    inside = (
        np.column_stack(field.vertex_xy(picks[:, 0], picks[:, 1]))
        + rng.uniform(0.05, 0.95, size=(len(picks), 2)) * field.cell_size_m
    )
    return np.vstack([vertices, inside])


def mujoco_heights(spec: mujoco.MjSpec, field: HeightField, xy: np.ndarray) -> np.ndarray:
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return mujoco_ray_heights(model, data, xy, field.height_range_m[1] + 1.0)


def pybullet_heights(field: HeightField, xy: np.ndarray) -> np.ndarray:
    client = pybullet.connect(pybullet.DIRECT)
    try:
        load_heightfield_pybullet(client, field)
        h_min, h_max = field.height_range_m
        return pybullet_ray_heights(client, xy, h_max + 1.0, h_min - 1.0)
    finally:
        pybullet.disconnect(client)


FIELDS = {
    "stairs_down_tile": lambda: tile_field("stairs_down"),
    "smooth_slope_tile": lambda: tile_field("smooth_slope"),
    "trench_tile": lambda: tile_field("trench"),
    "all_course": lambda: load_course("all").field,
}


@pytest.mark.parametrize("name", sorted(FIELDS))
def test_mujoco_pybullet_and_numpy_agree(name):
    field = FIELDS[name]()
    xy = probe_points(field, np.random.default_rng(1))
    expected = field.height_at(xy[:, 0], xy[:, 1])
    spec = mujoco.MjSpec()
    add_heightfield_to_mjspec(spec, field)
    from_mujoco = mujoco_heights(spec, field, xy)
    from_pybullet = pybullet_heights(field, xy)
    assert not np.any(np.isnan(from_mujoco)) and not np.any(np.isnan(from_pybullet))
    np.testing.assert_allclose(from_mujoco, expected, atol=TOLERANCE_M)
    np.testing.assert_allclose(from_pybullet, expected, atol=TOLERANCE_M)
    # The points span real relief, so a misplaced field could not pass by luck.
    assert np.ptp(expected) > 0.3


def test_level_field_loads_in_both_engines():
    field = load_course("flat").field
    xy = np.array([[1.0, 0.5], [10.0, -3.0]])
    spec = mujoco.MjSpec()
    add_heightfield_to_mjspec(spec, field)
    np.testing.assert_allclose(mujoco_heights(spec, field, xy), 0.0, atol=1e-6)
    np.testing.assert_allclose(pybullet_heights(field, xy), 0.0, atol=1e-6)


def test_terrain_joins_the_solo12_spec():
    mujoco_model = pytest.importorskip("solo12_description.mujoco_model")
    spec = mujoco_model.build_spec(floor=False)
    field = tile_field("stairs_up")
    add_heightfield_to_mjspec(spec, field)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    # Rays away from the robot (spawned near the world origin, outside this tile) hit the terrain.
    xy = probe_points(field, np.random.default_rng(2), n=20)
    geom_id = np.zeros(1, dtype=np.int32)
    terrain_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "terrain")
    for x, y in xy:
        mujoco.mj_ray(model, data, np.array([x, y, 2.0]), np.array([0.0, 0.0, -1.0]), None, 1, -1, geom_id)
        assert geom_id[0] == terrain_id
    np.testing.assert_allclose(
        mujoco_ray_heights(model, data, xy, 2.0), field.height_at(xy[:, 0], xy[:, 1]), atol=TOLERANCE_M
    )
