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

Narrow passages: a corridor of width w keeps the vertices with |y| < w / 2
level; the wall or drop face then runs between the last level vertex and the
first wall vertex, so at half height it lies exactly at +-w / 2 when w / 2 is
an odd multiple of half a cell (0.22 m and 0.42 m on the 0.02 m grid used here).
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
    field: HeightField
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


# --- building the heightfield -------------------------------------------------------------------


def _segment_heights(
    kind: str,
    params: dict[str, float],
    x_m: np.ndarray,
    y_m: np.ndarray,
    length_m: float,
    rng: np.random.Generator,
) -> tuple[np.ndarray, float]:
    """Heights relative to the segment's start height at local x (0..length), and the height it ends at."""
    shape = np.broadcast(x_m, y_m).shape
    if kind == "flat":
        return np.zeros(shape), 0.0
    if kind == "incline":
        return np.broadcast_to(params["slope"] * x_m, shape).copy(), params["slope"] * length_m
    if kind == "stairs":
        steps = int(np.floor(length_m / params["step_width_m"] + 1e-9))
        tread = np.minimum(np.floor(x_m / params["step_width_m"] + 1e-9) + 1.0, steps)
        return np.broadcast_to(params["step_height_m"] * tread, shape).copy(), params["step_height_m"] * steps
    if kind == "trench":
        return np.where(np.abs(y_m) < params["width_m"] / 2, 0.0, params["wall_height_m"]) + 0 * x_m, 0.0
    if kind == "bridge":
        return np.where(np.abs(y_m) < params["width_m"] / 2, 0.0, -params["drop_m"]) + 0 * x_m, 0.0
    if kind == "rough":
        grid = params["grid_m"]
        y_min = float(np.min(y_m))
        coarse = rng.uniform(
            -params["amplitude_m"],
            params["amplitude_m"],
            size=(int(length_m / grid) + 2, int((float(np.max(y_m)) - y_min) / grid) + 2),
        )
        return bilinear(
            coarse, np.broadcast_to(x_m / grid, shape), np.broadcast_to((y_m - y_min) / grid, shape)
        ), 0.0
    # obstacles: boxes standing on the plane, heights in [0.5, 1] x max_height_m
    heights = np.zeros(shape)
    y_lo, y_hi = float(np.min(y_m)), float(np.max(y_m))
    count = int(round(params["per_m2"] * length_m * (y_hi - y_lo)))
    for _ in range(count):
        sx, sy = rng.uniform(params["min_size_m"], params["max_size_m"], size=2)
        cx, cy = rng.uniform(0.0, length_m), rng.uniform(y_lo, y_hi)
        box = (np.abs(x_m - cx) <= sx / 2) & (np.abs(y_m - cy) <= sy / 2)
        heights = np.where(box, np.maximum(heights, rng.uniform(0.5, 1.0) * params["max_height_m"]), heights)
    return heights, 0.0


def _build_field(
    segments: list[tuple[str, float, dict[str, float]]], width_m: float, cell_m: float, seed: int
) -> tuple[HeightField, tuple[CourseSegment, ...]]:
    length_m = sum(length for _, length, _ in segments)
    nx = int(round(length_m / cell_m)) + 1
    ny = int(round(width_m / cell_m)) + 1
    x = np.arange(nx) * cell_m
    y = (np.arange(ny) - (ny - 1) / 2) * cell_m
    heights = np.zeros((nx, ny))
    labels = np.zeros((nx, ny), dtype=np.uint8)
    built = []
    x0, z0 = 0.0, 0.0
    seeds = np.random.SeedSequence(seed).spawn(len(segments))
    for k, (kind, length, params) in enumerate(segments):
        last = k == len(segments) - 1
        rows = (x >= x0 - 1e-9) & ((x < x0 + length - 1e-9) | last)
        local_x = (x[rows] - x0)[:, None]
        rel, rise = _segment_heights(
            kind, params, local_x, y[None, :], length, np.random.default_rng(seeds[k])
        )
        heights[rows] = z0 + rel
        labels[rows] = CLASS_ID[SEGMENT_CLASS[kind]]
        built.append(CourseSegment(kind, x0, x0 + length, dict(params)))
        x0, z0 = x0 + length, z0 + rise
    return HeightField(heights.astype(np.float32), cell_m, (0.0, float(y[0])), labels), tuple(built)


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
    cell_m = top.get("cell_size_m", 0.02)
    reader.positive(cell_m, "cell_size_m")
    segments = _read_segments(reader, top["segments"])
    field, built = _build_field(segments, top["width_m"], cell_m, top.get("seed", 0))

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
        segments=built,
        width_m=top["width_m"],
        start_pose=(start["x_m"], start["y_m"], start["yaw_rad"]),
        goal_xy=(goal["x_m"], goal["y_m"]),
        goal_radius_m=goal["radius_m"],
        time_limit_s=top["time_limit_s"],
        command=CourseCommand(**command),
    )
