"""Domain randomisation: model variants (friction, optional base mass and PD gains) and pushes.

MjModels are shared between envs, so friction and mass are randomised as a handful of model
variants, each env drawing one at every reset (rollout takes one model per env). Pushes kick the
base velocity of every env at a fixed period (paper: every 15 s, up to 1 m/s).
"""

import copy
from dataclasses import dataclass

import mujoco
import numpy as np
from solo12_description import constants as C


@dataclass(frozen=True)
class RandomisationConfig:
    num_model_variants: int = 8
    friction_range: tuple[float, float] = (0.5, 1.25)
    added_base_mass_kg: tuple[float, float] = (0.0, 0.0)  # optional, e.g. (-0.1, 0.3)
    gain_scale_range: tuple[float, float] = (1.0, 1.0)  # optional Kp/Kd scale, e.g. (0.9, 1.1)
    push_period_s: float = 15.0
    max_push_mps: float = 1.0
    enabled: bool = True


def make_model_variants(
    base_model: mujoco.MjModel, cfg: RandomisationConfig, rng: np.random.Generator
) -> list[mujoco.MjModel]:
    """Copies of base_model with friction (and optionally base mass, PD gains) spread over the ranges."""
    if not cfg.enabled:
        return [base_model]
    n = max(1, cfg.num_model_variants)
    # Evenly spread frictions (shuffled pairing with mass/gains) cover the range with few variants.
    frictions = np.linspace(*cfg.friction_range, n)
    masses = rng.uniform(*cfg.added_base_mass_kg, n)
    gains = rng.uniform(*cfg.gain_scale_range, n)
    base_id = base_model.body(C.BASE_LINK).id
    variants = []
    for i in range(n):
        m = copy.copy(base_model)
        # MuJoCo combines the two geoms' frictions by max: set every geom so the pair gets it.
        m.geom_friction[:, 0] = frictions[i]
        m.body_mass[base_id] = base_model.body_mass[base_id] + masses[i]
        kp = C.KP_NM_PER_RAD * gains[i]
        kd = C.KD_NM_S_PER_RAD * gains[i]
        # Position actuator: force = gain * ctrl + bias1 * q + bias2 * dq.
        m.actuator_gainprm[:, 0] = kp
        m.actuator_biasprm[:, 1] = -kp
        m.actuator_biasprm[:, 2] = -kd
        variants.append(m)
    return variants


class PushSchedule:
    """Random horizontal base-velocity kicks for every env each `push_period_s`."""

    def __init__(self, cfg: RandomisationConfig, policy_dt_s: float, rng: np.random.Generator) -> None:
        self.period_steps = max(1, int(round(cfg.push_period_s / policy_dt_s)))
        self.max_push_mps = cfg.max_push_mps
        self.enabled = cfg.enabled and cfg.max_push_mps > 0.0
        self.rng = rng

    def due(self, episode_step: np.ndarray) -> np.ndarray:
        """Env ids whose episode step is a positive multiple of the push period."""
        if not self.enabled:
            return np.zeros(0, dtype=np.int64)
        return np.nonzero((episode_step > 0) & (episode_step % self.period_steps == 0))[0]

    def sample(self, n: int) -> np.ndarray:
        """(n, 3) world-frame velocity kicks, horizontal, each component within +-max_push_mps."""
        kick = np.zeros((n, 3))
        kick[:, :2] = self.rng.uniform(-self.max_push_mps, self.max_push_mps, (n, 2))
        return kick
