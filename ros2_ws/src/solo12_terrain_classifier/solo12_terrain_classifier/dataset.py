"""Labelled height maps drawn from the terrain generator, for training and scoring the classifiers.

For a target class, each draw makes a fresh tile (`terrain.make_tile`) of a
terrain type that carries that class, at a random difficulty, and samples
height maps (`heightmap.sample_height_map`) at poses where a robot can be:

- ground truth is the generator's label of the vertex under the base (what
  the reward tables should use at that pose), not the tile's type: the level
  platform in the middle of a stairs tile is `flat`;
- slope, rough, stairs and flat: base anywhere on the tile whose label is the
  class, yaw uniform; `flat` draws its poses from tiles of every type (the
  flat type, platforms, spawn areas, the trench and bridge hubs), so flat
  ground next to other terrain is in the set;
- trench and bridge: base on the corridor floor / bridge deck between the
  inner and outer radius, at most a quarter of the width off the corridor
  axis (SOLO12 is 0.3 m wide; its base cannot come closer to a wall), yaw
  along the corridor either way +- 20 deg (training quantises headings to
  45 deg, the corridors' spacing);
- poses within BOUNDARY_MARGIN_M (0.25 m, about where SOLO12's feet are) of a
  vertex of another class are not drawn: while the robot straddles two
  classes, which one it is "on" is a convention, not something a classifier
  can be scored on (so transitions are outside these figures);
- difficulty uniform in DIFFICULTY_RANGE: at difficulty 0 the smooth slope
  has zero slope, level ground the generator still labels `slope`.

Noise: `add_height_noise` adds uniform noise in [-noise_m, noise_m] to every
height, as legged_gym does to the height observation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from solo12_description.constants import HEIGHT_MAP_SIZE

from solo12_terrain_classifier import terrain
from solo12_terrain_classifier.classes import CLASS_ID, CLASS_OF_TYPE, TERRAIN_CLASSES, TERRAIN_TYPES
from solo12_terrain_classifier.heightfield import HeightField

TILE_SIZE_M = 8.0
CELL_SIZE_M = 0.05
DIFFICULTY_RANGE = (0.1, 1.0)
POSES_PER_TILE = 8
BOUNDARY_MARGIN_M = 0.25
CORRIDOR_YAW_JITTER_RAD = np.deg2rad(20.0)
CORRIDOR_LATERAL_FRACTION = 0.25  # max |offset from the corridor axis| / corridor width
# Keep the base this far inside the tile edge, where the generator's terrain ends.
TILE_EDGE_MARGIN_M = 0.5
# legged_gym's height noise: noise_scales.height_measurements * noise_level = 0.1 m (its noise
# vector multiplies the physical noise by the observation scale, so it is 0.1 m in metres).
TABLE_III_HEIGHT_NOISE_M = 0.1

_RADIAL_CLASSES = (CLASS_ID["trench"], CLASS_ID["bridge"])


def types_of_class(class_id: int) -> tuple[str, ...]:
    """Terrain types whose tiles hold vertices of this class."""
    if class_id == CLASS_ID["flat"]:
        return TERRAIN_TYPES  # every tile has level ground
    return tuple(t for t in TERRAIN_TYPES if CLASS_ID[CLASS_OF_TYPE[t]] == class_id)


def tile_field(heights_m: np.ndarray, labels: np.ndarray, cell_size_m: float = CELL_SIZE_M) -> HeightField:
    """A generated tile as a HeightField centred on the origin (vertex [n//2, n//2] at (0, 0))."""
    n = heights_m.shape[0]
    origin = -(n // 2) * cell_size_m
    return HeightField(heights_m, cell_size_m, (origin, origin), labels)


def clear_label_mask(labels: np.ndarray, class_id: int, margin_m: float, cell_size_m: float) -> np.ndarray:
    """(n, n) bool: the vertex and every vertex within margin_m of it have this class.

    A binary erosion of the class mask by a disc, done with shifts; vertices near
    the tile edge count the edge as continuing (as the height field clamps).
    """
    mask = labels == class_id
    r = int(np.floor(margin_m / cell_size_m + 1e-9))
    padded = np.pad(mask, r, mode="edge")
    clear = mask.copy()
    n_x, n_y = mask.shape
    for dx in range(-r, r + 1):
        for dy in range(-r, r + 1):
            if dx * dx + dy * dy <= r * r:
                clear &= padded[r + dx : r + dx + n_x, r + dy : r + dy + n_y]
    return clear


def _nearest_vertex_true(field: HeightField, mask: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """mask[] at the vertex nearest each point (clamped to the grid)."""
    fx, fy = field.world_to_index(xy[:, 0], xy[:, 1])
    ix = np.clip(np.rint(fx), 0, mask.shape[0] - 1).astype(np.intp)
    iy = np.clip(np.rint(fy), 0, mask.shape[1] - 1).astype(np.intp)
    return mask[ix, iy]


def _corridor_poses(
    type_name: str, difficulty: float, n: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """(n, 2) base positions on trench floors / bridge decks and (n,) yaws along the corridor."""
    p = terrain.tile_parameters(difficulty)
    width_m = p.trench_width_m if type_name == "trench" else p.bridge_width_m
    axis = rng.integers(0, terrain.RADIAL_CORRIDORS, size=n) * (2.0 * np.pi / terrain.RADIAL_CORRIDORS)
    radius = rng.uniform(terrain.RADIAL_INNER_M, terrain.RADIAL_OUTER_M, size=n)
    lateral = rng.uniform(-1.0, 1.0, size=n) * CORRIDOR_LATERAL_FRACTION * width_m
    along = np.stack([np.cos(axis), np.sin(axis)], axis=1)
    across = np.stack([-np.sin(axis), np.cos(axis)], axis=1)
    xy = radius[:, None] * along + lateral[:, None] * across
    yaw = axis + np.pi * rng.integers(0, 2, size=n) + rng.uniform(-1.0, 1.0, size=n) * CORRIDOR_YAW_JITTER_RAD
    return xy, yaw


def _area_poses(
    field: HeightField, clear: np.ndarray, n: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Up to n positions where `clear` holds, uniform yaw."""
    half = TILE_SIZE_M / 2 - TILE_EDGE_MARGIN_M
    candidates = rng.uniform(-half, half, size=(16 * n, 2))
    keep = candidates[_nearest_vertex_true(field, clear, candidates)][:n]
    return keep, rng.uniform(-np.pi, np.pi, size=len(keep))


@dataclass(frozen=True)
class LabelledMaps:
    """Height maps with their ground truth and where they came from."""

    maps_m: np.ndarray  # (N, 693) float32 absolute heights
    labels: np.ndarray  # (N,) int64 class ids
    type_ids: np.ndarray  # (N,) int64 index into TERRAIN_TYPES of the tile the map was drawn on
    difficulties: np.ndarray  # (N,) float64


def draw_class_maps(class_id: int, n_maps: int, rng: np.random.Generator) -> LabelledMaps:
    """n_maps clean height maps whose base vertex has the class."""
    from solo12_terrain_classifier.heightmap import sample_height_map

    if not 0 <= class_id < len(TERRAIN_CLASSES):
        raise ValueError(f"class id {class_id} outside 0..{len(TERRAIN_CLASSES) - 1}")
    types = types_of_class(class_id)
    out = np.empty((n_maps, HEIGHT_MAP_SIZE), dtype=np.float32)
    type_ids = np.empty(n_maps, dtype=np.int64)
    difficulties = np.empty(n_maps, dtype=np.float64)
    filled = 0
    while filled < n_maps:
        type_name = types[rng.integers(len(types))]
        difficulty = rng.uniform(*DIFFICULTY_RANGE)
        heights, labels = terrain.make_tile(type_name, difficulty, rng, TILE_SIZE_M, CELL_SIZE_M)
        field = tile_field(heights, labels)
        clear = clear_label_mask(labels, class_id, BOUNDARY_MARGIN_M, CELL_SIZE_M)
        want = min(POSES_PER_TILE, n_maps - filled)
        if class_id in _RADIAL_CLASSES:
            xy, yaw = _corridor_poses(type_name, difficulty, want, rng)
            keep = _nearest_vertex_true(field, clear, xy)
            xy, yaw = xy[keep], yaw[keep]
        else:
            xy, yaw = _area_poses(field, clear, want, rng)
        if len(xy) == 0:
            continue
        block = slice(filled, filled + len(xy))
        out[block] = sample_height_map(field, xy, yaw)
        type_ids[block] = TERRAIN_TYPES.index(type_name)
        difficulties[block] = difficulty
        filled += len(xy)
    return LabelledMaps(out, np.full(n_maps, class_id, dtype=np.int64), type_ids, difficulties)


def draw_dataset(maps_per_class: int, seed: int) -> LabelledMaps:
    """Clean maps, maps_per_class of every class in class order, seeded (one stream per class)."""
    streams = np.random.SeedSequence(seed).spawn(len(TERRAIN_CLASSES))
    parts = [draw_class_maps(c, maps_per_class, np.random.default_rng(s)) for c, s in enumerate(streams)]
    return LabelledMaps(
        *(np.concatenate([getattr(p, f) for p in parts]) for f in LabelledMaps.__dataclass_fields__)
    )


def add_height_noise(maps_m: np.ndarray, noise_m: float, rng: np.random.Generator) -> np.ndarray:
    """The maps plus uniform noise in [-noise_m, noise_m] per height (a new array)."""
    if noise_m < 0.0:
        raise ValueError(f"noise_m must be >= 0, got {noise_m}")
    noise = rng.uniform(-noise_m, noise_m, size=maps_m.shape).astype(maps_m.dtype)
    return maps_m + noise
