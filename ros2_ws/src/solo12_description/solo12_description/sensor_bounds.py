"""Physical bounds on what SOLO12's state estimate and height map can say (ROS-free).

A finite value beyond them is a spoofed or broken input, not a measurement: odom x = 1e9 or
a height map of 1e9 m passes every finiteness check, but no SOLO12 is ever there. The
consumers (policy_node through policy_runtime, the demo's metrics) reject such an input with
the reason these functions return and fall back to what they do for a stale one.

The bounds are loose on purpose, several times what the robot can do, so a real fall or a
fast step never trips them:
- base position |x|, |y| <= 1 km (farther than any course, lab or tether) and |z| <= 100 m;
- base speed <= 5 m/s: five times the fastest command of the shipped bundles (1 m/s), more
  than twice a free fall from standing height (about 2.2 m/s);
- terrain heights within 100 m of the odom origin, like the base, and within 5 m of the base
  height: the map covers 1.6 m x 1.0 m around the base, and the courses' largest steps are
  the 2 m drop beside a bridge and 0.8 m trench walls.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

POSITION_XY_BOUND_M = 1000.0
POSITION_Z_BOUND_M = 100.0
BASE_SPEED_BOUND_MPS = 5.0
TERRAIN_TO_BASE_BOUND_M = 5.0


def odom_violation(position_m: Sequence[float], lin_vel_mps: Sequence[float]) -> str:
    """'' when a finite odom position (m) and linear velocity (m/s) are physical, else why not."""
    x, y, z = (float(v) for v in position_m)
    if max(abs(x), abs(y)) > POSITION_XY_BOUND_M or abs(z) > POSITION_Z_BOUND_M:
        return (
            f"position ({x:.4g}, {y:.4g}, {z:.4g}) m beyond +-{POSITION_XY_BOUND_M:g} m (x, y), "
            f"+-{POSITION_Z_BOUND_M:g} m (z)"
        )
    speed = float(np.linalg.norm(np.asarray(lin_vel_mps, dtype=np.float64)))
    if speed > BASE_SPEED_BOUND_MPS:
        return f"speed {speed:.4g} m/s beyond {BASE_SPEED_BOUND_MPS:g} m/s"
    return ""


def heights_violation(heights_m: np.ndarray, base_z_m: float | None = None) -> str:
    """'' when finite terrain heights (m, odom frame) are physical for a base at base_z_m, else why not.

    base_z_m None (no odom yet): the bound about the odom origin only.
    """
    heights = np.asarray(heights_m, dtype=np.float64).reshape(-1)
    checks = [(np.abs(heights) > POSITION_Z_BOUND_M, f"beyond +-{POSITION_Z_BOUND_M:g} m")]
    if base_z_m is not None:
        checks.append(
            (
                np.abs(heights - base_z_m) > TERRAIN_TO_BASE_BOUND_M,
                f"more than {TERRAIN_TO_BASE_BOUND_M:g} m from the base height {base_z_m:.3g} m",
            )
        )
    for bad, what in checks:
        index = np.flatnonzero(bad)
        if index.size:
            first = int(index[0])
            return f"{index.size} heights {what} (first {heights[first]:.4g} m at index {first})"
    return ""
