"""Velocity commands per paper Table V, with heading mode, and corridor commands on narrow terrain.

In heading mode the yaw-rate command is a P law on the heading error (legged_gym), so the policy
learns both to turn on command and to hold a heading; a share of envs gets a direct yaw-rate
command instead. Small planar commands are zeroed, and a share of envs gets no planar command at
all, so standing still and turning in place are practised too (uniform Table V draws alone zero the
planar command of ~4 % of envs).

Envs on trench and bridge tiles face one of the eight radial corridors (their spawn yaw, quantised
to 45 degrees) and are sent forward along it: heading mode, vx in corridor_vx_mps, no sideways
command. Their heading target aims at the corridor's axis corridor_lookahead_m ahead
(`corridor_heading_target`), the way the Table IV evaluator steers along a course line
(evaluation/protocol.py), so a robot off the axis is steered back to the middle. With random
Table V commands only ~11 % of them pointed within 10 degrees of the corridor and almost none
entered one; with the corridor's heading alone, robots that drifted 0.1 m off the axis on the
hub hit the corridor's mouth with the base.

A share of the envs on stair and obstacle tiles (forward_on_climb_probability) is sent forward
the same way, along the heading they spawned with (no steering: any line out of the tile centre
climbs). The rest keep Table V commands, so turning and sideways walking on steps stay practised.

The commands live where the env's arrays do (numpy, or torch on the physics device); the draws
always come from the host's numpy Generator, and only the resampled rows cross to the device.
"""

from dataclasses import dataclass

import numpy as np
from solo12_description import constants as C
from solo12_description.arrays import namespace

from training.host_device import full, put_rows, zeros


@dataclass(frozen=True)
class CommandRanges:
    """Paper Table V."""

    lin_vel_x_mps: tuple[float, float] = (-C.CMD_VX_MAX_MPS, C.CMD_VX_MAX_MPS)
    lin_vel_y_mps: tuple[float, float] = (-C.CMD_VY_MAX_MPS, C.CMD_VY_MAX_MPS)
    yaw_rate_radps: tuple[float, float] = (-C.CMD_YAW_RATE_MAX_RADPS, C.CMD_YAW_RATE_MAX_RADPS)
    heading_rad: tuple[float, float] = (-np.pi, np.pi)
    resample_period_s: float = 10.0
    heading_mode_probability: float = 0.5
    heading_gain: float = 0.5  # yaw rate (rad/s) per rad of heading error
    zero_below_mps: float = 0.2  # planar commands with a smaller norm become 0
    turn_in_place_probability: float = 0.1  # planar command 0, yaw command kept
    corridor_vx_mps: tuple[float, float] = (0.3, 0.8)  # forward along a trench/bridge corridor
    corridor_lookahead_m: float = 1.0  # aim this far ahead on the corridor axis (the evaluator's)
    # Share of episodes on stair and obstacle tiles sent forward the way they spawned facing
    # (heading mode, vx in corridor_vx_mps, no sideways command): the Table IV courses climb
    # head-on, and random Table V draws spend most stair episodes going sideways or backwards.
    forward_on_climb_probability: float = 0.5


def wrap_to_pi(angle_rad: np.ndarray) -> np.ndarray:
    return (angle_rad + np.pi) % (2.0 * np.pi) - np.pi


def corridor_heading_target(
    axis_heading_rad: np.ndarray, lateral_offset_m: np.ndarray, lookahead_m: float
) -> np.ndarray:
    """Heading towards the point of the corridor axis lookahead_m ahead of a robot that stands
    lateral_offset_m to the left of the axis (negative: right). numpy or torch (on its device)."""
    xp = namespace(axis_heading_rad, lateral_offset_m)
    lookahead = xp.full_like(lateral_offset_m, lookahead_m)
    return wrap_to_pi(axis_heading_rad - xp.atan2(lateral_offset_m, lookahead))


class CommandSampler:
    """Holds (N, 3) commands [vx, vy, yaw rate] and the heading targets of heading-mode envs, numpy
    (device None) or torch tensors on `device`."""

    def __init__(
        self, num_envs: int, ranges: CommandRanges, rng: np.random.Generator, device: str | None = None
    ) -> None:
        self.ranges = ranges
        self.rng = rng
        self.commands = zeros((num_envs, 3), device)
        self.heading_target_rad = zeros((num_envs,), device)
        self.heading_mode = full((num_envs,), False, device, bool)

    def resample(self, env_ids: np.ndarray, forward_heading_rad: np.ndarray | None = None) -> None:
        """New commands for env_ids; forward_heading_rad (per env_id, NaN where there is none):
        those envs walk forward along that heading (a corridor's, or a climb's; module docstring)."""
        n = len(env_ids)
        if n == 0:
            return
        r = self.ranges
        vx = self.rng.uniform(*r.lin_vel_x_mps, n)
        vy = self.rng.uniform(*r.lin_vel_y_mps, n)
        small = np.hypot(vx, vy) < r.zero_below_mps
        small |= self.rng.random(n) < r.turn_in_place_probability
        vx[small] = 0.0
        vy[small] = 0.0
        yaw_rate = self.rng.uniform(*r.yaw_rate_radps, n)
        heading = self.rng.uniform(*r.heading_rad, n)
        heading_mode = self.rng.random(n) < r.heading_mode_probability
        if forward_heading_rad is not None:
            along = np.isfinite(forward_heading_rad)
            vx[along] = self.rng.uniform(*r.corridor_vx_mps, int(along.sum()))
            vy[along] = 0.0
            yaw_rate[along] = 0.0
            heading[along] = wrap_to_pi(forward_heading_rad[along])
            heading_mode[along] = True
        put_rows(self.commands, env_ids, np.stack([vx, vy, yaw_rate], axis=1))
        put_rows(self.heading_target_rad, env_ids, heading)
        put_rows(self.heading_mode, env_ids, heading_mode)

    def update_heading_yaw_rate(self, base_yaw_rad: np.ndarray) -> None:
        """Yaw-rate command of heading-mode envs from their heading error (every step)."""
        xp = namespace(self.commands)
        r = self.ranges
        err = wrap_to_pi(self.heading_target_rad - base_yaw_rad)
        yaw_rate = xp.clip(r.heading_gain * err, *r.yaw_rate_radps)
        self.commands[:, 2] = xp.where(self.heading_mode, yaw_rate, self.commands[:, 2])
