"""Typed, frozen task configs: env settings apart from PPO settings; unknown overrides fail.

Tasks: flat, rough, adaptive, and the ablations baseline (no height map, no adaptive rewards) and
heightmap (height map, no adaptive rewards); each of these three also as <task>_stumble, with a
cost on feet pushing into vertical faces; and the adaptive_clearance experiment. The PPO
settings are cheaper than the paper's on the CPU tasks (measured with `make bench-train`, see
`PPO_CPU` below); `PPO_PAPER` keeps the paper's.
"""

import dataclasses
from dataclasses import dataclass, field

from solo12_policy import obs_spec

from training.commands import CommandRanges
from training.randomisation import RandomisationConfig
from training.rewards import PenaltyCurriculum

BASELINE_TERMS = obs_spec.BASELINE_OBS_TERMS  # 48 values
FULL_TERMS = obs_spec.FULL_OBS_TERMS  # 741 values


@dataclass(frozen=True)
class EnvConfig:
    num_envs: int = 1024
    physics_dt_s: float = 0.005
    decimation: int = 2  # 100 Hz policy
    episode_length_s: float = 20.0
    nthread: int = 2
    obs_terms: tuple[str, ...] = BASELINE_TERMS
    terrain: str = "flat"  # terrain_curriculum.TERRAIN_KINDS: "flat", "level_hfield", "matrix" (10 x 20)
    # Share of the envs per terrain type of the matrix ((type, share), ...); None: evenly over the
    # 20 columns, the paper's (so a type's share is its column share, TYPE_PROPORTIONS).
    terrain_env_shares: tuple[tuple[str, float], ...] | None = None
    # Robot collision geometry (solo12_description.mujoco_model.COLLISION_MODELS). Every task trains
    # on primitives, the shank capsule and foot sphere the PyBullet model of the nodes collides
    # with: against a heightfield the meshes cost ~20x a plane, and on the plane they still double
    # the physics (the mesh shanks brush the ground while walking; 1024 envs, the shipped flat
    # actor: 39 vs 20 ms per step, `make bench-train ARGS="--collision-model meshes"`). The flat
    # bundle trained on primitives walks on the meshes too (eval_mujoco scores every bundle on the
    # plane against the meshes).
    collision_model: str = "primitives"
    # Physics engine (training/env.py PHYSICS_BACKENDS): "mujoco" (CPU, mujoco.rollout) or "warp"
    # (MuJoCo Warp on physics_device, "cuda:0" or Warp's "cpu"; elliptic friction cones, one
    # terrain model for every env: training/warp_backend.py).
    physics_backend: str = "mujoco"
    physics_device: str = "cpu"
    adaptive_rewards: bool = False
    reward_overrides: tuple[tuple[str, float], ...] = ()
    # Per-class changes on top of rewards.yaml's class tables ((class, ((term, scale), ...)), ...);
    # they matter only with adaptive_rewards (without, every class uses the default table).
    class_reward_overrides: tuple[tuple[str, tuple[tuple[str, float], ...]], ...] = ()
    penalty_curriculum: PenaltyCurriculum = PenaltyCurriculum()
    commands: CommandRanges = CommandRanges()
    randomisation: RandomisationConfig = RandomisationConfig()
    obs_noise: bool = True
    class_noise_probability: float = 0.05  # paper Table III classification noise
    clip_actions: float = 10.0
    terminate_roll_rad: float = 2.0
    seed: int = 1


# Paper PPO (the paper's code, sandorfelber/legged_gym legged_gym/envs/solo12/solo12_config.py):
# actor and critic [512, 256, 128] ELU, 5 epochs x 4 minibatches, lr 5e-4 adaptive (KL 0.01).
PPO_PAPER = {
    "num_steps_per_env": 24,
    "save_interval": 50,
    "obs_groups": {"actor": ["policy"], "critic": ["policy"]},
    "algorithm": {
        "class_name": "PPO",
        "num_learning_epochs": 5,
        "num_mini_batches": 4,
        "clip_param": 0.2,
        "gamma": 0.99,
        "lam": 0.95,
        "value_loss_coef": 1.0,
        "entropy_coef": 0.01,
        "learning_rate": 5e-4,
        "max_grad_norm": 1.0,
        "schedule": "adaptive",
        "desired_kl": 0.01,
        "use_clipped_value_loss": True,
    },
    "actor": {
        "class_name": "MLPModel",
        "hidden_dims": [512, 256, 128],
        "activation": "elu",
        "obs_normalization": True,
        "distribution_cfg": {"class_name": "GaussianDistribution", "init_std": 1.0, "std_type": "scalar"},
    },
    "critic": {
        "class_name": "MLPModel",
        "hidden_dims": [512, 256, 128],
        "activation": "elu",
        "obs_normalization": True,
    },
}


def _ppo_cpu(actor_dims: list[int], critic_dims: list[int], epochs: int, minibatches: int) -> dict:
    cfg = {k: (dict(v) if isinstance(v, dict) else v) for k, v in PPO_PAPER.items()}
    cfg["algorithm"] = dict(PPO_PAPER["algorithm"], num_learning_epochs=epochs, num_mini_batches=minibatches)
    cfg["actor"] = dict(PPO_PAPER["actor"], hidden_dims=actor_dims)
    cfg["critic"] = dict(PPO_PAPER["critic"], hidden_dims=critic_dims)
    return cfg


# CPU choice: the update of the paper's nets over a 24,576-sample batch takes several seconds on
# 2 cores, more than the collection. Smaller nets and fewer passes keep learning time below the
# collection time (figures in the report of `make bench-train`).
PPO_CPU = _ppo_cpu([128, 128, 64], [128, 128, 64], epochs=4, minibatches=4)
# Half the paper's entropy bonus: with 1024 envs the first flat run's action std grew 1.0 -> 1.3
# in 50 iterations while the linear tracking did not improve.
PPO_CPU["algorithm"]["entropy_coef"] = 0.005


@dataclass(frozen=True)
class TaskConfig:
    name: str
    env: EnvConfig
    ppo: dict = field(default_factory=lambda: PPO_CPU)
    iterations: int = 1500
    description: str = ""


# Feet air time on in every CPU task (the flat seed of the terrain tasks learned its gait with it),
# so the ablations differ only in the height map and the adaptive tables.
AIR_TIME_ON = (("reward_feet_air_time", 2.0),)


# Share of the envs per terrain type on the matrix tasks (from adaptive iteration 3600). The paper
# spreads envs evenly over the columns (trench 25 %, bridge 15 %, 10 % each for the rest). At 3550
# (`python -m training.terrain_report`, 50-iteration windows over iterations 2750-3550), trench and
# bridge envs moved up on 93-99 % of their episodes at the top rows, while discrete-obstacle envs
# fell in 56-67 % of theirs and stayed on row ~3.6, and the obstacle rows are what Table IV still
# fails (MuJoCo planar_obstacles 70 %, all_but_inclines 50 %: every failure a trip on a 4 cm box).
# So obstacles get 30 % of the envs, trench/bridge keep 25 % together, stepping stones (not in
# Table IV; they sink into the 0.05 m grid) 5 %.
MATRIX_ENV_SHARES = (
    ("smooth_slope", 0.10),
    ("rough_slope", 0.10),
    ("stairs_up", 0.10),
    ("stairs_down", 0.10),
    ("discrete_obstacles", 0.30),
    ("stepping_stones", 0.05),
    ("trench", 0.15),
    ("bridge", 0.10),
)


# The clearance experiment's tables: at adaptive 4450 the paper's clearance cost (-25) was -0.0018
# per step against +0.137 for velocity tracking, and the hind feet swung 2-5 cm high, under the
# courses' boxes (training/README.md, "What limits the PyBullet obstacles row").
CLEARANCE_ON_FACES = (
    ("rough", (("cost_foot_clearance", -150.0),)),
    ("stairs", (("cost_foot_clearance", -150.0),)),
)


# The stumble cost of the *_stumble tasks (policies/solo12_adaptive is adaptive_stumble), on every
# terrain class: a foot whose net contact force is mostly horizontal (training/backend.py,
# stumbling). `make eval-terrain` with adaptive 4450 flags it on 2.2 % of the steps on stairs up
# and 2.5 % on obstacles, 0.05 % or less on slopes, never on bridges. -10 is legged_gym's
# stumble-to-tracking proportion (-1 against 1) in this table's units (tracking 10).
STUMBLE_ON = (("cost_stumble", -10.0),)


def _task(name: str, iterations: int, description: str, ppo: dict = PPO_CPU, **env_kw) -> TaskConfig:
    return TaskConfig(
        name=name, env=EnvConfig(**env_kw), ppo=ppo, iterations=iterations, description=description
    )


TASKS: dict[str, TaskConfig] = {
    "flat": _task(
        "flat",
        300,
        "Flat ground, no height map (48 obs). Penalty curriculum shortened for the CPU budget: "
        "penalties x 0 before iteration 30, full by 230; feet air-time reward on.",
        penalty_curriculum=PenaltyCurriculum(start_iteration=30, ramp_iterations=200),
        reward_overrides=AIR_TIME_ON,
    ),
    "rough": _task(
        "rough",
        3000,
        "Terrain matrix with curriculum, height map, default reward table everywhere.",
        obs_terms=FULL_TERMS,
        reward_overrides=AIR_TIME_ON,
        terrain="matrix",
        terrain_env_shares=MATRIX_ENV_SHARES,
        penalty_curriculum=PenaltyCurriculum(start_iteration=100, ramp_iterations=1500),
    ),
    "adaptive": _task(
        "adaptive",
        5000,
        "Paper setting: terrain matrix, height map, per-class reward tables from the classifier.",
        obs_terms=FULL_TERMS,
        reward_overrides=AIR_TIME_ON,
        terrain="matrix",
        terrain_env_shares=MATRIX_ENV_SHARES,
        adaptive_rewards=True,
    ),
    "adaptive_clearance": _task(
        "adaptive_clearance",
        5000,
        "Experiment (issue 13): adaptive, with the foot-clearance cost 6x on rough and stairs ground, "
        "where PyBullet stops feet at vertical faces (training/README.md).",
        obs_terms=FULL_TERMS,
        reward_overrides=AIR_TIME_ON,
        class_reward_overrides=CLEARANCE_ON_FACES,
        terrain="matrix",
        terrain_env_shares=MATRIX_ENV_SHARES,
        adaptive_rewards=True,
    ),
    "baseline": _task(
        "baseline",
        5000,
        "Ablation: terrain matrix, no height map, no adaptive rewards.",
        reward_overrides=AIR_TIME_ON,
        terrain="matrix",
        terrain_env_shares=MATRIX_ENV_SHARES,
    ),
    "heightmap": _task(
        "heightmap",
        5000,
        "Ablation: terrain matrix, height map, no adaptive rewards.",
        obs_terms=FULL_TERMS,
        reward_overrides=AIR_TIME_ON,
        terrain="matrix",
        terrain_env_shares=MATRIX_ENV_SHARES,
    ),
}


def _with_stumble(name: str) -> TaskConfig:
    """Task `name` with the stumble cost. adaptive_stumble is the shipped adaptive bundle's last
    leg (adaptive 4450 -> 4950); the ablations get the same leg so that they stay comparable."""
    task = TASKS[name]
    env = dataclasses.replace(task.env, reward_overrides=task.env.reward_overrides + STUMBLE_ON)
    description = (
        f"{task.description} With a cost on feet pushing into vertical faces, where PyBullet stops "
        "feet that MuJoCo lets slide up (issue 13, training/README.md)."
    )
    return dataclasses.replace(task, name=name + "_stumble", env=env, description=description)


TASKS.update({name + "_stumble": _with_stumble(name) for name in ("adaptive", "heightmap", "baseline")})


def get_task(name: str, **env_overrides) -> TaskConfig:
    """Task by name; env_overrides replace EnvConfig fields (unknown names raise TypeError)."""
    if name not in TASKS:
        raise KeyError(f"unknown task {name!r}; tasks are {sorted(TASKS)}")
    task = TASKS[name]
    if env_overrides:
        task = dataclasses.replace(task, env=dataclasses.replace(task.env, **env_overrides))
    return task
