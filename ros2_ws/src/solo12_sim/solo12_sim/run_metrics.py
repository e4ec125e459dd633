"""What a scripted run achieved: distance, falls, tracking errors, from recorded samples (ROS-free).

Definitions (the demo's summary line uses exactly these):
- distance_m: length of the base's path in the ground plane, measured between
  positions 0.5 s apart, so the sideways sway of each step does not count as
  distance.
- falls: number of fall onsets; a fall is |roll| or |pitch| > 1.0 rad, or the
  base closer than 0.10 m to the ground under it. A robot that stays down
  counts once.
- vx_err_mps, yaw_err_radps: mean absolute difference between the commanded
  value and the measured one (odom twist, base frame) averaged over a 0.5 s
  window (two gait cycles: the error of the walking speed, not of the
  within-step oscillation), over samples taken more than settle_s (1 s) after
  the course started or the command last stepped.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

FALL_TILT_RAD = 1.0
FALL_HEIGHT_M = 0.10
PATH_STEP_S = 0.5
VELOCITY_WINDOW_S = 0.5
SETTLE_S = 1.0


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


def count_falls(roll_rad: np.ndarray, pitch_rad: np.ndarray, height_m: np.ndarray) -> int:
    fallen = (
        (np.abs(roll_rad) > FALL_TILT_RAD) | (np.abs(pitch_rad) > FALL_TILT_RAD) | (height_m < FALL_HEIGHT_M)
    )
    onsets = np.flatnonzero(np.diff(np.concatenate([[False], fallen]).astype(int)) == 1)
    return int(len(onsets))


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

    def line(self) -> str:
        classes = "+".join(self.terrain_classes) if self.terrain_classes else "none"
        return (
            f"distance_m={self.distance_m:.2f} falls={self.falls} vx_err_mps={self.vx_err_mps:.3f} "
            f"yaw_err_radps={self.yaw_err_radps:.3f} loop_hz={self.loop_hz:.1f} terrain_classes={classes}"
        )


def command_change_times(record: RunRecord) -> np.ndarray:
    """Sample times where the commanded triple differs from the previous sample's."""
    cmd = np.asarray(record.cmd, dtype=np.float64).reshape(-1, 3)
    t = np.asarray(record.t_s)
    if len(cmd) < 2:
        return np.zeros(0)
    changed = np.any(cmd[1:] != cmd[:-1], axis=1)
    return t[1:][changed]


def summarise(record: RunRecord, loop_hz: float) -> RunSummary:
    t = np.asarray(record.t_s, dtype=np.float64)
    if len(t) == 0:
        return RunSummary(0.0, 0, float("nan"), float("nan"), loop_hz, ())
    cmd = np.asarray(record.cmd, dtype=np.float64).reshape(-1, 3)
    meas = np.asarray(record.meas, dtype=np.float64).reshape(-1, 3)
    changes = command_change_times(record)
    classes: list[str] = []
    for name in record.terrain:
        if name and name not in classes:
            classes.append(name)
    return RunSummary(
        distance_m=path_length_m(t, np.asarray(record.x_m), np.asarray(record.y_m)),
        falls=count_falls(
            np.asarray(record.roll_rad),
            np.asarray(record.pitch_rad),
            np.asarray(record.height_above_ground_m),
        ),
        vx_err_mps=tracking_error(t, cmd[:, 0], meas[:, 0], changes),
        yaw_err_radps=tracking_error(t, cmd[:, 2], meas[:, 2], changes),
        loop_hz=loop_hz,
        terrain_classes=tuple(classes),
    )
