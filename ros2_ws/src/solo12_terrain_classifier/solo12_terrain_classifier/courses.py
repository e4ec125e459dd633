"""Evaluation courses (paper Table IV): straight strips of terrain segments read from YAML.

A course runs along +x from x = 0, its strip spans y in [-width_m / 2,
width_m / 2], and its segments follow one another, each starting at the
height where the previous one ended. A course file names its start pose, the
goal region the robot must reach, the time limit (paper: 20 s per obstacle,
2 min for the continuous courses) and the reference command the evaluator
drives (within paper Table V). Files live in the package's courses/ folder;
`load_course("trench_bridge")` or `load_course("/path/to/file.yaml")`.

Validation is strict: an unknown key, a missing key or a wrong type raises
ValueError naming the file and the key. Segment types and their parameters
(besides `type` and `length_m`) are listed in SEGMENT_PARAMETERS.

Two fields and a set of boxes per course (solids.py):

- `field` is the sampling truth, what heightmap_node and the classifier read and what the
  evaluation measures heights against: the terrain's height at every vertex of the grid
  (default `cell_size_m` 0.05 m, the training terrain's grid), bilinear in between.
- `physics_field` and `boxes` are what the engines load (engines.add_course_to_mjspec,
  engines.load_course_pybullet): the vertical faces that a vertex grid cannot give stand as
  boxes in a heightfield. Stairs: one box per tread, risers exactly at the tread boundaries,
  on a physics field lowered to the segment's base (a descending flight also gets a landing
  box over the last cell before it, where the field drops). Obstacles: each obstacle a box on
  level ground. Trench: two wall boxes from +-width_m / 2 out to the strip's edges on level
  ground. Bridge: a deck box of exactly width_m (reaching back over the last cell before the
  segment, where the field drops) on a physics field at -drop_m across the segment.
  Invariant (solids.py): max(physics_field, boxes) equals `field` at every vertex farther than
  one cell from a box's side face (Chebyshev distance in the box's frame).

Why 0.05 m cells: MuJoCo collides a 0.016 m foot sphere with every prism of an hfield it
overlaps, and on 0.02 m cells it wedges between them: a foot touch force over 100 N on 18 % of
the policy steps of solo12_adaptive walking onto the stairs, 2.4 % on 0.05 m cells, 0.6 % with
the boxes (reports/courses.md). On 0.05 m cells a riser or wall in the field alone would be a
one-cell ramp (45 degrees for a 5 cm step): hence the boxes.

Narrow passages: in `field` a corridor of width w keeps the vertices with |y| < w / 2 level
(on 0.05 m cells: 0.32 m -> 7 vertices, the paper's code's "3 cells either side of the axis");
in the engines its faces stand exactly at +-w / 2. Corridors narrower than the robot are
accepted (a course may be built to be impassable) but cannot be entered:
`make measure-widths` (solo12_description.measure --widths) prints the SOLO12's widths on
the model the engines load; base collision box 0.219 m, thighs at least ~0.25 m apart with
HAA turned in until the legs meet under the body, 0.326 m outside the legs (feet) with HAA
at 0, standing feet 0.417 m apart (centres). The shipped trench is 0.32 m, the bridge 0.42 m
(see the course files and reports/courses.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from solo12_description import constants as C

from solo12_terrain_classifier.classes import CLASS_ID
from solo12_terrain_classifier.heightfield import HeightField, bilinear
from solo12_terrain_classifier.solids import Box

COURSES_DIR = Path(__file__).resolve().parent / "courses"

# Table V command ranges (m/s, m/s, rad/s).
COMMAND_LIMITS = {
    "vx_mps": C.CMD_VX_MAX_MPS,
    "vy_mps": C.CMD_VY_MAX_MPS,
    "yaw_rate_radps": C.CMD_YAW_RATE_MAX_RADPS,
}

# type -> {parameter: (kind, default or None when required)}; kind is float or int.
SEGMENT_PARAMETERS: dict[str, dict[str, tuple[type, Any]]] = {
    "flat": {},
    "obstacles": {
        "max_height_m": (float, None),
        "min_size_m": (float, 0.1),
        "max_size_m": (float, 0.4),
        "per_m2": (float, 1.0),
    },
    "rough": {"amplitude_m": (float, None), "grid_m": (float, 0.1)},
    "incline": {"slope": (float, None)},  # rise per run, signed
    "stairs": {"step_height_m": (float, None), "step_width_m": (float, 0.3)},  # signed: + climbs
    "trench": {"width_m": (float, None), "wall_height_m": (float, 0.8)},
    "bridge": {"width_m": (float, None), "drop_m": (float, 2.0)},
}
SEGMENT_CLASS = {
    "flat": "flat",
    "obstacles": "rough",
    "rough": "rough",
    "incline": "slope",
    "stairs": "stairs",
    "trench": "trench",
    "bridge": "bridge",
}
START_LEVEL_RADIUS_M = 0.3  # the start must stand on level, flat-labelled ground this far around
START_LEVEL_TOLERANCE_M = 1e-4
DEFAULT_CELL_SIZE_M = 0.05  # the training terrain's grid (terrain.py)
# Boxes reach this far below the physics field they stand in, so no seam opens between them.
BOX_EMBED_M = 0.05


@dataclass(frozen=True)
class CourseCommand:
    vx_mps: float
    vy_mps: float
    yaw_rate_radps: float


@dataclass(frozen=True)
class CourseSegment:
    type: str
    x_start_m: float
    x_end_m: float
    params: dict[str, float]


@dataclass(frozen=True)
class Course:
    name: str
    description: str
    path: Path
    field: HeightField  # sampling truth: height map, classifier, evaluation heights
    physics_field: HeightField  # the heightfield the engines load, under `boxes`
    boxes: tuple[Box, ...]  # vertical faces (treads, obstacles, walls, deck), engines only
    segments: tuple[CourseSegment, ...]
    width_m: float
    start_pose: tuple[float, float, float]  # x (m), y (m), yaw (rad)
    goal_xy: tuple[float, float]
    goal_radius_m: float
    time_limit_s: float
    command: CourseCommand

    @property
    def length_m(self) -> float:
        return self.segments[-1].x_end_m

    @property
    def start_height_m(self) -> float:
        """Terrain height under the start pose (m)."""
        return float(self.field.height_at(self.start_pose[0], self.start_pose[1]))

    def reached_goal(self, xy_m: np.ndarray) -> np.ndarray:
        """True where base positions (..., 2) lie inside the goal circle."""
        xy = np.asarray(xy_m, dtype=np.float64)
        return np.hypot(xy[..., 0] - self.goal_xy[0], xy[..., 1] - self.goal_xy[1]) <= self.goal_radius_m


# --- strict YAML reading -------------------------------------------------------------------------


class _Reader:
    """Checks keys and types of one file, with errors that name the file and the key path."""

    def __init__(self, path: Path):
        self.path = path

    def fail(self, message: str) -> None:
        raise ValueError(f"{self.path}: {message}")

    def mapping(self, value: Any, where: str, required: dict[str, type], optional: dict[str, type]) -> dict:
        if not isinstance(value, dict):
            self.fail(f"'{where or 'top level'}' must be a mapping, got {type(value).__name__}")
        prefix = f"{where}." if where else ""
        for key in value:
            if key not in required and key not in optional:
                allowed = ", ".join(sorted([*required, *optional]))
                self.fail(f"unknown key '{prefix}{key}' (allowed: {allowed})")
        for key in required:
            if key not in value:
                self.fail(f"missing key '{prefix}{key}'")
        return {
            key: self.typed(value[key], kind, f"{prefix}{key}")
            for key, kind in {**required, **optional}.items()
            if key in value
        }

    def typed(self, value: Any, kind: type, where: str) -> Any:
        if kind is float:
            if isinstance(value, bool) or not isinstance(value, int | float) or not np.isfinite(value):
                self.fail(f"'{where}' must be a finite number, got {value!r}")
            return float(value)
        if kind is int:
            if isinstance(value, bool) or not isinstance(value, int):
                self.fail(f"'{where}' must be an integer, got {value!r}")
            return value
        if kind is str:
            if not isinstance(value, str):
                self.fail(f"'{where}' must be a string, got {value!r}")
            return value
        return value  # dict / list: checked by the caller

    def positive(self, value: float, where: str) -> None:
        if value <= 0.0:
            self.fail(f"'{where}' must be positive, got {value}")


def _read_segments(reader: _Reader, raw: Any) -> list[tuple[str, float, dict[str, float]]]:
    if not isinstance(raw, list) or not raw:
        reader.fail("'segments' must be a non-empty list")
    segments = []
    for k, item in enumerate(raw):
        where = f"segments[{k}]"
        if not isinstance(item, dict) or "type" not in item:
            reader.fail(f"'{where}' must be a mapping with a 'type'")
        kind = item["type"]
        if kind not in SEGMENT_PARAMETERS:
            reader.fail(f"'{where}.type' is {kind!r}; expected one of {sorted(SEGMENT_PARAMETERS)}")
        spec = SEGMENT_PARAMETERS[kind]
        required = {"type": str, "length_m": float} | {n: t for n, (t, d) in spec.items() if d is None}
        optional = {n: t for n, (t, d) in spec.items() if d is not None}
        values = reader.mapping(item, where, required, optional)
        reader.positive(values["length_m"], f"{where}.length_m")
        params = {n: values.get(n, d) for n, (_, d) in spec.items()}
        for name in (
            "width_m",
            "wall_height_m",
            "drop_m",
            "step_width_m",
            "grid_m",
            "max_size_m",
            "min_size_m",
        ):
            if name in params:
                reader.positive(params[name], f"{where}.{name}")
        segments.append((kind, values["length_m"], params))
    return segments


# --- building the fields and boxes --------------------------------------------------------------


@dataclass
class _Piece:
    """One segment's terrain: sampling and physics heights relative to its start height, boxes."""

    heights: np.ndarray
    physics: np.ndarray
    rise: float
    boxes: list[Box]


@dataclass(frozen=True)
class _Strip:
    """Where a segment lies in the world: its start x and height, and the strip's y edges."""

    x0_m: float
    z0_m: float
    y_lo_m: float
    y_hi_m: float


def _box(x_lo: float, x_hi: float, y_lo: float, y_hi: float, z_lo: float, z_hi: float) -> Box:
    """An axis-aligned box from its world extents."""
    return Box(
        (0.5 * (x_lo + x_hi), 0.5 * (y_lo + y_hi), 0.5 * (z_lo + z_hi)),
        (0.5 * (x_hi - x_lo), 0.5 * (y_hi - y_lo), 0.5 * (z_hi - z_lo)),
    )


def _segment_terrain(
    kind: str,
    params: dict[str, float],
    x_m: np.ndarray,
    y_m: np.ndarray,
    length_m: float,
    rng: np.random.Generator,
    strip: _Strip,
    cell_m: float,
) -> _Piece:
    """The segment at local x (0..length) and world y: heights relative to its start height."""
    shape = np.broadcast(x_m, y_m).shape
    zeros = np.zeros(shape)
    x0, z0, y_lo, y_hi = strip.x0_m, strip.z0_m, strip.y_lo_m, strip.y_hi_m
    if kind == "flat":
        return _Piece(zeros, zeros, 0.0, [])
    if kind == "incline":
        heights = np.broadcast_to(params["slope"] * x_m, shape).copy()
        return _Piece(heights, heights, params["slope"] * length_m, [])
    if kind == "stairs":
        width, step = params["step_width_m"], params["step_height_m"]
        steps = int(np.floor(length_m / width + 1e-9))
        tread = np.minimum(np.floor(x_m / width + 1e-9) + 1.0, steps)
        heights = np.broadcast_to(step * tread, shape).copy()
        base = min(0.0, step * steps)  # the flight's lowest level: no field ramp pokes out of a tread
        boxes = [
            _box(
                x0 + (k - 1) * width,
                x0 + (k * width if k < steps else length_m),
                y_lo,
                y_hi,
                z0 + base - BOX_EMBED_M,
                z0 + k * step,
            )
            for k in range(1, steps + 1)
        ]
        return _Piece(heights, np.full(shape, base), step * steps, boxes)
    if kind == "trench":
        half = params["width_m"] / 2
        heights = np.where(np.abs(y_m) < half, 0.0, params["wall_height_m"]) + 0 * x_m
        z_lo, z_hi = z0 - BOX_EMBED_M, z0 + params["wall_height_m"]
        walls = [
            _box(x0, x0 + length_m, half, y_hi, z_lo, z_hi),
            _box(x0, x0 + length_m, y_lo, -half, z_lo, z_hi),
        ]
        return _Piece(heights, zeros, 0.0, walls)
    if kind == "bridge":
        half, drop = params["width_m"] / 2, params["drop_m"]
        heights = np.where(np.abs(y_m) < half, 0.0, -drop) + 0 * x_m
        # The field drops between the last vertex before the segment and its first vertex: the
        # deck reaches back over that cell, so no groove opens between the approach and the deck.
        back = cell_m if x0 > 0.0 else 0.0
        deck = _box(x0 - back, x0 + length_m, -half, half, z0 - drop - BOX_EMBED_M, z0)
        return _Piece(heights, np.full(shape, -drop), 0.0, [deck])
    if kind == "rough":
        grid = params["grid_m"]
        y_min = float(np.min(y_m))
        coarse = rng.uniform(
            -params["amplitude_m"],
            params["amplitude_m"],
            size=(int(length_m / grid) + 2, int((float(np.max(y_m)) - y_min) / grid) + 2),
        )
        heights = bilinear(
            coarse, np.broadcast_to(x_m / grid, shape), np.broadcast_to((y_m - y_min) / grid, shape)
        )
        return _Piece(heights, heights, 0.0, [])
    # obstacles: boxes standing on the plane, heights in [0.5, 1] x max_height_m; the field has
    # them at the vertices they cover, the engines as boxes cut to the segment and the strip.
    heights = zeros.copy()
    y_min, y_max = float(np.min(y_m)), float(np.max(y_m))
    count = int(round(params["per_m2"] * length_m * (y_max - y_min)))
    boxes = []
    for _ in range(count):
        sx, sy = rng.uniform(params["min_size_m"], params["max_size_m"], size=2)
        cx, cy = rng.uniform(0.0, length_m), rng.uniform(y_min, y_max)
        box = (np.abs(x_m - cx) <= sx / 2) & (np.abs(y_m - cy) <= sy / 2)
        height = rng.uniform(0.5, 1.0) * params["max_height_m"]
        heights = np.where(box, np.maximum(heights, height), heights)
        x_lo, x_hi = max(cx - sx / 2, 0.0), min(cx + sx / 2, length_m)
        b_lo, b_hi = max(cy - sy / 2, y_lo), min(cy + sy / 2, y_hi)
        if x_hi > x_lo and b_hi > b_lo:
            boxes.append(_box(x0 + x_lo, x0 + x_hi, b_lo, b_hi, z0 - BOX_EMBED_M, z0 + height))
    return _Piece(heights, zeros, 0.0, boxes)


def _landing(before: np.ndarray, first: np.ndarray, y: np.ndarray, strip: _Strip, cell_m: float) -> list[Box]:
    """Boxes at the start height over the last cell before a descending flight, where the physics
    field drops from the approach (`before`, the vertex row before the flight) to the flight's
    base (`first`, its first row): without them a groove one cell wide would open at the top of
    the first riser. Only where the approach is higher than the base (not beside a bridge's drop)."""
    higher = before > first + 1e-6
    boxes = []
    edges = np.flatnonzero(np.diff(np.r_[0, higher.astype(np.int8), 0]))
    for start, stop in zip(edges[::2], edges[1::2], strict=True):
        y_lo = max(float(y[start]) - cell_m / 2, strip.y_lo_m)
        y_hi = min(float(y[stop - 1]) + cell_m / 2, strip.y_hi_m)
        z_lo = float(np.min(first[start:stop])) - BOX_EMBED_M
        boxes.append(_box(strip.x0_m - cell_m, strip.x0_m, y_lo, y_hi, z_lo, strip.z0_m))
    return boxes


def _build_fields(
    segments: list[tuple[str, float, dict[str, float]]], width_m: float, cell_m: float, seed: int
) -> tuple[HeightField, HeightField, tuple[Box, ...], tuple[CourseSegment, ...]]:
    """(sampling field, physics field, boxes, segments) of a course."""
    length_m = sum(length for _, length, _ in segments)
    nx = int(round(length_m / cell_m)) + 1
    ny = int(round(width_m / cell_m)) + 1
    x = np.arange(nx) * cell_m
    y = (np.arange(ny) - (ny - 1) / 2) * cell_m
    heights = np.zeros((nx, ny))
    physics = np.zeros((nx, ny))
    labels = np.zeros((nx, ny), dtype=np.uint8)
    boxes: list[Box] = []
    built = []
    x0, z0 = 0.0, 0.0
    seeds = np.random.SeedSequence(seed).spawn(len(segments))
    for k, (kind, length, params) in enumerate(segments):
        last = k == len(segments) - 1
        rows = (x >= x0 - 1e-9) & ((x < x0 + length - 1e-9) | last)
        first_row = int(np.argmax(rows))
        strip = _Strip(x0, z0, float(y[0]), float(y[-1]))
        piece = _segment_terrain(
            kind,
            params,
            (x[rows] - x0)[:, None],
            y[None, :],
            length,
            np.random.default_rng(seeds[k]),
            strip,
            cell_m,
        )
        heights[rows] = z0 + piece.heights
        physics[rows] = z0 + piece.physics
        labels[rows] = CLASS_ID[SEGMENT_CLASS[kind]]
        boxes.extend(piece.boxes)
        if kind == "stairs" and params["step_height_m"] < 0 and first_row > 0:
            boxes.extend(_landing(physics[first_row - 1], physics[first_row], y, strip, cell_m))
        built.append(CourseSegment(kind, x0, x0 + length, dict(params)))
        x0, z0 = x0 + length, z0 + piece.rise
    origin = (0.0, float(y[0]))
    return (
        HeightField(heights.astype(np.float32), cell_m, origin, labels),
        HeightField(physics.astype(np.float32), cell_m, origin, labels),
        tuple(boxes),
        tuple(built),
    )


# --- public API -----------------------------------------------------------------------------------


def list_courses() -> list[str]:
    """Names of the courses shipped in the package."""
    return sorted(p.stem for p in COURSES_DIR.glob("*.yaml"))


def course_path(name_or_path: str | Path) -> Path:
    candidate = Path(name_or_path)
    if candidate.suffix in (".yaml", ".yml") or candidate.is_file():
        if not candidate.is_file():
            raise ValueError(f"course file {candidate} does not exist")
        return candidate
    path = COURSES_DIR / f"{name_or_path}.yaml"
    if not path.is_file():
        raise ValueError(f"unknown course {name_or_path!r}; available: {', '.join(list_courses())}")
    return path


def load_course(name_or_path: str | Path) -> Course:
    """Read, validate and build a course; ValueError naming the file and key on any problem."""
    path = course_path(name_or_path)
    reader = _Reader(path)
    try:
        raw = yaml.safe_load(path.read_text())
    except yaml.YAMLError as error:
        raise ValueError(f"{path}: not valid YAML: {error}") from None
    top = reader.mapping(
        raw,
        "",
        required={
            "name": str,
            "description": str,
            "width_m": float,
            "start_pose": dict,
            "goal": dict,
            "time_limit_s": float,
            "command": dict,
            "segments": list,
        },
        optional={"cell_size_m": float, "seed": int},
    )
    start = reader.mapping(
        top["start_pose"], "start_pose", {"x_m": float, "y_m": float, "yaw_rad": float}, {}
    )
    goal = reader.mapping(top["goal"], "goal", {"x_m": float, "y_m": float, "radius_m": float}, {})
    command = reader.mapping(top["command"], "command", dict.fromkeys(COMMAND_LIMITS, float), {})
    for key, limit in COMMAND_LIMITS.items():
        if abs(command[key]) > limit:
            reader.fail(f"'command.{key}' = {command[key]} lies outside the Table V range +-{limit}")
    reader.positive(top["width_m"], "width_m")
    reader.positive(top["time_limit_s"], "time_limit_s")
    reader.positive(goal["radius_m"], "goal.radius_m")
    cell_m = top.get("cell_size_m", DEFAULT_CELL_SIZE_M)
    reader.positive(cell_m, "cell_size_m")
    segments = _read_segments(reader, top["segments"])
    for k, (kind, _, params) in enumerate(segments):
        if "width_m" in params and params["width_m"] >= top["width_m"]:
            reader.fail(
                f"'segments[{k}].width_m' = {params['width_m']} leaves no {kind} sides on a strip "
                f"{top['width_m']} m wide"
            )
    field, physics_field, boxes, built = _build_fields(segments, top["width_m"], cell_m, top.get("seed", 0))

    start_xy = (start["x_m"], start["y_m"])
    if not (field.contains(*start_xy) and field.contains(goal["x_m"], goal["y_m"])):
        reader.fail(
            f"start_pose {start_xy} or goal {(goal['x_m'], goal['y_m'])} lies outside the course "
            f"{field.bounds_m}"
        )
    ring = np.linspace(0.0, 2 * np.pi, 16, endpoint=False)
    around_x = start_xy[0] + np.r_[0.0, START_LEVEL_RADIUS_M * np.cos(ring)]
    around_y = start_xy[1] + np.r_[0.0, START_LEVEL_RADIUS_M * np.sin(ring)]
    around = field.height_at(around_x, around_y)
    if np.ptp(around) > START_LEVEL_TOLERANCE_M or np.any(
        field.label_at(around_x, around_y) != CLASS_ID["flat"]
    ):
        reader.fail(f"start_pose {start_xy} is not on level flat ground within {START_LEVEL_RADIUS_M} m")
    return Course(
        name=top["name"],
        description=top["description"],
        path=path,
        field=field,
        physics_field=physics_field,
        boxes=boxes,
        segments=built,
        width_m=top["width_m"],
        start_pose=(start["x_m"], start["y_m"], start["yaw_rad"]),
        goal_xy=(goal["x_m"], goal["y_m"]),
        goal_radius_m=goal["radius_m"],
        time_limit_s=top["time_limit_s"],
        command=CourseCommand(**command),
    )
