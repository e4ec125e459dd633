"""The PD law, once, for the bridge, the sim node, the hardware adapter and training.

tau = clip(kp * (q_ref - q) + kd * (dq_ref - dq) + tau_ff, -limit, +limit)

On SOLO12 the motor drivers run this at 10 kHz from references and gains; in
simulation it runs at every physics step. Works on single robots (shape (12,))
and batches (shape (N, 12)) alike; gains may be scalars or per joint.
"""

import numpy as np

from solo12_description import constants as C


def pd_torque(
    q: np.ndarray,
    dq: np.ndarray,
    q_ref: np.ndarray,
    dq_ref: np.ndarray | float = 0.0,
    kp: np.ndarray | float = C.KP_NM_PER_RAD,
    kd: np.ndarray | float = C.KD_NM_S_PER_RAD,
    tau_ff: np.ndarray | float = 0.0,
    torque_limit_nm: float = C.TORQUE_LIMIT_NM,
) -> np.ndarray:
    """Joint torques (N m) of the PD law, saturated at +-torque_limit_nm."""
    tau = kp * (q_ref - q) + kd * (dq_ref - dq) + tau_ff
    return np.clip(tau, -torque_limit_nm, torque_limit_nm)
