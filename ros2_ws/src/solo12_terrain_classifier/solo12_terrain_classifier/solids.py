"""Solid boxes of the terrain: the vertical faces that a heightfield's vertex grid cannot give.

Between two vertices a heightfield's surface is a ramp one cell long, so a 5 cm stair riser on
the 0.05 m training grid is a 45-degree ramp, and a corridor's width can only change in whole
cells. Stair treads, trench walls and bridge decks are therefore also boxes standing in the
heightfield, with vertical faces where the terrain has them.

The HeightField stays what the height-map sampler and the classifier read (the policy's
height map is a 5 cm scan either way); the boxes exist in the physics engines only, standing in
a physics field that may be lowered under them (courses.py: `field` for sampling,
`physics_field` + `boxes` for the engines). The boxes agree with the sampling field: the
physics surface max(physics field, boxes) equals the sampling field at every vertex more than
one cell (diagonally: sqrt(2) cells) away from a vertical face of a box, i.e. where
`near_faces(boxes, x, y, cell)` is False.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Box:
    """A box with vertical sides, turned by yaw_rad about the world z axis."""

    center_m: tuple[float, float, float]  # x, y, z (m)
    half_size_m: tuple[float, float, float]  # half extents along the box's own x, y, z (m)
    yaw_rad: float = 0.0

    def __post_init__(self) -> None:
        center = tuple(float(v) for v in self.center_m)
        half = tuple(float(v) for v in self.half_size_m)
        if len(center) != 3 or len(half) != 3:
            raise ValueError(f"a box needs 3 centre and 3 half-size values, got {center}, {half}")
        if not all(np.isfinite(center + half + (float(self.yaw_rad),))):
            raise ValueError(f"box centre, size or yaw is not finite: {center}, {half}, {self.yaw_rad}")
        if min(half) <= 0.0:
            raise ValueError(f"box half sizes must be positive, got {half}")
        object.__setattr__(self, "center_m", center)
        object.__setattr__(self, "half_size_m", half)
        object.__setattr__(self, "yaw_rad", float(self.yaw_rad))

    @property
    def top_m(self) -> float:
        return self.center_m[2] + self.half_size_m[2]

    def shifted(self, dx_m: float, dy_m: float, dz_m: float = 0.0) -> Box:
        x, y, z = self.center_m
        return Box((x + dx_m, y + dy_m, z + dz_m), self.half_size_m, self.yaw_rad)

    def covers_xy(self, x_m: np.ndarray | float, y_m: np.ndarray | float) -> np.ndarray:
        """True where world points (x, y) lie over the box's footprint (edges included)."""
        dx = np.asarray(x_m, dtype=np.float64) - self.center_m[0]
        dy = np.asarray(y_m, dtype=np.float64) - self.center_m[1]
        c, s = np.cos(self.yaw_rad), np.sin(self.yaw_rad)
        local_x = c * dx + s * dy
        local_y = -s * dx + c * dy
        hx, hy, _ = self.half_size_m
        return (np.abs(local_x) <= hx + 1e-9) & (np.abs(local_y) <= hy + 1e-9)

    def face_distance_m(self, x_m: np.ndarray | float, y_m: np.ndarray | float) -> np.ndarray:
        """Chebyshev distance (in the box's frame) of world points (x, y) to the box's side faces:
        a vertex at distance d > cell has no face within its grid cells, diagonals included."""
        dx = np.asarray(x_m, dtype=np.float64) - self.center_m[0]
        dy = np.asarray(y_m, dtype=np.float64) - self.center_m[1]
        c, s = np.cos(self.yaw_rad), np.sin(self.yaw_rad)
        out_x = np.abs(c * dx + s * dy) - self.half_size_m[0]  # > 0 outside along the box's x
        out_y = np.abs(-s * dx + c * dy) - self.half_size_m[1]
        outside = (out_x > 0.0) | (out_y > 0.0)
        return np.where(outside, np.maximum(out_x, out_y), np.minimum(-out_x, -out_y))


def near_faces(boxes: Sequence[Box], x_m: np.ndarray, y_m: np.ndarray, distance_m: float) -> np.ndarray:
    """True where world points (x, y) lie within distance_m (Chebyshev) of any box's side face:
    the vertices the invariant max(field, boxes) == sampling field does not cover."""
    near = np.zeros(np.broadcast(np.asarray(x_m), np.asarray(y_m)).shape, dtype=bool)
    for box in boxes:
        near |= box.face_distance_m(x_m, y_m) <= distance_m + 1e-9
    return near


def surface_height(field_heights_m: np.ndarray, x_m: np.ndarray, y_m: np.ndarray, boxes: Sequence[Box]):
    """max(field, box tops) at points (x, y): the physics surface, given the field's heights there."""
    heights = np.array(field_heights_m, dtype=np.float64, copy=True)
    for box in boxes:
        heights = np.where(box.covers_xy(x_m, y_m), np.maximum(heights, box.top_m), heights)
    return heights


def yaw_quat_wxyz(yaw_rad: float) -> list[float]:
    return [float(np.cos(yaw_rad / 2)), 0.0, 0.0, float(np.sin(yaw_rad / 2))]


def add_boxes_to_mjspec(spec, boxes: Sequence[Box], name_prefix: str = "terrain_box") -> list[str]:
    """Static world box geoms named `<name_prefix>_<k>`; returns their names.

    Give them the ground's contact settings (solo12_description.mujoco_model.use_ground_contacts).
    """
    import mujoco  # the PyBullet-only nodes need not load MuJoCo

    names = []
    for k, box in enumerate(boxes):
        name = f"{name_prefix}_{k}"
        spec.worldbody.add_geom(
            name=name,
            type=mujoco.mjtGeom.mjGEOM_BOX,
            pos=list(box.center_m),
            quat=yaw_quat_wxyz(box.yaw_rad),
            size=list(box.half_size_m),
        )
        names.append(name)
    return names


def load_boxes_pybullet(
    client_id: int, boxes: Sequence[Box], lateral_friction: float | None = None
) -> list[int]:
    """One static PyBullet body per box; returns their body ids."""
    import pybullet

    bodies = []
    for box in boxes:
        shape = pybullet.createCollisionShape(
            pybullet.GEOM_BOX, halfExtents=list(box.half_size_m), physicsClientId=client_id
        )
        q = yaw_quat_wxyz(box.yaw_rad)
        body = pybullet.createMultiBody(
            baseMass=0.0,
            baseCollisionShapeIndex=shape,
            basePosition=list(box.center_m),
            baseOrientation=[q[1], q[2], q[3], q[0]],  # x y z w
            physicsClientId=client_id,
        )
        if lateral_friction is not None:
            pybullet.changeDynamics(body, -1, lateralFriction=lateral_friction, physicsClientId=client_id)
        bodies.append(body)
    return bodies
