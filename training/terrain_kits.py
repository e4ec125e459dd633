"""Movable terrain boxes: every env carries the boxes of its own tile (MuJoCo mocap bodies).

Stair treads, trench wall liners and bridge decks are boxes (solo12_terrain_classifier.solids),
a set per tile. As static geoms, the 2,080 boxes of the 10 x 20 matrix would be paid for by
every env at every physics step (geom kinematics, broad phase: one mj_step 56 us instead of
23 us for the heightfield alone; the kits: 28 us; training/README.md). Instead the model holds
one *kit* per terrain type that has boxes, made of mocap bodies,
and each env moves its own tile's kit into place at every reset and keeps the other kits
parked under the terrain. mocap_pos lives in mjData, so each env's world has its own kit
placement; rollout sets it every physics step from the control vector (control_spec with
mjSTATE_MOCAP_POS).

For the stair, trench and bridge types every tile's boxes have the same sizes and yaws
(terrain.ROW_INVARIANT_BOX_TYPES), so one kit fits every row; boxes that keep their placement
relative to each other on every tile ride one body (the four sides of a stair pit's ring). A
robot that walks onto a neighbouring tile meets that tile's physics heightfield without its
boxes: ramped stairs, trench corridors 7.5 cm wider each side, bridge decks 7.5 cm narrower
each side. (The raised obstacles of discrete-obstacle tiles differ from tile to tile: they are
static geoms in the models of those tiles' envs, terrain_curriculum.MatrixTerrain.)
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from solo12_description import mujoco_model
from solo12_terrain_classifier.solids import Box, yaw_quat_wxyz
from solo12_terrain_classifier.terrain import ROW_INVARIANT_BOX_TYPES

PARK_Z_M = -30.0  # under the heightfield's solid base: no robot ever gets there
PARK_SPACING_M = 10.0  # parked bodies apart by more than the largest box (a pit ring, 8 m)
PLACEMENT_TOLERANCE_M = 1e-6


@dataclass(frozen=True)
class KitBody:
    """One mocap body: its box geoms relative to the body position."""

    name: str
    geoms: tuple[Box, ...]  # centres relative to the body


class TerrainKits:
    """The kits of a terrain matrix and, per tile, where every kit body goes."""

    def __init__(
        self,
        tile_types: np.ndarray,
        tile_boxes: tuple[tuple[tuple[Box, ...], ...], ...],
        kit_types: tuple[str, ...] = ROW_INVARIANT_BOX_TYPES,
    ) -> None:
        rows, cols = tile_types.shape
        self.bodies: list[KitBody] = []
        placements = {}  # type -> (body indices, (rows, cols, nb, 3) positions of that type's tiles)
        for type_name in dict.fromkeys(tile_types.ravel()):
            if type_name not in kit_types:
                continue
            tiles = [(r, c) for r in range(rows) for c in range(cols) if tile_types[r, c] == type_name]
            box_sets = [tile_boxes[r][c] for r, c in tiles]
            if not box_sets[0]:
                continue
            _check_same_shapes(type_name, box_sets)
            centres = np.array([[b.center_m for b in boxes] for boxes in box_sets])  # (tiles, k, 3)
            groups = _rigid_groups(centres)
            first = len(self.bodies)
            for g, members in enumerate(groups):
                leader = centres[0, members[0]]
                geoms = tuple(
                    Box(tuple(centres[0, k] - leader), box_sets[0][k].half_size_m, box_sets[0][k].yaw_rad)
                    for k in members
                )
                self.bodies.append(KitBody(f"kit_{type_name}_{g}", geoms))
            leaders = [members[0] for members in groups]
            placements[type_name] = (first, tiles, centres[:, leaders])
        self.num_bodies = len(self.bodies)
        self.parked_m = np.array(
            [[PARK_SPACING_M * b, 0.0, PARK_Z_M] for b in range(self.num_bodies)], dtype=np.float64
        )
        # (rows, cols, bodies, 3): every tile's placement, other types' kits parked.
        self.positions_m = np.broadcast_to(self.parked_m, (rows, cols, self.num_bodies, 3)).copy()
        for first, tiles, leaders in placements.values():
            for (r, c), body_positions in zip(tiles, leaders, strict=True):
                self.positions_m[r, c, first : first + len(body_positions)] = body_positions

    def add_to_spec(self, spec: mujoco.MjSpec) -> None:
        """Mocap bodies with box geoms (the ground's contact settings), parked."""
        for body, parked in zip(self.bodies, self.parked_m, strict=True):
            mocap = spec.worldbody.add_body(name=body.name, mocap=True, pos=parked.tolist())
            for k, box in enumerate(body.geoms):
                geom = mocap.add_geom(
                    name=f"{body.name}_{k}",
                    type=mujoco.mjtGeom.mjGEOM_BOX,
                    pos=list(box.center_m),
                    quat=yaw_quat_wxyz(box.yaw_rad),
                    size=list(box.half_size_m),
                )
                mujoco_model.set_ground_contact(geom)

    def positions_for(self, levels: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """(n, bodies, 3) mocap positions for envs on tiles (levels[i], cols[i])."""
        return self.positions_m[np.asarray(levels), np.asarray(cols)]


def _check_same_shapes(type_name: str, box_sets: list[tuple[Box, ...]]) -> None:
    reference = [(b.half_size_m, b.yaw_rad) for b in box_sets[0]]
    for boxes in box_sets[1:]:
        if [(b.half_size_m, b.yaw_rad) for b in boxes] != reference:
            raise ValueError(
                f"{type_name} tiles differ in their boxes' number, sizes or yaws: one kit cannot serve them"
            )


def _rigid_groups(centres: np.ndarray) -> list[list[int]]:
    """Box indices grouped by constant relative placement over all tiles (centres: (tiles, k, 3))."""
    groups: list[list[int]] = []
    for k in range(centres.shape[1]):
        for members in groups:
            offsets = centres[:, k] - centres[:, members[0]]
            if np.all(np.abs(offsets - offsets[0]) < PLACEMENT_TOLERANCE_M):
                members.append(k)
                break
        else:
            groups.append([k])
    return groups
