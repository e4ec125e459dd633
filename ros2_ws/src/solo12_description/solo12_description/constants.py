"""SOLO12 robot constants: the one place every package and training/ reads them.

Joint order is FL, FR, HL, HR, each HAA (hip abduction/adduction), HFE (hip
flexion/extension), KFE (knee flexion/extension): the order of the
example-robot-data URDF, the MuJoCo model, PyBullet, the policy's actions and
the ODRI motor mapping after remapping. Figures come from the paper's own code
(sandorfelber/legged_gym: legged_gym/envs/solo12/solo12_config.py; sandorfelber/quadruped-rl:
Params.py, config_solo12.yaml) and the ODRI SOLO12 demo configs; each is named where it is set.
"""

import numpy as np

LEGS = ("FL", "FR", "HL", "HR")
JOINT_KINDS = ("HAA", "HFE", "KFE")
JOINT_NAMES = tuple(f"{leg}_{kind}" for leg in LEGS for kind in JOINT_KINDS)
NUM_JOINTS = len(JOINT_NAMES)  # 12
FOOT_NAMES = tuple(f"{leg}_FOOT" for leg in LEGS)
# Links whose contact with the ground ends an episode (base) or is penalised
# (thighs), by URDF link name.
BASE_LINK = "base_link"
THIGH_LINKS = tuple(f"{leg}_UPPER_LEG" for leg in LEGS)
SHANK_LINKS = tuple(f"{leg}_LOWER_LEG" for leg in LEGS)

# Nominal standing pose q_init (rad), the centre of the policy's actions.
NOMINAL_JOINT_POS = np.array(
    [0.3, 0.9, -1.64, -0.3, 0.9, -1.64, 0.3, -0.9, 1.64, -0.3, -0.9, 1.64],
    dtype=np.float64,
)
NOMINAL_BASE_HEIGHT_M = 0.215  # base height the standing pose gives on flat ground
SPAWN_HEIGHT_M = 0.25

# PD gains the policy was trained with, on every joint.
KP_NM_PER_RAD = 3.0
KD_NM_S_PER_RAD = 0.2
# Gains of the stand-up phase (ODRI demos): stiffer, to lift the body from lying.
STANDUP_KP_NM_PER_RAD = 5.0
STANDUP_KD_NM_S_PER_RAD = 0.3
# Safety mode: zero position gain, pure damping.
SAFETY_KD_NM_S_PER_RAD = 0.2

ACTION_SCALE_RAD = 0.3  # q_target = q_init + ACTION_SCALE_RAD * action
POLICY_RATE_HZ = 100.0
POLICY_DT_S = 1.0 / POLICY_RATE_HZ

# Torque limit of the simulated actuators (paper code), and the hardware peak:
# 12 A x 0.025 Nm/A x gear 9 = 2.7 Nm.
TORQUE_LIMIT_NM = 1.9
HARDWARE_PEAK_TORQUE_NM = 2.7
SOFT_TORQUE_LIMIT = 0.85  # fraction of TORQUE_LIMIT_NM above which a penalty applies
MAX_JOINT_VELOCITY_RAD_S = 80.0
MOTOR_CURRENT_LIMIT_A = 12.0
MOTOR_TORQUE_CONSTANT_NM_PER_A = 0.025
GEAR_RATIO = 9.0

# Joint position limits (rad) per joint kind, from the ODRI SOLO12 demo
# configs; the URDF's +-10 rad are placeholders.
_LIMIT_BY_KIND = {"HAA": 1.2, "HFE": 2.0, "KFE": 3.1}
JOINT_LOWER_LIMITS = np.array([-_LIMIT_BY_KIND[n[-3:]] for n in JOINT_NAMES])
JOINT_UPPER_LIMITS = np.array([_LIMIT_BY_KIND[n[-3:]] for n in JOINT_NAMES])

# Reflected rotor inertia (kg m^2): rotor 6.0e-6 kg m^2 x gear 9^2. It matters
# for a robot this light: without it the shanks (30 g) chatter under PD.
ARMATURE_KG_M2 = 6.0e-6 * GEAR_RATIO**2
# Viscous joint friction (N m s / rad) seen on the SOLO12 drivetrain.
JOINT_DAMPING_NM_S_PER_RAD = 0.0
JOINT_FRICTION_LOSS_NM = 0.0

FOOT_RADIUS_M = 0.016
TOTAL_MASS_KG = 2.5  # what the URDF sums to; checked by the tests

GRAVITY_M_S2 = 9.81


def joint_index(name: str) -> int:
    """Index of a joint in JOINT_NAMES, with a clear error for a wrong name."""
    try:
        return JOINT_NAMES.index(name)
    except ValueError:
        raise KeyError(f"unknown SOLO12 joint {name!r}; expected one of {JOINT_NAMES}") from None


# Height map around the base, yaw-aligned (paper Table II; legged_gym
# measured_points): 33 points along x (forward) x 21 along y (left), flattened
# with y fastest: index = ix * 21 + iy.
HEIGHT_MAP_X_M = np.round(np.linspace(-0.8, 0.8, 33), 6)
HEIGHT_MAP_Y_M = np.round(np.linspace(-0.5, 0.5, 21), 6)
HEIGHT_MAP_SHAPE = (len(HEIGHT_MAP_X_M), len(HEIGHT_MAP_Y_M))  # (33, 21)
HEIGHT_MAP_SIZE = HEIGHT_MAP_SHAPE[0] * HEIGHT_MAP_SHAPE[1]  # 693

# Command ranges of paper Table V: what the policy was trained to track and
# what the policy node clips /cmd_vel to.
CMD_VX_MAX_MPS = 1.0
CMD_VY_MAX_MPS = 0.8
CMD_YAW_RATE_MAX_RADPS = 0.65
CMD_HEADING_MAX_RAD = 3.14
