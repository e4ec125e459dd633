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
    add_course_to_mjspec,
    add_heightfield_to_mjspec,
    load_course_pybullet,
    load_heightfield_pybullet,
    mujoco_ray_heights,
    pybullet_ray_heights,
)
from solo12_terrain_classifier.heightfield import HeightField
from solo12_terrain_classifier.solids import near_faces, surface_height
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


# --- a course's physics ground: physics_field + boxes (solids.py) in both engines -------------------


def course_ground_heights(course, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ray heights (MuJoCo, PyBullet) of the course's physics ground at world points."""
    top = max(course.physics_field.height_range_m[1], max((b.top_m for b in course.boxes), default=0.0)) + 1.0
    bottom = course.physics_field.height_range_m[0] - 1.0
    spec = mujoco.MjSpec()
    names = add_course_to_mjspec(spec, course)
    assert names[0] == "terrain" and len(names) == 1 + len(course.boxes)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    from_mujoco = mujoco_ray_heights(model, data, xy, top)
    client = pybullet.connect(pybullet.DIRECT)
    try:
        bodies = load_course_pybullet(client, course)
        assert len(bodies) == 1 + len(course.boxes)
        from_pybullet = pybullet_ray_heights(client, xy, top, bottom)
    finally:
        pybullet.disconnect(client)
    return from_mujoco, from_pybullet


def physics_surface(course, xy: np.ndarray) -> np.ndarray:
    x, y = xy[:, 0], xy[:, 1]
    return surface_height(course.physics_field.height_at(x, y), x, y, course.boxes)


@pytest.mark.parametrize("name", ["trench_bridge", "inclines_stairs", "planar_obstacles"])
def test_course_ground_loads_with_its_boxes_in_both_engines(name):
    course = load_course(name)
    field = course.physics_field
    rng = np.random.default_rng(5)
    # Random points off the far edges (PyBullet's rays miss the last vertices) and 5 mm or more
    # from any box face, where the ray must find max(field, boxes).
    x_min, x_max, y_min, y_max = field.bounds_m
    xy = np.column_stack([rng.uniform(x_min, x_max - 0.1, 3000), rng.uniform(y_min, y_max - 0.1, 3000)])
    xy = xy[~near_faces(course.boxes, xy[:, 0], xy[:, 1], 0.005)][:400]
    centres = np.array([b.center_m[:2] for b in course.boxes])  # and every box's centre
    xy = np.vstack([xy, centres[~near_faces(course.boxes, centres[:, 0], centres[:, 1], 0.005)]])
    expected = physics_surface(course, xy)
    from_mujoco, from_pybullet = course_ground_heights(course, xy)
    np.testing.assert_allclose(from_mujoco, expected, atol=TOLERANCE_M)
    np.testing.assert_allclose(from_pybullet, expected, atol=TOLERANCE_M)
    # Box tops are exact: no hfield triangle or margin above or below them.
    on_box = np.zeros(len(xy), dtype=bool)
    for box in course.boxes:
        on_box |= box.covers_xy(xy[:, 0], xy[:, 1]) & (box.top_m >= expected - 1e-9)
    assert on_box.sum() >= len(course.boxes) // 2
    np.testing.assert_allclose(from_mujoco[on_box], expected[on_box], atol=1e-4)
    np.testing.assert_allclose(from_pybullet[on_box], expected[on_box], atol=1e-3)


def test_risers_walls_and_deck_edges_stand_where_the_course_puts_them_in_both_engines():
    stairs_course, narrow = load_course("inclines_stairs"), load_course("trench_bridge")
    up = next(s for s in stairs_course.segments if s.type == "stairs" and s.params["step_height_m"] > 0)
    risers = up.x_start_m + 0.3 * np.arange(5)
    d = 0.005
    probes = {
        # course, points, expected heights
        "risers": (
            stairs_course,
            np.column_stack([np.r_[risers - d, risers + d], np.full(10, 0.4)]),
            np.r_[0.05 * np.arange(5), 0.05 * np.arange(1, 6)],
        ),
        "trench walls": (
            narrow,
            np.array([[3.5, -0.16 - d], [3.5, -0.16 + d], [3.5, 0.16 - d], [3.5, 0.16 + d]]),
            np.array([0.8, 0.0, 0.0, 0.8]),
        ),
        "deck edges": (
            narrow,
            np.array([[8.0, -0.21 - d], [8.0, -0.21 + d], [8.0, 0.21 - d], [8.0, 0.21 + d]]),
            np.array([-2.0, 0.0, 0.0, -2.0]),
        ),
    }
    for label, (course, xy, expected) in probes.items():
        from_mujoco, from_pybullet = course_ground_heights(course, xy)
        np.testing.assert_allclose(from_mujoco, expected, atol=1e-3, err_msg=f"mujoco {label}")
        np.testing.assert_allclose(from_pybullet, expected, atol=1e-3, err_msg=f"pybullet {label}")


def test_course_ground_geoms_get_the_heightfield_contact_settings():
    from solo12_description.mujoco_model import HFIELD_SOLREF

    course = load_course("trench_bridge")
    spec = mujoco.MjSpec()
    names = add_course_to_mjspec(spec, course)
    model = spec.compile()
    assert model.opt.noslip_iterations == 0
    for name in names:
        geom = model.geom(name)
        assert geom.priority[0] == 1
        np.testing.assert_allclose(geom.solref, HFIELD_SOLREF)
