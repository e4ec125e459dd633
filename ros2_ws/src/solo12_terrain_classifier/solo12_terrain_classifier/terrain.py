"""The training terrain matrix: 10 rows of rising difficulty x 20 columns of terrain types.

Layout and scaling follow the paper's code (sandorfelber/legged_gym,
legged_gym/utils/terrain.py, derived from isaacgym terrain_utils): 8 m square
tiles on a 0.05 m grid, row i has difficulty i / rows, column j gets the type
whose cumulative proportion first exceeds j / cols + 0.001, and every tile
keeps level ground at its centre where robots spawn.

Heights are scaled down for SOLO12 (legs ~0.16 + 0.16 m, standing base height
0.215 m) the way the paper's fork does it (steps_height_scale = 0.5):
- stairs: step height 0.5 * (0.05 + 0.18 d): 0.025 m on row 0, 0.106 m on
  row 9 (half the standing base height: near impossible for SOLO12);
- discrete obstacles: 0.5 * (0.05 + 0.2 d): 0.025 m to 0.115 m, 120 rectangles of
  0.1-0.6 m per tile: from a brick the size of a foot placement to 1.5 SOLO12 body lengths
  (upstream's 20 of 1-2 m are sized for ANYmal), half of them raised: ~0.9 raised boxes per
  m^2, near the Table IV course's 1.5 per m^2 of 0.1-0.4 m (60 of 0.1-1.0 m gave 0.5). With 60
  rectangles of 0.4-1.0 m the adaptive policy never stepped onto the course's boxes (0 of 10
  at 1950 iterations); 0.1-1.0 m did not teach it either (0 of 10 at 2750);
- slopes: 0.75 d rise per run, as the paper's code (an angle, so not scaled): 0 to 0.675 on
  row 9 (34 degrees); the Table IV incline (0.15) is row 2;
- rough slope noise: +-(0.01 + 0.04 d) m on a 0.2 m grid (upstream +-0.05 m
  on every row would already be rough gravel for SOLO12 on row 0);
- stepping stones: size 1.5 (1.05 - d) m, gaps 0.4 (0.05 + 0.35 d) m, 1 m pits;
- radial trench: 0.8 m walls, 8 corridors from r 1.28 m to 3.68 m, floor 0.60 m
  wide on row 0 narrowing linearly to 0.30 m on row 9; radial bridge: same
  layout, off-path ground 2 m lower, top 0.80 m to 0.40 m. The paper's code
  eases 0.36 -> 0.32 m (bridge 0.48 -> 0.41 m), which the 5 cm grid rounds to
  one width, narrower than the standing stance (feet 0.46 m apart) on every
  row: no easy level to learn from. The narrowest floor, 0.30 m, is the paper
  code's effective trench floor; the robot's thighs are 0.27 m apart with the
  hips fully inward (`make measure-widths`), so narrower cannot be entered.

Vertical faces (stair risers, trench walls, bridge edges, the sides of raised
obstacles) are boxes standing in the heightfield (solids.py; `build_tile` returns them with a physics
heightfield they agree with): on a vertex grid a 5 cm riser is a 45-degree
ramp, and a corridor's width changes in whole cells. The field in `make_tile`
and `TerrainMatrix.field` stays what the height-map sampler and classifier read.

Each vertex is labelled with the class of the feature there (classes.py):
level platforms, the trench/bridge hub and outer ring, and the spawn area are
`flat`; the rest of a tile carries its type's class.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from solo12_terrain_classifier.classes import CLASS_ID, CLASS_OF_TYPE, TERRAIN_TYPES, TYPE_PROPORTIONS
from solo12_terrain_classifier.heightfield import HeightField, bilinear, flat_field
from solo12_terrain_classifier.solids import Box

__all__ = [
    "TerrainMatrix",
    "Tile",
    "TileParameters",
    "build_tile",
    "column_types",
    "flat_field",
    "generate_terrain_matrix",
    "make_tile",
    "tile_parameters",
]

STEPS_HEIGHT_SCALE = 0.5  # paper fork's scale of upstream step/obstacle heights for SOLO12
STEP_WIDTH_M = 0.30
PLATFORM_SIZE_M = 3.0  # level centre of slope, stair and obstacle tiles (upstream)
STONES_PLATFORM_SIZE_M = 4.0
SPAWN_SIZE_M = 1.0  # 1 x 1 m spawn area at each tile centre (paper)
ROUGH_GRID_M = 0.2
ROUGH_STEP_M = 0.005
OBSTACLE_COUNT = 120  # see the module docstring
OBSTACLE_SIZE_RANGE_M = (0.1, 0.6)
STONE_PIT_DEPTH_M = 1.0
RADIAL_INNER_M = 1.28  # 0.16 x 8 m tile
RADIAL_OUTER_M = 3.68  # 0.46 x 8 m tile
RADIAL_CORRIDORS = 8
TRENCH_WALL_HEIGHT_M = 0.8
TRENCH_WIDTH_M = (0.60, 0.30)  # floor on the easiest and the hardest row
BRIDGE_DROP_M = 2.0
BRIDGE_WIDTH_M = (0.80, 0.40)  # top on the easiest and the hardest row
HARDEST_DIFFICULTY = 0.9  # row 9 of 10 (difficulty = row / rows)
SLOPE_PER_DIFFICULTY = 0.75  # rise per run at difficulty 1 (paper's code)
DEFAULT_BORDER_M = 4.0
# Boxes (see the module docstring). The physics field of a trench keeps its corridor this much
# wider than the floor (a bridge's deck this much narrower) each side, so that the field's one-cell
# ramp at the edge lies inside the wall liners (under the deck boxes).
PHYSICS_MARGIN_CELLS = 1.5
WALL_LINER_THICKNESS_M = 0.2  # > margin + one diagonal cell: covers the field's ramp
STAIR_BOX_HALF_HEIGHT_M = 0.5  # taller than any stair pyramid: the box bottom is under the field
WALL_LINER_HALF_HEIGHT_M = 0.45  # 0.8 m wall top, bottom 0.1 m under the floor
DECK_HALF_HEIGHT_M = 1.05  # deck top at 0, bottom under the 2 m drop
DECK_END_OVERLAP_M = 0.1  # decks reach this far onto the level hub and outer ring
OBSTACLE_BOX_EMBED_M = 0.05  # obstacle boxes reach this far into the ground under them
# Types whose tiles all have the same boxes (number, sizes, yaws), only placed differently per row:
# one movable set serves every tile (training/terrain_kits.py). A discrete-obstacle tile's boxes
# are its own random rectangles.
ROW_INVARIANT_BOX_TYPES = ("stairs_up", "stairs_down", "trench", "bridge")


@dataclass(frozen=True)
class TileParameters:
    """How each terrain type scales with difficulty d in [0, 1]."""

    difficulty: float
    slope: float  # rise per run
    rough_amplitude_m: float
    step_height_m: float
    obstacle_height_m: float
    stone_size_m: float
    stone_gap_m: float
    trench_width_m: float
    bridge_width_m: float


def tile_parameters(difficulty: float) -> TileParameters:
    d = float(difficulty)
    if not 0.0 <= d <= 1.0:
        raise ValueError(f"difficulty must lie in [0, 1], got {difficulty}")
    narrowing = min(d / HARDEST_DIFFICULTY, 1.0)
    return TileParameters(
        difficulty=d,
        slope=SLOPE_PER_DIFFICULTY * d,
        rough_amplitude_m=0.01 + 0.04 * d,
        step_height_m=STEPS_HEIGHT_SCALE * (0.05 + 0.18 * d),
        obstacle_height_m=STEPS_HEIGHT_SCALE * (0.05 + 0.2 * d),
        stone_size_m=1.5 * (1.05 - d),
        stone_gap_m=0.4 * (0.05 + 0.35 * d),
        trench_width_m=TRENCH_WIDTH_M[0] + (TRENCH_WIDTH_M[1] - TRENCH_WIDTH_M[0]) * narrowing,
        bridge_width_m=BRIDGE_WIDTH_M[0] + (BRIDGE_WIDTH_M[1] - BRIDGE_WIDTH_M[0]) * narrowing,
    )


# --- single tiles ------------------------------------------------------------------------------


def _tile_grid(tile_size_m: float, cell_size_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Local vertex coordinates (m), centre vertex at (0, 0), shape (n, n)."""
    n = int(round(tile_size_m / cell_size_m))
    if n < 8 or abs(n * cell_size_m - tile_size_m) > 1e-6:
        raise ValueError(f"tile_size_m {tile_size_m} must be a multiple (>= 8) of cell_size_m {cell_size_m}")
    coords = (np.arange(n) - n // 2) * cell_size_m
    return np.meshgrid(coords, coords, indexing="ij")


def _square_radius(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.maximum(np.abs(x), np.abs(y))


def _pyramid_slope(x: np.ndarray, y: np.ndarray, slope: float, half_m: float) -> np.ndarray:
    """Square pyramid rising from 0 at the tile edge, level on the central platform."""
    climb_m = np.minimum(half_m - _square_radius(x, y), half_m - PLATFORM_SIZE_M / 2)
    return slope * np.maximum(climb_m, 0.0)


def _pyramid_stairs(x: np.ndarray, y: np.ndarray, step_m: float, half_m: float) -> np.ndarray:
    """Concentric square steps, STEP_WIDTH_M deep, from 0 at the edge to the platform."""
    steps = np.floor((half_m - _square_radius(x, y) + 1e-9) / STEP_WIDTH_M)
    top = np.floor((half_m - PLATFORM_SIZE_M / 2 + 1e-9) / STEP_WIDTH_M)
    return step_m * np.clip(steps, 0.0, top)


def _rough_noise(n: int, amplitude_m: float, cell_size_m: float, rng: np.random.Generator) -> np.ndarray:
    """Uniform noise on a coarse ROUGH_GRID_M grid in ROUGH_STEP_M steps, bilinearly refined."""
    per = max(1, int(round(ROUGH_GRID_M / cell_size_m)))
    coarse_n = n // per + 2
    levels = np.arange(-amplitude_m, amplitude_m + 1e-9, ROUGH_STEP_M)
    coarse = rng.choice(levels, size=(coarse_n, coarse_n))
    fine = np.arange(n) / per
    fx, fy = np.meshgrid(fine, fine, indexing="ij")
    return bilinear(coarse, fx, fy)


def _discrete_obstacles(n: int, height_m: float, cell_size_m: float, rng: np.random.Generator) -> np.ndarray:
    heights = np.zeros((n, n))
    lo, hi = (max(1, int(round(s / cell_size_m))) for s in OBSTACLE_SIZE_RANGE_M)
    sizes = rng.integers(lo, hi + 1, size=(OBSTACLE_COUNT, 2))
    starts = rng.integers(0, n, size=(OBSTACLE_COUNT, 2))
    levels = rng.choice(np.array([-1.0, -0.5, 0.5, 1.0]) * height_m, size=OBSTACLE_COUNT)
    for (sx, sy), (wx, wy), level in zip(starts, sizes, levels, strict=True):
        heights[sx : sx + wx, sy : sy + wy] = level  # later rectangles overwrite, as upstream
    return heights


def _raised_boxes(heights: np.ndarray, x: np.ndarray, y: np.ndarray, cell_m: float) -> list[Box]:
    """The raised obstacles of a tile (heights > 0) as boxes: per height level, maximal runs of
    vertices along y, merged over consecutive x rows into rectangles; each box reaches half a
    cell past its outermost vertices, so its faces stand halfway to the neighbouring vertex."""
    boxes = []
    for level in np.unique(heights[heights > 0.0]):
        mask = heights == level
        open_runs: dict[tuple[int, int], int] = {}  # (y start, y stop) -> first x row
        for ix in range(mask.shape[0] + 1):
            row = mask[ix] if ix < mask.shape[0] else np.zeros(mask.shape[1], dtype=bool)
            edges = np.flatnonzero(np.diff(np.r_[0, row.astype(np.int8), 0]))
            runs = set(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))
            for run in [r for r in open_runs if r not in runs]:  # rectangles that end here
                x0, x1 = x[open_runs.pop(run), 0], x[ix - 1, 0]
                y0, y1 = y[0, run[0]], y[0, run[1] - 1]
                hx, hy = (x1 - x0 + cell_m) / 2, (y1 - y0 + cell_m) / 2
                hz = (level + OBSTACLE_BOX_EMBED_M) / 2
                boxes.append(Box(((x0 + x1) / 2, (y0 + y1) / 2, level - hz), (hx, hy, hz)))
            for run in runs:
                open_runs.setdefault(run, ix)
    return boxes


def _stepping_stones(
    x: np.ndarray, y: np.ndarray, size_m: float, gap_m: float, cell_size_m: float, rng: np.random.Generator
) -> np.ndarray:
    """Square stones of side size_m at height 0, gap_m apart, over 1 m pits; rows shifted at random."""
    n = x.shape[0]
    stone = max(1, int(round(size_m / cell_size_m)))
    gap = int(round(gap_m / cell_size_m))
    if gap == 0:
        return np.zeros((n, n))
    pitch = stone + gap
    ix, iy = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    row_shift = rng.integers(0, pitch, size=n // pitch + 1)
    on_stone = ((ix % pitch) < stone) & (((iy + row_shift[ix // pitch]) % pitch) < stone)
    return np.where(on_stone, 0.0, -STONE_PIT_DEPTH_M)


def _corridor_lateral_m(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(radius, distance to the nearest of the 8 radial corridor axes), both in m."""
    radius = np.hypot(x, y)
    angle = np.arctan2(y, x)
    spacing = 2.0 * np.pi / RADIAL_CORRIDORS
    off_axis = angle - np.round(angle / spacing) * spacing  # angle to the nearest corridor axis
    return radius, radius * np.abs(np.sin(off_axis))


def _radial_corridors(x: np.ndarray, y: np.ndarray, width_m: float) -> tuple[np.ndarray, np.ndarray]:
    """(annulus, corridor) masks: 8 radial corridors of full width width_m between the radii."""
    radius, lateral_m = _corridor_lateral_m(x, y)
    annulus = (radius > RADIAL_INNER_M) & (radius <= RADIAL_OUTER_M)
    return annulus, annulus & (lateral_m < width_m / 2)


# --- vertical faces as boxes (tile-local: centre vertex at x = y = 0, z as the tile's heights) ---


def _pyramid_boxes(step_m: float, half_m: float, cell_m: float) -> list[Box]:
    """Nested squares, one per tread above the edge: tread k (k steps up) spans r <= half - k w.

    Each square reaches one cell past its tread's last vertex, over the field's ramp down to the
    tread below, so the riser stands at that lower vertex.
    """
    top = int(np.floor((half_m - PLATFORM_SIZE_M / 2 + 1e-9) / STEP_WIDTH_M))
    boxes = []
    for k in range(1, top + 1):
        side = half_m - k * STEP_WIDTH_M + cell_m
        z_top = k * step_m
        hz = STAIR_BOX_HALF_HEIGHT_M
        boxes.append(Box((0.0, 0.0, z_top - hz), (side, side, hz)))
    return boxes


def _pit_boxes(step_m: float, half_m: float, cell_m: float) -> list[Box]:
    """Square rings, 4 boxes each, one per tread above the pit floor: tread k (k steps down from
    the edge) spans half - (k + 1) w < r <= half - k w, reached one cell inward over the ramp."""
    top = int(np.floor((half_m - PLATFORM_SIZE_M / 2 + 1e-9) / STEP_WIDTH_M))
    hz = STAIR_BOX_HALF_HEIGHT_M
    boxes = []
    for k in range(top):
        inner = half_m - (k + 1) * STEP_WIDTH_M
        outer = min(half_m - k * STEP_WIDTH_M + cell_m, half_m - cell_m / 2)
        z = -k * step_m - hz
        mid, thick = (inner + outer) / 2, (outer - inner) / 2
        boxes += [
            Box((mid, 0.0, z), (thick, outer, hz)),
            Box((-mid, 0.0, z), (thick, outer, hz)),
            Box((0.0, mid, z), (inner, thick, hz)),
            Box((0.0, -mid, z), (inner, thick, hz)),
        ]
    return boxes


def _corridor_boxes(width_m: float, trench: bool, cell_m: float) -> list[Box]:
    """Per radial corridor two boxes along it: wall liners whose inner faces stand at +-width / 2
    (trench), or two half decks whose outer faces do (bridge); their union is the deck."""
    boxes = []
    for i in range(RADIAL_CORRIDORS):
        yaw = i * 2.0 * np.pi / RADIAL_CORRIDORS
        c, s = np.cos(yaw), np.sin(yaw)
        for side in (1.0, -1.0):
            if trench:
                start, end = RADIAL_INNER_M - cell_m, RADIAL_OUTER_M
                lateral = side * (width_m / 2 + WALL_LINER_THICKNESS_M / 2)
                half_width = WALL_LINER_THICKNESS_M / 2
                hz, z_top = WALL_LINER_HALF_HEIGHT_M, TRENCH_WALL_HEIGHT_M
            else:
                start, end = RADIAL_INNER_M - DECK_END_OVERLAP_M, RADIAL_OUTER_M + DECK_END_OVERLAP_M
                half_width = BRIDGE_WIDTH_M[0] / 4  # two halves span the widest deck
                lateral = side * (width_m / 2 - half_width)
                hz, z_top = DECK_HALF_HEIGHT_M, 0.0
            along = (start + end) / 2
            centre = (along * c - lateral * s, along * s + lateral * c, z_top - hz)
            boxes.append(Box(centre, ((end - start) / 2, half_width, hz), yaw))
    return boxes


@dataclass(frozen=True)
class Tile:
    """One generated tile: what sensors read (heights, labels) and what the physics engines load.

    physics_heights_m and boxes together make the surface max(field, boxes), equal to heights_m
    at every vertex more than one cell (diagonally sqrt(2) cells) from a vertical face of a box.
    Boxes are tile-local (centre vertex at x = y = 0). For ROW_INVARIANT_BOX_TYPES every tile has
    the same boxes in the same order, with the same sizes and yaws; only their centres change
    with the difficulty (so one set of movable boxes serves every row, training/terrain_kits.py).
    Discrete-obstacle tiles have their raised rectangles as boxes, each tile its own.
    """

    heights_m: np.ndarray  # (n, n) float32
    labels: np.ndarray  # (n, n) uint8
    physics_heights_m: np.ndarray  # (n, n) float32
    boxes: tuple[Box, ...]


def build_tile(
    type_name: str,
    difficulty: float,
    rng: np.random.Generator,
    tile_size_m: float = 8.0,
    cell_size_m: float = 0.05,
    *,
    inverted: bool = False,
) -> Tile:
    """One tile, vertex [n//2, n//2] at the centre. inverted turns a smooth slope into a pit."""
    if type_name not in TERRAIN_TYPES:
        raise ValueError(f"unknown terrain type {type_name!r}; expected one of {TERRAIN_TYPES}")
    p = tile_parameters(difficulty)
    x, y = _tile_grid(tile_size_m, cell_size_m)
    n = x.shape[0]
    half_m = n // 2 * cell_size_m
    own_class = CLASS_ID[CLASS_OF_TYPE[type_name]]
    platform = _square_radius(x, y) <= PLATFORM_SIZE_M / 2
    level_ground = platform
    physics = None  # same as the heights unless set
    boxes: list[Box] = []

    if type_name == "flat":
        heights = np.zeros((n, n))
    elif type_name == "smooth_slope":
        heights = _pyramid_slope(x, y, -p.slope if inverted else p.slope, half_m)
    elif type_name == "rough_slope":
        heights = _pyramid_slope(x, y, p.slope, half_m) + _rough_noise(
            n, p.rough_amplitude_m, cell_size_m, rng
        )
        level_ground = np.zeros_like(platform)  # noise covers the platform too
    elif type_name == "stairs_up":
        heights = _pyramid_stairs(x, y, -p.step_height_m, half_m)  # a pit: climb out of it
        boxes = _pit_boxes(p.step_height_m, half_m, cell_size_m)
    elif type_name == "stairs_down":
        heights = _pyramid_stairs(x, y, p.step_height_m, half_m)
        boxes = _pyramid_boxes(p.step_height_m, half_m, cell_size_m)
    elif type_name == "discrete_obstacles":
        heights = np.where(platform, 0.0, _discrete_obstacles(n, p.obstacle_height_m, cell_size_m, rng))
        # Raised obstacles are boxes on the level ground; the holes stay in the field.
        boxes = _raised_boxes(heights, x, y, cell_size_m)
        physics = np.minimum(heights, 0.0)
    elif type_name == "stepping_stones":
        level_ground = _square_radius(x, y) <= STONES_PLATFORM_SIZE_M / 2
        stones = _stepping_stones(x, y, p.stone_size_m, p.stone_gap_m, cell_size_m, rng)
        heights = np.where(level_ground, 0.0, stones)
    else:  # trench or bridge
        trench = type_name == "trench"
        width = p.trench_width_m if trench else p.bridge_width_m
        annulus, corridor = _radial_corridors(x, y, width)
        off_path = TRENCH_WALL_HEIGHT_M if trench else -BRIDGE_DROP_M
        heights = np.where(annulus & ~corridor, off_path, 0.0)
        margin = PHYSICS_MARGIN_CELLS * cell_size_m
        _, physics_corridor = _radial_corridors(x, y, width + (2 if trench else -2) * margin)
        physics = np.where(annulus & ~physics_corridor, off_path, 0.0)
        boxes = _corridor_boxes(width, trench, cell_size_m)
        level_ground = ~annulus

    # Spawn area: level at the height of the tile centre.
    spawn = _square_radius(x, y) <= SPAWN_SIZE_M / 2
    centre_height = heights[n // 2, n // 2]
    heights = np.where(spawn, centre_height, heights)
    physics = heights if physics is None else np.where(spawn, centre_height, physics)
    labels = np.where(level_ground | spawn, CLASS_ID["flat"], own_class).astype(np.uint8)
    return Tile(heights.astype(np.float32), labels, physics.astype(np.float32), tuple(boxes))


def make_tile(
    type_name: str,
    difficulty: float,
    rng: np.random.Generator,
    tile_size_m: float = 8.0,
    cell_size_m: float = 0.05,
    *,
    inverted: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """One tile as the sensors see it: (heights_m float32 (n, n), labels uint8 (n, n)) (build_tile)."""
    tile = build_tile(type_name, difficulty, rng, tile_size_m, cell_size_m, inverted=inverted)
    return tile.heights_m, tile.labels


# --- the matrix --------------------------------------------------------------------------------


def column_types(cols: int = 20) -> tuple[str, ...]:
    """Terrain type of each column: choice = j / cols + 0.001 against cumulative proportions (upstream)."""
    names = list(TYPE_PROPORTIONS)
    cumulative = np.cumsum([TYPE_PROPORTIONS[name] for name in names])
    choices = np.arange(cols) / cols + 0.001
    picks = np.minimum(np.searchsorted(cumulative, choices, side="right"), len(names) - 1)
    return tuple(names[k] for k in picks)


@dataclass(frozen=True)
class TerrainMatrix:
    """The generated matrix: one HeightField plus what the curriculum needs per tile.

    `field` is what the height-map sampler and the classifier read; `physics_field` and
    `tile_boxes` are what the physics engine loads (see Tile).
    """

    field: HeightField
    tile_types: np.ndarray  # (rows, cols) str
    difficulties: np.ndarray  # (rows,)
    tile_size_m: float
    seed: int
    physics_field: HeightField
    tile_boxes: tuple[tuple[tuple[Box, ...], ...], ...]  # [row][col], world coordinates

    @property
    def rows(self) -> int:
        return self.tile_types.shape[0]

    @property
    def cols(self) -> int:
        return self.tile_types.shape[1]

    @property
    def tile_centers_xy(self) -> np.ndarray:
        """(rows, cols, 2) world x, y of every tile centre (m); tile (0, 0) spans [0, 8) x [0, 8)."""
        cx = (np.arange(self.rows) + 0.5) * self.tile_size_m
        cy = (np.arange(self.cols) + 0.5) * self.tile_size_m
        return np.stack(np.meshgrid(cx, cy, indexing="ij"), axis=-1)

    def tile_origin_xy(self, row: int, col: int) -> tuple[float, float]:
        """World x, y (m) of the centre of tile (row, col)."""
        if not (0 <= row < self.rows and 0 <= col < self.cols):
            raise IndexError(f"tile ({row}, {col}) outside the {self.rows} x {self.cols} matrix")
        return ((row + 0.5) * self.tile_size_m, (col + 0.5) * self.tile_size_m)

    def spawn_xy(self, row: int, col: int, rng: np.random.Generator, n: int = 1) -> np.ndarray:
        """(n, 2) points drawn uniformly in the 1 x 1 m level spawn area of a tile."""
        cx, cy = self.tile_origin_xy(row, col)
        return np.array([cx, cy]) + rng.uniform(-SPAWN_SIZE_M / 2, SPAWN_SIZE_M / 2, size=(n, 2))


def generate_terrain_matrix(
    rows: int = 10,
    cols: int = 20,
    tile_size_m: float = 8.0,
    cell_size_m: float = 0.05,
    seed: int = 0,
    difficulty_rows: np.ndarray | list[float] | None = None,
    border_size_m: float = DEFAULT_BORDER_M,
) -> TerrainMatrix:
    """Build the matrix: rows along world x, columns along y, a level border around it.

    difficulty_rows overrides the difficulty of each row (default i / rows).
    Every tile draws from its own child of SeedSequence(seed), so a tile does
    not change when another tile's type or size does.
    """
    if rows < 1 or cols < 1:
        raise ValueError(f"rows and cols must be >= 1, got {rows} x {cols}")
    if difficulty_rows is None:
        difficulties = np.arange(rows) / rows
    else:
        difficulties = np.asarray(difficulty_rows, dtype=np.float64)
        if difficulties.shape != (rows,):
            raise ValueError(f"difficulty_rows must have {rows} entries, got shape {difficulties.shape}")
    n = int(round(tile_size_m / cell_size_m))
    border = int(round(border_size_m / cell_size_m))
    heights = np.zeros((rows * n + 2 * border, cols * n + 2 * border), dtype=np.float32)
    physics = np.zeros_like(heights)
    labels = np.full(heights.shape, CLASS_ID["flat"], dtype=np.uint8)
    boxes = [[() for _ in range(cols)] for _ in range(rows)]
    types = column_types(cols)
    first_smooth = types.index("smooth_slope") if "smooth_slope" in types else -1
    smooth_count = types.count("smooth_slope")
    tile_seeds = np.random.SeedSequence(seed).spawn(rows * cols)
    for col, type_name in enumerate(types):
        # Upstream makes the first half of the smooth-slope columns pits (choice < p0 / 2).
        inverted = type_name == "smooth_slope" and col - first_smooth < smooth_count / 2
        for row in range(rows):
            rng = np.random.default_rng(tile_seeds[row * cols + col])
            tile = build_tile(type_name, difficulties[row], rng, tile_size_m, cell_size_m, inverted=inverted)
            x0, y0 = border + row * n, border + col * n
            heights[x0 : x0 + n, y0 : y0 + n] = tile.heights_m
            physics[x0 : x0 + n, y0 : y0 + n] = tile.physics_heights_m
            labels[x0 : x0 + n, y0 : y0 + n] = tile.labels
            cx, cy = (row + 0.5) * tile_size_m, (col + 0.5) * tile_size_m  # the tile's centre vertex
            boxes[row][col] = tuple(box.shifted(cx, cy) for box in tile.boxes)
    origin = (-border * cell_size_m, -border * cell_size_m)
    field = HeightField(heights, cell_size_m, origin, labels)
    physics_field = HeightField(physics, cell_size_m, origin, labels)
    tile_types = np.array([list(types)] * rows)
    return TerrainMatrix(
        field,
        tile_types,
        difficulties,
        float(tile_size_m),
        int(seed),
        physics_field=physics_field,
        tile_boxes=tuple(tuple(r) for r in boxes),
    )
