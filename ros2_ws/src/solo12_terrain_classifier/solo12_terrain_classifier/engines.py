"""Load a HeightField into MuJoCo (hfield) and PyBullet (GEOM_HEIGHTFIELD) so both match height_at.

Both engines take a vertex grid, like HeightField, but each lays it out its own way:

- MuJoCo: elevation data is nrow x ncol, row-major, rows along +y, columns
  along +x, so data[iy, ix] = heights_m[ix, iy] (the transpose). The geom
  spans [-size_x, size_x] x [-size_y, size_y] around its position and the
  surface is pos_z + elevation * size_z with the elevation normalised to
  [0, 1] (MuJoCo rescales user data to [0, 1] itself; we hand it already
  normalised, so nothing changes). size[3] is the thickness of the solid below.
- PyBullet: heightfieldData is x-fastest (numHeightfieldRows = nx along x,
  numHeightfieldColumns = ny along y), metres scaled by meshScale, and the
  shape's local origin is the centre of its bounding box, z included: the body
  goes at (field centre x, field centre y, (min + max) / 2).

Inside a grid cell both engines triangulate along one diagonal while
height_at is bilinear: they agree exactly at vertices and wherever a cell's
four corners are coplanar (flat ground, planar slopes, stair treads), and
differ by at most a quarter of the cell's twist |h00 + h11 - h10 - h01| elsewhere.

A course (courses.py) loads as its `physics_field` plus its `boxes` (solids.Box: stair treads,
obstacles, trench walls, bridge decks): `add_course_to_mjspec` / `load_course_pybullet`, or
`add_ground_to_mjspec` / `load_ground_pybullet` for any field and boxes. The course's `field`
is the sampling truth (height map, classifier) and is not loaded.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

from solo12_terrain_classifier.heightfield import HeightField
from solo12_terrain_classifier.solids import Box, add_boxes_to_mjspec, load_boxes_pybullet

MIN_ELEVATION_RANGE_M = 1e-3  # MuJoCo needs size_z > 0 even for a level field
DEFAULT_BASE_THICKNESS_M = 1.0
RAY_BATCH = 1024


def _elevation(field: HeightField) -> tuple[np.ndarray, float, float]:
    """(normalised elevations in [0, 1], z offset, z range) so that z = offset + e * range."""
    h_min, h_max = field.height_range_m
    span = h_max - h_min
    if span < MIN_ELEVATION_RANGE_M:
        return np.zeros(field.shape), h_min, MIN_ELEVATION_RANGE_M
    return (field.heights_m.astype(np.float64) - h_min) / span, h_min, span


def add_heightfield_to_mjspec(
    spec: mujoco.MjSpec,
    field: HeightField,
    name: str = "terrain",
    base_thickness_m: float = DEFAULT_BASE_THICKNESS_M,
    friction: tuple[float, float, float] | None = None,
) -> None:
    """Add an hfield asset `name` and a world geom `name` whose surface equals field.height_at.

    friction: MuJoCo's (sliding, torsional, rolling); the spec default when None.
    """
    if base_thickness_m <= 0.0:
        raise ValueError(f"base_thickness_m must be positive, got {base_thickness_m}")
    elevation, z_offset, z_range = _elevation(field)
    nx, ny = field.shape
    size_x, size_y = field.size_m
    hfield = spec.add_hfield()
    hfield.name = name
    hfield.nrow = ny  # rows run along y
    hfield.ncol = nx
    hfield.size = [size_x / 2, size_y / 2, z_range, base_thickness_m]
    hfield.userdata = elevation.T.ravel().tolist()
    geom = spec.worldbody.add_geom()
    geom.name = name
    geom.type = mujoco.mjtGeom.mjGEOM_HFIELD
    geom.hfieldname = name
    center_x, center_y = field.center_xy_m
    geom.pos = [center_x, center_y, z_offset]
    if friction is not None:
        geom.friction = list(friction)


def load_heightfield_pybullet(
    client_id: int, field: HeightField, lateral_friction: float | None = None
) -> int:
    """Create a static PyBullet body whose surface equals field.height_at; returns its body id."""
    import pybullet  # imported here: the MuJoCo-only training env need not load it

    nx, ny = field.shape
    heights = field.heights_m.astype(np.float64)
    shape = pybullet.createCollisionShape(
        shapeType=pybullet.GEOM_HEIGHTFIELD,
        meshScale=[field.cell_size_m, field.cell_size_m, 1.0],
        heightfieldData=heights.ravel(order="F").tolist(),  # x fastest
        numHeightfieldRows=nx,
        numHeightfieldColumns=ny,
        physicsClientId=client_id,
    )
    if shape < 0:
        raise RuntimeError(f"PyBullet refused a {nx} x {ny} heightfield")
    h_min, h_max = field.height_range_m
    center_x, center_y = field.center_xy_m
    body = pybullet.createMultiBody(
        baseMass=0.0,
        baseCollisionShapeIndex=shape,
        basePosition=[center_x, center_y, 0.5 * (h_min + h_max)],
        physicsClientId=client_id,
    )
    if lateral_friction is not None:
        pybullet.changeDynamics(body, -1, lateralFriction=lateral_friction, physicsClientId=client_id)
    return body


def add_ground_to_mjspec(
    spec: mujoco.MjSpec,
    field: HeightField,
    boxes: Sequence[Box] = (),
    name: str = "terrain",
    ground_contacts: bool = True,
) -> list[str]:
    """The field as hfield geom `name` and the boxes as world geoms `<name>_box_<k>`; returns
    the ground geom names. ground_contacts: solo12_description.mujoco_model.use_ground_contacts
    on all of them, the training's heightfield contact settings (no no-slip pass, the ground's
    solref, friction and condim decide), so a foot meets a tread box as it meets the field."""
    add_heightfield_to_mjspec(spec, field, name=name)
    names = [name, *add_boxes_to_mjspec(spec, boxes, name_prefix=f"{name}_box")]
    if ground_contacts:
        from solo12_description import mujoco_model

        mujoco_model.use_ground_contacts(spec, names)
    return names


def add_course_to_mjspec(spec: mujoco.MjSpec, course, name: str = "terrain", ground_contacts: bool = True):
    """A course's physics ground (physics_field + boxes) in the spec; see add_ground_to_mjspec."""
    return add_ground_to_mjspec(spec, course.physics_field, course.boxes, name, ground_contacts)


def load_ground_pybullet(
    client_id: int, field: HeightField, boxes: Sequence[Box] = (), lateral_friction: float | None = None
) -> list[int]:
    """The field as a heightfield body and each box as a static body; returns their body ids,
    the heightfield's first."""
    ground = load_heightfield_pybullet(client_id, field, lateral_friction=lateral_friction)
    return [ground, *load_boxes_pybullet(client_id, boxes, lateral_friction=lateral_friction)]


def load_course_pybullet(client_id: int, course, lateral_friction: float | None = None) -> list[int]:
    """A course's physics ground (physics_field + boxes) in PyBullet; see load_ground_pybullet."""
    return load_ground_pybullet(client_id, course.physics_field, course.boxes, lateral_friction)


def mujoco_ray_heights(
    model: mujoco.MjModel, data: mujoco.MjData, xy_m: np.ndarray, top_z_m: float
) -> np.ndarray:
    """Surface heights (m) under (N, 2) points by casting rays down from top_z_m (NaN where none hit)."""
    points = np.asarray(xy_m, dtype=np.float64)
    heights = np.full(points.shape[0], np.nan)
    down = np.array([0.0, 0.0, -1.0])
    geom_id = np.zeros(1, dtype=np.int32)
    for k, (x, y) in enumerate(points):
        distance = mujoco.mj_ray(model, data, np.array([x, y, top_z_m]), down, None, 1, -1, geom_id)
        if distance >= 0.0:
            heights[k] = top_z_m - distance
    return heights


def pybullet_ray_heights(client_id: int, xy_m: np.ndarray, top_z_m: float, bottom_z_m: float) -> np.ndarray:
    """Surface heights (m) under (N, 2) points with one rayTestBatch (NaN where none hit)."""
    import pybullet

    points = np.asarray(xy_m, dtype=np.float64)
    starts = np.column_stack([points, np.full(len(points), top_z_m)])
    ends = np.column_stack([points, np.full(len(points), bottom_z_m)])
    heights = np.full(len(points), np.nan)
    for first in range(0, len(points), RAY_BATCH):  # PyBullet caps the rays per batch
        hits = pybullet.rayTestBatch(
            starts[first : first + RAY_BATCH].tolist(),
            ends[first : first + RAY_BATCH].tolist(),
            physicsClientId=client_id,
        )
        heights[first : first + len(hits)] = [hit[3][2] if hit[0] >= 0 else np.nan for hit in hits]
    return heights
