"""What a scripted run achieved: distance, falls, tracking errors, from recorded samples (ROS-free).

Definitions (the demo's summary line uses exactly these):
- distance_m: length of the base's path in the ground plane, measured between
  positions 0.5 s apart, so the sideways sway of each step does not count as
  distance.
- falls: number of fall episodes. A fall begins when |roll| or |pitch| > 1.0 rad,
  or the base is closer than 0.10 m to the ground under it; it ends only once the
  robot has been upright again (|roll|, |pitch| < 0.5 rad and the base above
  0.15 m) for 1 s. So a robot that stays down, or flickers across a threshold
  while it lies there, counts once.
- vx_err_mps, yaw_err_radps: mean absolute difference between the commanded
  value and the measured one (odom twist, base frame) averaged over a 0.5 s
  window (two gait cycles: the error of the walking speed, not of the
  within-step oscillation), over samples taken more than settle_s (1 s) after
  the course started or the command last stepped.
- terrain_classes: the classifier's classes seen, in order, only names of
  TERRAIN_CLASSES (at most all six).
- ignored_samples: samples left out of every figure because a measured value was
  non-finite or beyond solo12_description.sensor_bounds (a NaN or spoofed odom);
  unknown_terrain: samples whose terrain name is no class (the sample still counts
  for the other figures).
- lost_nodes: the stack's non-essential nodes (solo12_sim.sim_stack) that exited while
  the run went on, by executable name joined with '+' (none: 'none'); names of the stack
  description only, each once.
The line therefore stays bounded and finite-or-nan whatever the topics carried.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np
from solo12_description.sensor_bounds import (
    BASE_SPEED_BOUND_MPS,
    POSITION_XY_BOUND_M,
    POSITION_Z_BOUND_M,
)
from solo12_terrain_classifier.classes import TERRAIN_CLASSES

from solo12_sim.sim_stack import SIM_STACK

FALL_TILT_RAD = 1.0
FALL_HEIGHT_M = 0.10
RECOVERED_TILT_RAD = 0.5
RECOVERED_HEIGHT_M = 0.15
RECOVERED_S = 1.0
PATH_STEP_S = 0.5
VELOCITY_WINDOW_S = 0.5
SETTLE_S = 1.0
# A yaw rate beyond this is no measurement either (a fast turn is ~1 rad/s).
YAW_RATE_BOUND_RADPS = 50.0


@dataclass
class RunRecord:
    """Samples at the recorder's rate; one list entry per sample."""

    t_s: list[float] = field(default_factory=list)
    x_m: list[float] = field(default_factory=list)
    y_m: list[float] = field(default_factory=list)
    height_above_ground_m: list[float] = field(default_factory=list)
    roll_rad: list[float] = field(default_factory=list)
    pitch_rad: list[float] = field(default_factory=list)
    cmd: list[tuple[float, float, float]] = field(default_factory=list)  # vx, vy (m/s), yaw rate (rad/s)
    meas: list[tuple[float, float, float]] = field(default_factory=list)
    terrain: list[str] = field(default_factory=list)

    def add(
        self,
        t_s: float,
        x_m: float,
        y_m: float,
        height_above_ground_m: float,
        roll_rad: float,
        pitch_rad: float,
        cmd: tuple[float, float, float],
        meas: tuple[float, float, float],
        terrain: str,
    ) -> None:
        self.t_s.append(t_s)
        self.x_m.append(x_m)
        self.y_m.append(y_m)
        self.height_above_ground_m.append(height_above_ground_m)
        self.roll_rad.append(roll_rad)
        self.pitch_rad.append(pitch_rad)
        self.cmd.append(tuple(cmd))
        self.meas.append(tuple(meas))
        self.terrain.append(terrain)

    def __len__(self) -> int:
        return len(self.t_s)


def path_length_m(t_s: np.ndarray, x_m: np.ndarray, y_m: np.ndarray, step_s: float = PATH_STEP_S) -> float:
    """Ground-plane path length through the positions nearest to every step_s."""
    if len(t_s) < 2:
        return 0.0
    marks = np.arange(t_s[0], t_s[-1] + 1e-9, step_s)
    idx = np.unique(np.searchsorted(t_s, marks).clip(0, len(t_s) - 1))
    idx = np.append(idx, len(t_s) - 1) if idx[-1] != len(t_s) - 1 else idx
    return float(np.sum(np.hypot(np.diff(x_m[idx]), np.diff(y_m[idx]))))


def count_falls(t_s: np.ndarray, roll_rad: np.ndarray, pitch_rad: np.ndarray, height_m: np.ndarray) -> int:
    """Fall episodes (module doc): onset when fallen, over once upright for RECOVERED_S."""
    roll = np.abs(np.asarray(roll_rad, dtype=np.float64))
    pitch = np.abs(np.asarray(pitch_rad, dtype=np.float64))
    height = np.asarray(height_m, dtype=np.float64)
    fallen = (roll > FALL_TILT_RAD) | (pitch > FALL_TILT_RAD) | (height < FALL_HEIGHT_M)
    upright = (roll < RECOVERED_TILT_RAD) & (pitch < RECOVERED_TILT_RAD) & (height > RECOVERED_HEIGHT_M)
    falls = 0
    down = False
    upright_since: float | None = None
    for t, is_fallen, is_upright in zip(np.asarray(t_s, dtype=np.float64), fallen, upright, strict=True):
        if not down:
            if is_fallen:
                falls += 1
                down, upright_since = True, None
        elif not is_upright:
            upright_since = None
        elif upright_since is None:
            upright_since = t
        elif t - upright_since >= RECOVERED_S:
            down = False
    return falls


def moving_average(t_s: np.ndarray, values: np.ndarray, window_s: float) -> np.ndarray:
    """Mean of the samples in (t - window_s, t] for every t (causal window)."""
    out = np.empty_like(values, dtype=np.float64)
    start = 0
    csum = np.concatenate([[0.0], np.cumsum(values)])
    for i, t in enumerate(t_s):
        while t_s[start] <= t - window_s:
            start += 1
        out[i] = (csum[i + 1] - csum[start]) / (i + 1 - start)
    return out


def settled_mask(t_s: np.ndarray, change_times_s: np.ndarray, settle_s: float = SETTLE_S) -> np.ndarray:
    """True where the last command step (or the start) lies more than settle_s back."""
    if len(t_s) == 0:
        return np.zeros(0, dtype=bool)
    steps = np.sort(np.concatenate([[t_s[0]], np.asarray(change_times_s, dtype=np.float64)]))
    last_step = steps[np.searchsorted(steps, t_s, side="right") - 1]
    return t_s - last_step > settle_s


def tracking_error(
    t_s: np.ndarray, commanded: np.ndarray, measured: np.ndarray, change_times_s: np.ndarray
) -> float:
    mask = settled_mask(t_s, change_times_s)
    if not np.any(mask):
        return float("nan")
    smooth = moving_average(t_s, measured, VELOCITY_WINDOW_S)
    return float(np.mean(np.abs(commanded[mask] - smooth[mask])))


@dataclass(frozen=True)
class RunSummary:
    distance_m: float
    falls: int
    vx_err_mps: float
    yaw_err_radps: float
    loop_hz: float
    terrain_classes: tuple[str, ...]
    ignored_samples: int = 0
    unknown_terrain: int = 0
    lost_nodes: tuple[str, ...] = ()  # non-essential nodes that exited while the stack walked on

    def line(self) -> str:
        classes = "+".join(self.terrain_classes) if self.terrain_classes else "none"
        lost = "+".join(self.lost_nodes) if self.lost_nodes else "none"
        return (
            f"distance_m={self.distance_m:.2f} falls={self.falls} vx_err_mps={self.vx_err_mps:.3f} "
            f"yaw_err_radps={self.yaw_err_radps:.3f} loop_hz={self.loop_hz:.1f} terrain_classes={classes} "
            f"ignored_samples={self.ignored_samples} unknown_terrain={self.unknown_terrain} lost_nodes={lost}"
        )


def command_change_times(record: RunRecord) -> np.ndarray:
    """Sample times where the commanded triple differs from the previous sample's."""
    cmd = np.asarray(record.cmd, dtype=np.float64).reshape(-1, 3)
    t = np.asarray(record.t_s)
    if len(cmd) < 2:
        return np.zeros(0)
    changed = np.any(cmd[1:] != cmd[:-1], axis=1)
    return t[1:][changed]


def plausible_samples(record: RunRecord) -> np.ndarray:
    """True for the samples whose every value is finite and within the sensor bounds."""
    t, x, y, height, roll, pitch = (
        np.asarray(v, dtype=np.float64)
        for v in (
            record.t_s,
            record.x_m,
            record.y_m,
            record.height_above_ground_m,
            record.roll_rad,
            record.pitch_rad,
        )
    )
    cmd = np.asarray(record.cmd, dtype=np.float64).reshape(-1, 3)
    meas = np.asarray(record.meas, dtype=np.float64).reshape(-1, 3)
    with np.errstate(invalid="ignore"):  # NaN compares False, so a bound also rejects NaN
        return (
            np.isfinite(t)
            & np.isfinite(roll)
            & np.isfinite(pitch)
            & np.all(np.isfinite(cmd), axis=1)
            & (np.maximum(np.abs(x), np.abs(y)) <= POSITION_XY_BOUND_M)
            & (np.abs(height) <= POSITION_Z_BOUND_M)
            & (np.hypot(meas[:, 0], meas[:, 1]) <= BASE_SPEED_BOUND_MPS)
            & (np.abs(meas[:, 2]) <= YAW_RATE_BOUND_RADPS)
        )


def summarise(record: RunRecord, loop_hz: float, lost_nodes: Iterable[str] = ()) -> RunSummary:
    """lost_nodes: labels of exited non-essential nodes ('classifier_node (rc=-9)' or the bare
    name); only the stack description's non-essential executables are kept, each once."""
    known = [node.executable for node in SIM_STACK if not node.essential]
    given = {label.split(" ", 1)[0] for label in lost_nodes}
    lost = tuple(name for name in known if name in given)
    keep = plausible_samples(record)
    ignored = int(np.count_nonzero(~keep))
    names = [record.terrain[i] for i in np.flatnonzero(keep)]
    unknown = sum(1 for name in names if name and name not in TERRAIN_CLASSES)
    classes: list[str] = []
    for name in names:
        if name in TERRAIN_CLASSES and name not in classes:
            classes.append(name)
    if not np.any(keep):
        return RunSummary(0.0, 0, float("nan"), float("nan"), loop_hz, (), ignored, unknown, lost)
    t = np.asarray(record.t_s, dtype=np.float64)[keep]
    cmd = np.asarray(record.cmd, dtype=np.float64).reshape(-1, 3)[keep]
    meas = np.asarray(record.meas, dtype=np.float64).reshape(-1, 3)[keep]
    # Command steps from the whole record: an ignored sample does not move when a command changed.
    changes = command_change_times(record)

    def column(values: list[float]) -> np.ndarray:
        return np.asarray(values, dtype=np.float64)[keep]

    return RunSummary(
        distance_m=path_length_m(t, column(record.x_m), column(record.y_m)),
        falls=count_falls(
            t, column(record.roll_rad), column(record.pitch_rad), column(record.height_above_ground_m)
        ),
        vx_err_mps=tracking_error(t, cmd[:, 0], meas[:, 0], changes),
        yaw_err_radps=tracking_error(t, cmd[:, 2], meas[:, 2], changes),
        loop_hz=loop_hz,
        terrain_classes=tuple(classes),
        ignored_samples=ignored,
        unknown_terrain=unknown,
        lost_nodes=lost,
    )
