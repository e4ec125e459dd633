"""Terrain of the env (flat plane or the shared 10 x 20 matrix) and the move-up/move-down curriculum.

Curriculum (legged_gym, paper): at each episode end an env moves up a row when it walked more than
half a tile, down when it walked less than half the distance its command asked for in the time the
episode lasted, the full episode for a fall (legged_gym takes the full episode length for every
episode, which sends every env whose first episode the runner shortens at random down a row);
past the top row it gets a random row. Envs
start on rows 0-5 (paper's code) and spawn in the 1 x 1 m area at their tile's centre; on trench
and bridge tiles they spawn at the hub (+-0.05 m, paper's code) facing one of the eight radial
corridors (heading quantised to 45 degrees). The rows and columns of all envs are the
curriculum's state: `state_dict()` goes into every checkpoint so a resumed run goes on where it was.

Envs are spread evenly over the columns (paper), or by a share of the envs per terrain type
(`env_shares`, EnvConfig.terrain_env_shares), evenly over that type's columns. A resumed run whose
saved columns give other shares is rebalanced once (`rebalance()`): surplus envs of a type move to
the types short of theirs, each onto a row drawn from the rows its new type's envs are on, so the
curriculum's progress per type is kept.
"""

import numpy as np
from solo12_description import mujoco_model
from solo12_description.arrays import float_dtype, namespace
from solo12_description.constants import HEIGHT_MAP_SIZE
from solo12_terrain_classifier import terrain as terrain_gen
from solo12_terrain_classifier.classes import CLASS_ID
from solo12_terrain_classifier.classifier import make_classifier
from solo12_terrain_classifier.heightmap import HeightMapSampler
from solo12_terrain_classifier.solids import add_boxes_to_mjspec

from training.terrain_kits import TerrainKits

NARROW_TYPES = ("trench", "bridge")
CLIMB_TYPES = ("stairs_up", "stairs_down", "discrete_obstacles")  # a share is sent forward (commands.py)
MAX_INIT_LEVEL = 5  # paper's code: envs start on rows 0-5
NARROW_SPAWN_HALF_M = 0.05  # paper's code: spawn +-0.05 m around the tile centre (the hub)
TERRAIN_GEOM = "terrain"
# A robot that walks off the heightfield falls without end (no base contact ever ends the
# episode) while its foot-clearance cost grows with the fall: measured, one such env drove the
# mean episode reward of a run to -2e4. Within this margin of the edge the episode is cut as a
# time-out (the robot did nothing wrong). 1 m > the height map's 0.8 m half-length.
OFF_FIELD_MARGIN_M = 1.0


def _zeros_per_row(xy_m: np.ndarray, width: int | None = None, dtype=None) -> np.ndarray:
    """Zeros with one row per point of xy_m (numpy float64, or on the device of a tensor)."""
    xp = namespace(xy_m)
    shape = (xy_m.shape[0],) if width is None else (xy_m.shape[0], width)
    device = None if isinstance(xy_m, np.ndarray) else xy_m.device
    return xp.zeros(shape, dtype=float_dtype(xp, xy_m) if dtype is None else dtype, device=device)


class FlatTerrain:
    """Infinite plane at z = 0 (the model's floor geom): every env spawns at the origin of its own world.
    Its lookups take numpy or device tensors and answer in kind (no host copy)."""

    is_flat = True
    has_plane = True  # build_spec(floor=True)
    rows = 1
    model_families = ("kits",)  # one model (and its friction variants) for every env

    def attach_to_spec(self, spec, family: str = "kits") -> None:
        pass  # build_spec(floor=True) already has the plane

    def attach_union_to_spec(self, spec) -> None:
        """One model for every env: with one model family, that family's."""
        self.attach_to_spec(spec, "kits")

    def families_of(self, cols: np.ndarray) -> np.ndarray:
        return np.zeros(len(cols), dtype=np.int64)

    def off_field(self, xy_m: np.ndarray) -> np.ndarray:
        """Bases past the edge of the ground (none: the plane is infinite)."""
        return _zeros_per_row(xy_m, dtype=namespace(xy_m).bool)

    def height_at(self, xy_m: np.ndarray) -> np.ndarray:
        return _zeros_per_row(xy_m)

    def sample_height_map(self, base_xy_m: np.ndarray, base_quat_wxyz: np.ndarray) -> np.ndarray:
        return _zeros_per_row(base_xy_m, HEIGHT_MAP_SIZE, dtype=namespace(base_xy_m).float32)

    def kit_positions(self, levels: np.ndarray, cols: np.ndarray) -> np.ndarray | None:
        """Mocap positions of the terrain's box kits for envs on these tiles (None: no kits)."""
        return None

    def classify(self, height_maps_m: np.ndarray) -> np.ndarray:
        return _zeros_per_row(height_maps_m, dtype=namespace(height_maps_m).int64) + CLASS_ID["flat"]


class LevelHeightfieldTerrain(FlatTerrain):
    """Level ground at z = 0 as a MuJoCo heightfield (the terrain tasks' contact model) instead of
    the plane: shows what the heightfield contact does to a gait, apart from any terrain shape."""

    has_plane = False
    HALF_SIZE_M = 30.0  # > 20 s at the fastest Table V command from the origin
    CELL_SIZE_M = 0.05  # the terrain matrix's (generate_terrain_matrix default)

    def attach_to_spec(self, spec, family: str = "kits") -> None:
        from solo12_terrain_classifier import engines
        from solo12_terrain_classifier.heightfield import HeightField

        n = int(round(2 * self.HALF_SIZE_M / self.CELL_SIZE_M)) + 1
        zeros = np.zeros((n, n), dtype=np.float32)
        field = HeightField(zeros, self.CELL_SIZE_M, (-self.HALF_SIZE_M,) * 2, zeros.astype(np.uint8))
        engines.add_heightfield_to_mjspec(spec, field, name=TERRAIN_GEOM)
        mujoco_model.use_heightfield_contacts(spec, TERRAIN_GEOM)

    def off_field(self, xy_m: np.ndarray) -> np.ndarray:
        xp = namespace(xy_m)
        return xp.any(xp.abs(xy_m) > self.HALF_SIZE_M - OFF_FIELD_MARGIN_M, axis=1)


class MatrixTerrain:
    """The shared generator's terrain matrix: MuJoCo heightfield and box kits, sampler, classifier.

    Its lookups answer in kind: numpy in, the numpy code (float64 lookups, the shared sampler and
    rule classifier) as on the CPU path and in the ROS nodes; torch tensors in (the env on MuJoCo
    Warp), torch on their device, from device copies of the heightfield, its labels, the sampler's
    coefficient table and the classifier's feature matrix, made once per device. Nothing of a
    lookup crosses to the host.
    """

    is_flat = False
    has_plane = False
    ROWS, COLS = 10, 20  # difficulty levels x terrain columns (paper)

    def __init__(self, seed: int) -> None:
        self.matrix = terrain_gen.generate_terrain_matrix(rows=self.ROWS, cols=self.COLS, seed=seed)
        self.rows, self.cols = self.matrix.rows, self.matrix.cols
        self.field = self.matrix.field
        self.sampler = HeightMapSampler(self.field)
        self.classifier = make_classifier("rule")
        self.kits = TerrainKits(self.matrix.tile_types, self.matrix.tile_boxes)
        self._device_grids: dict = {}  # device -> (heights float32, labels int64) tensors
        # Model families: "kits" for every tile, plus one per type whose boxes are each tile's
        # own (discrete obstacles): its tiles' boxes as static geoms, in the models of its envs only.
        column_types = self.matrix.tile_types[0]
        kit_types = terrain_gen.ROW_INVARIANT_BOX_TYPES
        static = [t for t in dict.fromkeys(column_types) if t not in kit_types and self._has_boxes(t)]
        self.model_families = ("kits", *static)
        self.family_of_column = np.array(
            [self.model_families.index(t) if t in static else 0 for t in column_types], dtype=np.int64
        )

    def _has_boxes(self, type_name: str) -> bool:
        types = self.matrix.tile_types
        return any(self.matrix.tile_boxes[r][c] for r, c in zip(*np.nonzero(types == type_name), strict=True))

    def attach_to_spec(self, spec, family: str = "kits") -> None:
        """Physics heightfield and the box kits; for a static family also its type's boxes."""
        from solo12_terrain_classifier import engines  # imported late: only the rough tasks need it

        engines.add_heightfield_to_mjspec(spec, self.matrix.physics_field, name=TERRAIN_GEOM)
        mujoco_model.use_heightfield_contacts(spec, TERRAIN_GEOM)
        self.kits.add_to_spec(spec)
        if family != "kits":
            self._add_static_boxes(spec, family)

    def attach_union_to_spec(self, spec) -> None:
        """One model for every env (MuJoCo Warp steps all worlds with one structure): the
        heightfield, the kits and the static boxes of every family, each on its own tiles."""
        self.attach_to_spec(spec, "kits")
        for family in self.model_families[1:]:
            self._add_static_boxes(spec, family)

    def _add_static_boxes(self, spec, family: str) -> None:
        tiles = zip(*np.nonzero(self.matrix.tile_types == family), strict=True)
        boxes = [b for r, c in tiles for b in self.matrix.tile_boxes[r][c]]
        names = add_boxes_to_mjspec(spec, boxes, name_prefix=f"{family}_box")
        mujoco_model.use_ground_contacts(spec, names)

    def families_of(self, cols: np.ndarray) -> np.ndarray:
        """Index into model_families of the model family envs on these columns use."""
        return self.family_of_column[np.asarray(cols)]

    def kit_positions(self, levels: np.ndarray, cols: np.ndarray) -> np.ndarray:
        return self.kits.positions_for(levels, cols)

    def height_at(self, xy_m: np.ndarray) -> np.ndarray:
        """Bilinear ground height at points (N, 2): numpy float64 (HeightField.height_at), or for a
        tensor a tensor of its dtype on its device."""
        if isinstance(xy_m, np.ndarray):
            return np.asarray(self.field.height_at(xy_m[:, 0], xy_m[:, 1]), dtype=np.float64)
        return self._height_at_tensor(xy_m)

    def label_at(self, xy_m: np.ndarray) -> np.ndarray:
        """The generator's class id of the ground at each point (nearest vertex), int64."""
        if isinstance(xy_m, np.ndarray):
            return np.asarray(self.field.label_at(xy_m[:, 0], xy_m[:, 1]), dtype=np.int64)
        fx, fy = self._indices_tensor(xy_m)
        nx, ny = self.field.shape
        _, labels = self._grids_on(xy_m)
        # round() is round-half-even, as numpy's rint; the same float64 indices, the same ids.
        return labels[fx.round().clamp(0, nx - 1).long(), fy.round().clamp(0, ny - 1).long()]

    # HeightField's lookups in torch: its float64 index arithmetic and bilinear formula (heightfield
    # .bilinear) on the device, so the heights are numpy's rounded to the tensor's dtype. A second
    # body because HeightField is the ROS side's numpy type (no device state, numpy indexing).
    def _indices_tensor(self, xy_m):
        xy = xy_m.double()
        x0, y0 = self.field.origin_xy_m
        cell = self.field.cell_size_m
        return (xy[:, 0] - x0) / cell, (xy[:, 1] - y0) / cell

    def _height_at_tensor(self, xy_m):
        heights, _ = self._grids_on(xy_m)
        nx, ny = self.field.shape
        fx, fy = self._indices_tensor(xy_m)
        fx, fy = fx.clamp(0.0, nx - 1.0), fy.clamp(0.0, ny - 1.0)
        ix, iy = fx.long().clamp(max=nx - 2), fy.long().clamp(max=ny - 2)
        tx, ty = fx - ix, fy - iy
        h00, h10 = heights[ix, iy], heights[ix + 1, iy]
        h01, h11 = heights[ix, iy + 1], heights[ix + 1, iy + 1]
        low = h00 + (h01 - h00) * ty
        high = h10 + (h11 - h10) * ty
        return (low + (high - low) * tx).to(xy_m.dtype)

    def _grids_on(self, like):
        """The heightfield (float32) and its labels (int64) as tensors on like's device (made once)."""
        grids = self._device_grids.get(like.device)
        if grids is None:
            xp = namespace(like)
            grids = (
                xp.asarray(np.array(self.field.heights_m), dtype=xp.float32, device=like.device),
                xp.asarray(self.field.labels.astype(np.int64), dtype=xp.int64, device=like.device),
            )
            self._device_grids[like.device] = grids
        return grids

    def off_field(self, xy_m: np.ndarray) -> np.ndarray:
        """Bases within OFF_FIELD_MARGIN_M of the heightfield's edge (past it there is no ground)."""
        x0, x1, y0, y1 = self.field.bounds_m
        m = OFF_FIELD_MARGIN_M
        x, y = xy_m[:, 0], xy_m[:, 1]
        return (x < x0 + m) | (x > x1 - m) | (y < y0 + m) | (y > y1 - m)

    def sample_height_map(self, base_xy_m: np.ndarray, base_quat_wxyz: np.ndarray) -> np.ndarray:
        """(N, 693) float32 heights around bases (N, 2) with MuJoCo (w x y z) orientations (N, 4),
        numpy or on the device of the tensors (HeightMapSampler)."""
        return self.sampler.sample_around(base_xy_m, base_quat_wxyz, quat_order="wxyz")

    def classify(self, height_maps_m: np.ndarray) -> np.ndarray:
        """(N,) int64 class ids of height maps (the rule classifier), numpy or on their device."""
        classes = self.classifier.classify(height_maps_m)
        return np.asarray(classes, dtype=np.int64) if isinstance(height_maps_m, np.ndarray) else classes


TERRAIN_KINDS = ("flat", "level_hfield", "matrix")


def make_terrain(kind: str, rng: np.random.Generator) -> FlatTerrain | MatrixTerrain:
    if kind == "flat":
        return FlatTerrain()
    if kind == "level_hfield":
        return LevelHeightfieldTerrain()
    if kind == "matrix":
        return MatrixTerrain(seed=int(rng.integers(0, 2**31 - 1)))
    raise ValueError(f"unknown terrain {kind!r}; expected one of {TERRAIN_KINDS}")


def env_counts_by_type(column_types: np.ndarray, num_envs: int, shares: dict[str, float]) -> dict[str, int]:
    """Envs per terrain type for these shares (largest remainder: the counts add up to num_envs).

    Raises ValueError for a share of a type the matrix has no column of, a type of the matrix
    without a share, a negative share, or shares that do not add up to 1."""
    present = list(dict.fromkeys(str(t) for t in column_types))
    unknown = sorted(set(shares) - set(present))
    missing = sorted(set(present) - set(shares))
    if unknown or missing:
        raise ValueError(
            f"terrain env shares: no column of type {unknown} / no share for type {missing};"
            f" the matrix has {present}"
        )
    values = np.array([float(shares[t]) for t in present])
    if not np.all(np.isfinite(values)) or np.any(values < 0) or abs(values.sum() - 1.0) > 1e-6:
        raise ValueError(f"terrain env shares must be >= 0 and add up to 1, got {dict(shares)}")
    exact = values * num_envs
    counts = np.floor(exact).astype(np.int64)
    short = num_envs - int(counts.sum())
    counts[np.argsort(counts - exact, kind="stable")[:short]] += 1
    return dict(zip(present, counts.tolist(), strict=True))


def assign_columns(column_types: np.ndarray, num_envs: int, shares: dict[str, float] | None) -> np.ndarray:
    """Column of every env: round robin over all columns (shares None, the paper's), else each
    type's count of envs (env_counts_by_type) round robin over that type's columns."""
    if shares is None:
        return np.arange(num_envs) % len(column_types)
    cols = []
    for kind, count in env_counts_by_type(column_types, num_envs, shares).items():
        own = np.flatnonzero(column_types == kind)
        cols.append(own[np.arange(count) % len(own)])
    return np.concatenate(cols).astype(np.int64)


class TerrainCurriculum:
    """Row (difficulty level) and column (terrain type) of every env, spawn points and updates."""

    def __init__(
        self,
        terrain,
        num_envs: int,
        rng: np.random.Generator,
        episode_length_s: float,
        env_shares: dict[str, float] | None = None,
    ) -> None:
        self.terrain = terrain
        self.rng = rng
        self.episode_length_s = episode_length_s
        self.enabled = not terrain.is_flat
        self.spawn_xy_m = np.zeros((num_envs, 2))
        self.env_shares = env_shares
        if self.enabled:
            self.column_types = terrain.matrix.tile_types[0]
            self.levels = rng.integers(0, min(MAX_INIT_LEVEL, terrain.rows - 1) + 1, num_envs)
            self.cols = assign_columns(self.column_types, num_envs, env_shares)
            self.tile_size_m = terrain.matrix.tile_size_m
            self.narrow = np.isin(self.column_types, NARROW_TYPES)  # per column
            self.climb = np.isin(self.column_types, CLIMB_TYPES)
        else:
            self.levels = np.zeros(num_envs, dtype=np.int64)
            self.cols = np.zeros(num_envs, dtype=np.int64)

    def on_narrow_tile(self, env_ids: np.ndarray) -> np.ndarray:
        """True for envs on trench/bridge tiles (they face and are sent along a corridor)."""
        if not self.enabled:
            return np.zeros(len(env_ids), dtype=bool)
        return self.narrow[self.cols[env_ids]]

    def on_climb_tile(self, env_ids: np.ndarray) -> np.ndarray:
        """True for envs on stair and obstacle tiles."""
        if not self.enabled:
            return np.zeros(len(env_ids), dtype=bool)
        return self.climb[self.cols[env_ids]]

    def types_of(self, env_ids: np.ndarray) -> np.ndarray:
        """Terrain type name of each env's tile."""
        return self.column_types[self.cols[env_ids]]

    def tile_centres(self, env_ids: np.ndarray) -> np.ndarray:
        return self.terrain.matrix.tile_centers_xy[self.levels[env_ids], self.cols[env_ids]]

    def spawn(self, env_ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(n, 2) spawn points and (n,) yaws for env_ids."""
        n = len(env_ids)
        yaw = self.rng.uniform(-np.pi, np.pi, n)
        if not self.enabled:
            self.spawn_xy_m[env_ids] = 0.0
            return np.zeros((n, 2)), yaw
        narrow = self.on_narrow_tile(env_ids)
        half = np.where(narrow, NARROW_SPAWN_HALF_M, terrain_gen.SPAWN_SIZE_M / 2)[:, None]
        xy = self.tile_centres(env_ids) + self.rng.uniform(-1.0, 1.0, (n, 2)) * half
        quantum = np.pi / 4
        yaw = np.where(narrow, np.round(yaw / quantum) * quantum, yaw)
        self.spawn_xy_m[env_ids] = xy
        return xy, yaw

    def update(
        self, env_ids: np.ndarray, base_xy_m: np.ndarray, commands: np.ndarray, elapsed_s: np.ndarray
    ) -> float | None:
        """Move finished envs up/down; returns the mean level of all envs (None on flat ground)."""
        if not self.enabled or len(env_ids) == 0:
            return None
        move_up, move_down = self.verdicts(self.spawn_xy_m[env_ids], base_xy_m, commands, elapsed_s)
        levels = self.levels[env_ids] + move_up.astype(np.int64) - move_down.astype(np.int64)
        past_top = levels >= self.terrain.rows
        levels[past_top] = self.rng.integers(0, self.terrain.rows, int(past_top.sum()))
        self.levels[env_ids] = np.clip(levels, 0, self.terrain.rows - 1)
        return float(self.levels.mean())

    def verdicts(
        self, spawn_xy_m: np.ndarray, base_xy_m: np.ndarray, commands: np.ndarray, elapsed_s: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(move_up, move_down) of finished envs: walked over half a tile / under half the way the
        command asked for in elapsed_s (s, per env)."""
        walked = np.linalg.norm(base_xy_m - spawn_xy_m, axis=1)
        move_up = walked > self.tile_size_m / 2
        commanded = np.linalg.norm(commands[:, :2], axis=1) * np.asarray(elapsed_s, dtype=np.float64)
        move_down = (walked < 0.5 * commanded) & ~move_up
        return move_up, move_down

    def mean_level_by_type(self) -> dict[str, float]:
        """Mean row of the envs on each terrain type (curriculum progress per type)."""
        if not self.enabled:
            return {}
        types = self.column_types[self.cols]
        return {str(t): float(self.levels[types == t].mean()) for t in dict.fromkeys(self.column_types)}

    def state_dict(self) -> dict:
        """Everything a resumed run needs to go on with the same tiles (plain lists: JSON-able)."""
        return {"levels": self.levels.tolist(), "cols": self.cols.tolist()}

    def load_state_dict(self, state: dict) -> None:
        """Restore state_dict(); refuses one for another number of envs or another matrix."""
        levels = np.asarray(state["levels"], dtype=np.int64)
        cols = np.asarray(state["cols"], dtype=np.int64)
        if levels.shape != self.levels.shape or cols.shape != self.cols.shape:
            raise ValueError(
                f"curriculum state for {levels.size} envs; this run has {self.levels.size}"
                " (--envs must agree)"
            )
        if self.enabled:  # flat ground has no matrix (and no `cols`): every env on tile (0, 0)
            rows, columns = self.terrain.rows, self.terrain.cols
            outside = (levels < 0) | (levels >= rows) | (cols < 0) | (cols >= columns)
            if np.any(outside):
                raise ValueError(f"curriculum state has tiles outside the {rows} x {columns} matrix")
        self.levels[:] = levels
        self.cols[:] = cols

    def rebalance(self) -> int:
        """Move envs between terrain types until each type has its share (env_shares); returns how
        many moved (0 when the shares are even or already met: an exact resume stays exact).

        A moved env goes to the least used column of its new type, on a row drawn from the rows of
        the envs already there (rows 0-MAX_INIT_LEVEL when there are none)."""
        if not self.enabled or self.env_shares is None:
            return 0
        target = env_counts_by_type(self.column_types, len(self.cols), self.env_shares)
        types = self.column_types[self.cols]
        surplus = []
        for kind, count in target.items():
            own = np.flatnonzero(types == kind)
            if len(own) > count:
                surplus.extend(self.rng.choice(own, len(own) - count, replace=False).tolist())
        moving = iter(self.rng.permutation(np.array(surplus, dtype=np.int64)))
        for kind, count in target.items():
            own_cols = np.flatnonzero(self.column_types == kind)
            staying = np.flatnonzero(types == kind)
            rows_there = self.levels[staying]
            for _ in range(count - len(staying)):
                env = next(moving)
                used = np.bincount(self.cols, minlength=self.terrain.cols)[own_cols]
                self.cols[env] = own_cols[np.argmin(used)]
                if len(rows_there):
                    self.levels[env] = self.rng.choice(rows_there)
                else:
                    self.levels[env] = self.rng.integers(0, min(MAX_INIT_LEVEL, self.terrain.rows - 1) + 1)
        return len(surplus)
