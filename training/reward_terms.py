"""Named, pure reward terms of the paper's code (sandorfelber/legged_gym, solo.py), one value per env.

Each term reads a RewardState (arrays filled once per step by the env) and returns an (N,) array
>= 0. `reward_*` terms get positive scales, `cost_*` terms negative ones (training/config/
rewards.yaml). No term changes any state: air time, last targets and contacts are updated by the
env, once per step, whether or not a term is switched on. The terrain gating of the paper's code
(e.g. foot clearance off in trench) is not inside the terms: it is the per-class scale table.
The arrays are numpy (float64, the CPU backend) or torch tensors on the physics device (MuJoCo
Warp); each term is written once against their array namespace, `s.xp`.
"""

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from solo12_description import constants as C
from solo12_description.arrays import constant, float_dtype, namespace

TRACKING_SIGMA = 0.25  # (m/s)^2 and (rad/s)^2, legged_gym tracking_sigma
FOOT_HEIGHT_TARGET_M = 0.08
BASE_HEIGHT_TARGET_M = C.NOMINAL_BASE_HEIGHT_M
TRENCH_ROLL_TARGET_RAD = 0.2
BRIDGE_ROLL_TARGET_RAD = 0.2  # paper's code: one sign, as written there
# Friction model of the SOLO12 drivetrain used by the paper's power-loss term.
COULOMB_FRICTION_NM = 0.0477
VISCOUS_FRICTION_NM_S = 0.000135
JOULE_LOSS_CONSTANT = 4.81  # N m^2 / W: P_joule = tau^2 / K


@dataclass
class RewardState:
    """What the reward terms read, (N, ...) arrays in SI units, base frame unless named _world."""

    base_lin_vel_mps: np.ndarray  # (N, 3) base frame
    base_ang_vel_radps: np.ndarray  # (N, 3) base frame
    roll_rad: np.ndarray  # (N,)
    pitch_rad: np.ndarray  # (N,)
    base_height_m: np.ndarray  # (N,) above the terrain under the base
    commands: np.ndarray  # (N, 3) vx (m/s), vy (m/s), yaw rate (rad/s)
    joint_pos_rad: np.ndarray  # (N, 12)
    joint_vel_radps: np.ndarray  # (N, 12)
    torques_nm: np.ndarray  # (N, 12) applied in the last physics step
    q_target_rad: np.ndarray  # (N, 12) joint targets of this step
    last_q_target_rad: np.ndarray  # (N, 12) of the previous step
    last_last_q_target_rad: np.ndarray  # (N, 12) two steps back
    foot_height_m: np.ndarray  # (N, 4) foot sole above the terrain under it
    foot_vel_xy_world_mps: np.ndarray  # (N, 4, 2)
    foot_contact: np.ndarray  # (N, 4) bool, filtered (this or last step)
    thigh_contact: np.ndarray  # (N, 4) bool
    foot_stumble: np.ndarray  # (N, 4) bool, net contact force mostly horizontal (backend.stumbling)
    terminated: np.ndarray  # (N,) bool, ended by a fall (not by a time-out)
    touchdown_air_time_s: np.ndarray  # (N, 4) swing time of feet that touched down this step, else 0

    @property
    def xp(self):
        """The array namespace of the state (numpy, or torch on the physics device)."""
        return namespace(self.commands)

    def count(self, flags: np.ndarray) -> np.ndarray:
        """(N, k) bool -> (N,) how many are set, as floats of the state's dtype."""
        xp = self.xp
        return xp.astype(xp.sum(flags, axis=1), float_dtype(xp, self.commands))


def reward_tracking_lin_vel(s: RewardState) -> np.ndarray:
    xp = s.xp
    err = xp.sum(xp.square(s.commands[:, :2] - s.base_lin_vel_mps[:, :2]), axis=1)
    return xp.exp(-err / TRACKING_SIGMA)


def reward_tracking_ang_vel(s: RewardState) -> np.ndarray:
    xp = s.xp
    err = xp.square(s.commands[:, 2] - s.base_ang_vel_radps[:, 2])
    return xp.exp(-err / TRACKING_SIGMA)


def _foot_speed_mps(s: RewardState) -> np.ndarray:
    xp = s.xp
    return xp.sqrt(xp.sum(xp.square(s.foot_vel_xy_world_mps), axis=2))  # (N, 4)


def cost_foot_clearance(s: RewardState) -> np.ndarray:
    """Swing feet away from the target height, weighted by their horizontal speed."""
    xp = s.xp
    height_err = xp.square(s.foot_height_m - FOOT_HEIGHT_TARGET_M)
    return xp.sum(height_err * _foot_speed_mps(s), axis=1)


def cost_foot_clearance_tunnel_bridge(s: RewardState) -> np.ndarray:
    """Same measure; its own term so trench/bridge tables weight it apart (paper: -5 vs -25)."""
    return cost_foot_clearance(s)


def cost_foot_slip(s: RewardState) -> np.ndarray:
    xp = s.xp
    return xp.sum(s.foot_contact * xp.square(_foot_speed_mps(s)), axis=1)


def cost_pitch(s: RewardState) -> np.ndarray:
    return s.xp.square(s.pitch_rad)


def cost_roll(s: RewardState) -> np.ndarray:
    return s.xp.square(s.roll_rad)


def reward_roll_in_tunnel(s: RewardState) -> np.ndarray:
    """Leaning about 0.2 rad (either side) helps the legs fit a narrow trench."""
    xp = s.xp
    return xp.exp(-xp.abs(xp.abs(s.roll_rad) - TRENCH_ROLL_TARGET_RAD))


def reward_roll_on_bridge(s: RewardState) -> np.ndarray:
    """The paper code's active bridge term, exp(-|roll - 0.2|) (scale +0.3): a slight lean on a
    narrow path. Its older roll^2 (commented out there) paid the robot for rolling off the edge."""
    xp = s.xp
    return xp.exp(-xp.abs(s.roll_rad - BRIDGE_ROLL_TARGET_RAD))


def cost_vel_z(s: RewardState) -> np.ndarray:
    return s.xp.square(s.base_lin_vel_mps[:, 2])


def cost_joint_pose(s: RewardState) -> np.ndarray:
    xp = s.xp
    return xp.sum(xp.square(s.joint_pos_rad - constant(C.NOMINAL_JOINT_POS, s.joint_pos_rad)), axis=1)


def cost_power_loss(s: RewardState) -> np.ndarray:
    """Friction power plus Joule losses of the motors (W)."""
    xp = s.xp
    dq = s.joint_vel_radps
    tau_friction = COULOMB_FRICTION_NM * xp.sign(dq) + VISCOUS_FRICTION_NM_S * dq
    friction_power = tau_friction * dq
    joule_power = xp.square(s.torques_nm + tau_friction) / JOULE_LOSS_CONSTANT
    return xp.sum(friction_power + joule_power, axis=1)


def cost_smoothness_1(s: RewardState) -> np.ndarray:
    xp = s.xp
    return xp.sum(xp.square(s.q_target_rad - s.last_q_target_rad), axis=1)


def cost_smoothness_2(s: RewardState) -> np.ndarray:
    xp = s.xp
    second_diff = s.q_target_rad - 2.0 * s.last_q_target_rad + s.last_last_q_target_rad
    return xp.sum(xp.square(second_diff), axis=1)


def cost_collision(s: RewardState) -> np.ndarray:
    return s.count(s.thigh_contact)


def cost_stumble(s: RewardState) -> np.ndarray:
    """Feet pushing into a vertical face (legged_gym's stumble term, per foot, not any-foot)."""
    return s.count(s.foot_stumble)


def cost_collision_tunnel(s: RewardState) -> np.ndarray:
    """Same count; own term so the trench table can soften it (paper: -0.02 vs -1)."""
    return cost_collision(s)


def cost_base_height(s: RewardState) -> np.ndarray:
    return s.xp.square(s.base_height_m - BASE_HEIGHT_TARGET_M)


def cost_termination(s: RewardState) -> np.ndarray:
    xp = s.xp
    return xp.astype(s.terminated, float_dtype(xp, s.commands))


def cost_torque_limits(s: RewardState) -> np.ndarray:
    xp = s.xp
    excess = xp.clip(xp.abs(s.torques_nm) - C.TORQUE_LIMIT_NM * C.SOFT_TORQUE_LIMIT, 0.0, None)
    return xp.exp(xp.sum(excess, axis=1)) - 1.0


def cost_torques(s: RewardState) -> np.ndarray:
    xp = s.xp
    return xp.sum(xp.square(s.torques_nm), axis=1)


def reward_lin_vel_x_in_tunnel_bridge(s: RewardState) -> np.ndarray:
    """Forward speed squared (paper code, scale 0 there): available to push through corridors."""
    return s.xp.square(s.base_lin_vel_mps[:, 0])


FEET_AIR_TIME_TARGET_S = 0.25  # swing time rewarded per touchdown, at most (SOLO12 steps ~2 Hz)
MOVING_COMMAND_MPS = 0.1


def reward_feet_air_time(s: RewardState) -> np.ndarray:
    """Swing time (capped) of each touchdown while a planar motion is commanded (legged_gym idea).

    Not in the paper code's set: it makes stepping emerge within a few hundred CPU iterations.
    Capped rather than shifted by the target so the term stays >= 0.
    """
    xp = s.xp
    planar = s.commands[:, :2]
    moving = xp.sqrt(xp.sum(planar * planar, axis=1)) > MOVING_COMMAND_MPS  # np.linalg.norm's own sum
    per_foot = xp.clip(s.touchdown_air_time_s, None, FEET_AIR_TIME_TARGET_S)  # min(t, target)
    return xp.sum(per_foot, axis=1) * moving


TermFn = Callable[[RewardState], np.ndarray]

REWARD_TERMS: dict[str, TermFn] = {
    fn.__name__: fn
    for fn in (
        reward_tracking_lin_vel,
        reward_tracking_ang_vel,
        cost_foot_clearance,
        cost_foot_clearance_tunnel_bridge,
        cost_foot_slip,
        cost_pitch,
        cost_roll,
        reward_roll_in_tunnel,
        reward_roll_on_bridge,
        cost_vel_z,
        cost_joint_pose,
        cost_power_loss,
        cost_smoothness_1,
        cost_smoothness_2,
        cost_collision,
        cost_collision_tunnel,
        cost_base_height,
        cost_termination,
        cost_torque_limits,
        cost_torques,
        reward_lin_vel_x_in_tunnel_bridge,
        reward_feet_air_time,
        cost_stumble,
    )
}
