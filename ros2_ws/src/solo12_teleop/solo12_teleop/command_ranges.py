"""The velocity commands a policy bundle was trained for, within Table V (ROS-free).

A bundle exported by training/ records its command sampler in
metadata["training"]["config"]["env"]["commands"]: lin_vel_x_mps, lin_vel_y_mps and
yaw_rate_radps as [low, high], and zero_below_mps (planar commands with a smaller norm
were trained as "stand still"). The teleop stays inside those ranges, and inside
Table V, which policy_node clips every /cmd_vel to anyway. A bundle made elsewhere,
without that record, gets Table V alone.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from solo12_description import constants as C

TABLE_V = {
    "lin_vel_x_mps": C.CMD_VX_MAX_MPS,
    "lin_vel_y_mps": C.CMD_VY_MAX_MPS,
    "yaw_rate_radps": C.CMD_YAW_RATE_MAX_RADPS,
}


class RangeError(ValueError):
    """A bundle's command record that can't be used; str() is one line saying why."""


@dataclass(frozen=True)
class CommandRanges:
    """Per axis (low, high), low <= 0 <= high: vx, vy (m/s), yaw rate (rad/s)."""

    vx_mps: tuple[float, float]
    vy_mps: tuple[float, float]
    yaw_rate_radps: tuple[float, float]
    min_planar_mps: float = 0.0  # planar commands below this norm were trained as standing
    source: str = "Table V"

    def axes(self) -> tuple[tuple[float, float], ...]:
        return (self.vx_mps, self.vy_mps, self.yaw_rate_radps)


TABLE_V_RANGES = CommandRanges(
    vx_mps=(-C.CMD_VX_MAX_MPS, C.CMD_VX_MAX_MPS),
    vy_mps=(-C.CMD_VY_MAX_MPS, C.CMD_VY_MAX_MPS),
    yaw_rate_radps=(-C.CMD_YAW_RATE_MAX_RADPS, C.CMD_YAW_RATE_MAX_RADPS),
)


def _axis(commands: Mapping, key: str) -> tuple[float, float]:
    limit = TABLE_V[key]
    if key not in commands:
        return (-limit, limit)
    value = commands[key]
    try:
        low, high = (float(v) for v in value)
    except (TypeError, ValueError):
        raise RangeError(f"commands.{key} must be [low, high], got {value!r}") from None
    if not low <= 0.0 <= high:
        raise RangeError(f"commands.{key} [{low:g}, {high:g}] does not contain 0 (no way to stop)")
    return (max(low, -limit), min(high, limit))


def ranges_from_metadata(metadata: Mapping, source: str = "bundle") -> CommandRanges:
    """The bundle's trained ranges clipped to Table V; Table V when the bundle has no record."""
    commands: object = metadata
    for key in ("training", "config", "env", "commands"):
        commands = commands.get(key) if isinstance(commands, Mapping) else None
    if commands is None:
        return TABLE_V_RANGES
    if not isinstance(commands, Mapping):
        raise RangeError(f"training.config.env.commands must be a mapping, got {type(commands).__name__}")
    min_planar = float(commands.get("zero_below_mps", 0.0))
    if not min_planar >= 0.0:
        raise RangeError(f"commands.zero_below_mps must be >= 0, got {min_planar}")
    return CommandRanges(
        vx_mps=_axis(commands, "lin_vel_x_mps"),
        vy_mps=_axis(commands, "lin_vel_y_mps"),
        yaw_rate_radps=_axis(commands, "yaw_rate_radps"),
        min_planar_mps=min_planar,
        source=source,
    )


def load_ranges(policy_dir: str | Path | None = None) -> CommandRanges:
    """Ranges of the bundle in policy_dir (None or '': the shipped one), checked by load_bundle.

    Raises RangeError (one line) for a bundle that can't be loaded or has a bad record.
    """
    from solo12_policy.bundle import BundleError, load_bundle
    from solo12_policy.shipped_policy import default_policy_dir

    path = Path(policy_dir) if policy_dir else default_policy_dir()
    try:
        bundle = load_bundle(path)
    except BundleError as exc:
        raise RangeError(f"cannot read policy bundle {path}: {exc}") from None
    return ranges_from_metadata(bundle.metadata, source=str(path))
