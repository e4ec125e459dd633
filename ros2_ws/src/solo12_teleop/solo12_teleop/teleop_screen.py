"""What the keyboard teleop prints: the help block once, then one status line rewritten in place."""

from __future__ import annotations

import math

from solo12_teleop.command_ranges import CommandRanges
from solo12_teleop.key_mapper import BINDINGS, KeyTeleop, Vector


def _keys(keys: tuple[str, ...]) -> str:
    return " / ".join(keys)  # ASCII names ('up', 'space'): any terminal encoding prints them


def help_text(teleop: KeyTeleop, ranges: CommandRanges, rate_hz: float, domain_id: int) -> str:
    lines = [
        f"SOLO12 keyboard teleop: geometry_msgs/Twist on cmd_vel at {rate_hz:g} Hz, "
        f"ROS_DOMAIN_ID={domain_id}",
        f"command ranges from {ranges.source}: vx {ranges.vx_mps[0]:+.2f}..{ranges.vx_mps[1]:+.2f} m/s, "
        f"vy {ranges.vy_mps[0]:+.2f}..{ranges.vy_mps[1]:+.2f} m/s, "
        f"yaw {ranges.yaw_rate_radps[0]:+.2f}..{ranges.yaw_rate_radps[1]:+.2f} rad/s",
    ]
    for binding in BINDINGS:
        lines.append(f"  {_keys(binding.keys):<22} {binding.action}")
    if teleop.latch:
        lines.append("a motion key holds until space or another motion key (latch)")
    else:
        lines.append("hold a motion key to move; let go and the robot stops")
    return "\n".join(lines)


def _vector(v: Vector) -> str:
    return f"vx {v[0]:+.2f} vy {v[1]:+.2f} yaw {v[2]:+.2f}"


def status_text(
    sent: Vector, teleop: KeyTeleop, now_s: float, measured: Vector | None, bridge_state: str
) -> str:
    """sent: the Twist just published; measured: odom twist (base frame), None when odom is stale."""
    motion = teleop.motion(now_s)
    robot = _vector(measured) if measured is not None and all(map(math.isfinite, measured)) else "no odom"
    return (
        f"sent {_vector(sent)} [{motion.action if motion else 'stop'}] speed {teleop.speed:.0%} | "
        f"robot {robot} | bridge {bridge_state or '? (no pd_bridge/state)'}"
    )
