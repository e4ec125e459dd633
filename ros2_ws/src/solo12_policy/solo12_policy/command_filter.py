"""The velocity command the policy sees: /cmd_vel clipped to Table V, zeroed when silent.

Policy of this filter (documented in docs for operators):
- A command with any non-finite value (NaN, inf) is rejected as a whole: the
  previous good command stays, and its age keeps growing, so a stream of bad
  messages ends in the zero command after the timeout, as silence would.
- A finite command outside Table V is clipped per axis to the range and
  accepted; the caller logs the clip (the filter reports which axes it clipped).
- Without an accepted message for `timeout_s` (0.5 s) the command is zero:
  a teleop that dies must not leave the robot walking.
- Times are the caller's clock in seconds (the node uses a monotonic clock),
  so tests can drive the filter with hand-picked times.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from solo12_description import constants as C

AXES = ("vx_mps", "vy_mps", "yaw_rate_radps")


@dataclass(frozen=True)
class CommandLimits:
    """Command ranges of the paper's Table V (symmetric, per axis)."""

    vx_max_mps: float = C.CMD_VX_MAX_MPS
    vy_max_mps: float = C.CMD_VY_MAX_MPS
    yaw_rate_max_radps: float = C.CMD_YAW_RATE_MAX_RADPS

    def as_array(self) -> np.ndarray:
        return np.array([self.vx_max_mps, self.vy_max_mps, self.yaw_rate_max_radps])


TABLE_V_LIMITS = CommandLimits()
CMD_VEL_TIMEOUT_S = 0.5


@dataclass(frozen=True)
class CommandUpdate:
    """What happened to one incoming message."""

    accepted: bool
    clipped_axes: tuple[str, ...] = ()
    reason: str = ""


class CommandFilter:
    """Holds the latest good command; answers with the command valid at a time."""

    def __init__(self, limits: CommandLimits = TABLE_V_LIMITS, timeout_s: float = CMD_VEL_TIMEOUT_S) -> None:
        if not timeout_s > 0.0:
            raise ValueError(f"cmd_vel timeout must be > 0 s, got {timeout_s}")
        self._max = limits.as_array()
        self._timeout_s = float(timeout_s)
        self._command = np.zeros(3)
        self._stamp_s: float | None = None

    def update(self, vx_mps: float, vy_mps: float, yaw_rate_radps: float, now_s: float) -> CommandUpdate:
        raw = np.array([vx_mps, vy_mps, yaw_rate_radps], dtype=np.float64)
        if not np.all(np.isfinite(raw)):
            bad = ", ".join(f"{a}={v}" for a, v in zip(AXES, raw, strict=True) if not math.isfinite(v))
            return CommandUpdate(
                accepted=False, reason=f"non-finite cmd_vel ({bad}); keeping previous command"
            )
        clipped = np.clip(raw, -self._max, self._max)
        clipped_axes = tuple(a for a, r, c in zip(AXES, raw, clipped, strict=True) if r != c)
        self._command = clipped
        self._stamp_s = now_s
        reason = ""
        if clipped_axes:
            parts = ", ".join(
                f"{a}={r:.3f}->{c:.3f}"
                for a, r, c in zip(AXES, raw, clipped, strict=True)
                if a in clipped_axes
            )
            reason = f"cmd_vel outside Table V clipped: {parts}"
        return CommandUpdate(accepted=True, clipped_axes=clipped_axes, reason=reason)

    def command(self, now_s: float) -> np.ndarray:
        """(vx m/s, vy m/s, yaw rate rad/s) to give the policy at now_s."""
        if self._stamp_s is None or now_s - self._stamp_s > self._timeout_s:
            return np.zeros(3)
        return self._command.copy()

    def is_timed_out(self, now_s: float) -> bool:
        return self._stamp_s is None or now_s - self._stamp_s > self._timeout_s
