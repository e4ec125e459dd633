"""SOLO12 vectorised env (rsl_rl VecEnv): commands, pushes, rewards, terminations, observations.

One policy step = `decimation` physics steps of the backend with the joint targets of
solo12_policy.action_spec.targets_from_action (clip bound cfg.clip_actions, the bound the exported
bundle records) held; the position actuators run the PD law every physics step.
Observations come from the shared solo12_policy.obs_spec builder (the policy node uses the same),
heights from the shared sampler, terrain classes from the shared classifier. Terminations (base
contact, |roll| > 2 rad) are kept apart from time-outs (extras["time_outs"]) so PPO bootstraps.

Where the arrays live follows the backend (PhysicsBackend.torch_device): with the CPU backend the
per-step bookkeeping is numpy on the host, as it always was; with MuJoCo Warp it is torch on the
physics device, the same formulas (solo12_description.arrays), and `env.device` is that device,
so rsl_rl keeps its storage there. The host keeps, in numpy: the episode counters (so it knows
without asking the device which envs time out, resample commands or get pushed), the RNG and the
draws of resets, commands, pushes and class noise (their rows go to the device, training/
host_device.py), and the terrain curriculum with its episode figures. The terrain matrix's
lookups, height-map sampler and classifier run on the device (terrain_curriculum.MatrixTerrain).
Per step the host sends the time-out flags (N bools, without waiting) and reads back, in one
(rows, N) float32 read (the one wait for the step's physics and bookkeeping, `_read_step`), which
envs are done and which of them fell, and on the terrain matrix the base x y, the planar commands,
the classifier's ids and the stumble flags; and whether the observations are finite (1 bool,
obs_spec's check). Resets send the rows of their envs.
"""

import contextlib
from dataclasses import dataclass

import mujoco
import numpy as np
import torch
from rsl_rl.env import VecEnv
from solo12_description import constants as C
from solo12_description import mujoco_model
from solo12_description.arrays import constant, float_dtype, namespace
from solo12_policy import obs_spec
from solo12_policy.action_spec import check_action_clip, targets_from_action
from solo12_terrain_classifier.classes import CLASS_ID, CLASS_OF_TYPE, TERRAIN_CLASSES
from tensordict import TensorDict

from training.backend import (
    MujocoRolloutBackend,
    PhysicsBackend,
    StepResult,
    add_contact_sensors,
    disable_self_collisions,
)
from training.commands import CommandSampler, corridor_heading_target
from training.host_device import StagedUpload, from_host, full, ids_on, put_rows, to_host, to_torch, zeros
from training.kinematics import quat_wxyz_to_rpy, rotate_world_to_base
from training.randomisation import PushSchedule, make_model_variants
from training.reward_terms import RewardState
from training.rewards import RewardManager, load_scale_tables
from training.tasks import EnvConfig
from training.terrain_curriculum import TerrainCurriculum, make_terrain
from training.terrain_diagnostics import EpisodeTracker, episode_values

FOOT_CONTACT_FORCE_N = 1.0
PHYSICS_BACKENDS = ("mujoco", "warp")  # EnvConfig.physics_backend


@dataclass(frozen=True)
class FinishedEpisodes:
    """Terrain episodes that ended in one step, before their envs were reset (for evaluators)."""

    env_ids: np.ndarray
    types: np.ndarray  # tile type names
    moved_up: np.ndarray
    moved_down: np.ndarray
    fell: np.ndarray  # terminated (base contact, roll), not timed out
    figures: dict[str, np.ndarray]  # terrain_diagnostics.EpisodeTracker.finish()


class Solo12Env(VecEnv):
    def __init__(self, cfg: EnvConfig, backend: PhysicsBackend | None = None, device: str = "cpu") -> None:
        self.cfg = cfg
        check_action_clip(cfg.clip_actions)  # the bound the bundle will record: refuse a bad one now
        self.device = device
        self.num_envs = cfg.num_envs
        self.num_actions = C.NUM_JOINTS
        self.dt_s = cfg.physics_dt_s * cfg.decimation
        self.max_episode_length = int(round(cfg.episode_length_s / self.dt_s))
        self.rng = np.random.default_rng(cfg.seed)
        self.terrain = make_terrain(cfg.terrain, self.rng)
        shares = dict(cfg.terrain_env_shares) if cfg.terrain_env_shares is not None else None
        self.curriculum = TerrainCurriculum(
            self.terrain, cfg.num_envs, self.rng, cfg.episode_length_s, env_shares=shares
        )
        if backend is None:
            backend = self._make_backend(cfg)
        self.backend = backend
        # None: numpy bookkeeping on the host (CPU backend); else the torch device of the physics.
        self.array_device: str | None = getattr(backend, "torch_device", None)
        if self.array_device is not None:
            self.device = self.array_device  # rsl_rl keeps its storage where the env's tensors are
        dev = self.array_device
        # CPU MuJoCo: one model per terrain family, each env on its family's; Warp: one for all.
        self._per_env_family = not getattr(backend, "one_model_for_all_envs", False)
        families = len(self.terrain.model_families) if self._per_env_family else 1
        self.variants_per_family = max(1, len(getattr(backend, "models", [None])) // families)
        self.commands = CommandSampler(cfg.num_envs, cfg.commands, self.rng, dev)
        self.resample_steps = max(1, int(round(cfg.commands.resample_period_s / self.dt_s)))
        self.pushes = PushSchedule(cfg.randomisation, self.dt_s, self.rng)
        tables = load_scale_tables(
            overrides=dict(cfg.reward_overrides),
            class_overrides={cls: dict(diff) for cls, diff in cfg.class_reward_overrides},
        )
        self.rewards = RewardManager(tables, self.dt_s, cfg.penalty_curriculum, adaptive=cfg.adaptive_rewards)
        self.obs_terms = tuple(cfg.obs_terms)
        self.uses_heights = "heights" in self.obs_terms
        self.num_obs = obs_spec.obs_size(self.obs_terms)
        n = cfg.num_envs
        self._episode_step = np.zeros(n, dtype=np.int64)
        # Steps since the reset: the runner's random first episode lengths shift _episode_step only.
        self._lived_steps = np.zeros(n, dtype=np.int64)
        self.actions = zeros((n, C.NUM_JOINTS), dev)
        self.q_target = from_host(np.tile(C.NOMINAL_JOINT_POS, (n, 1)), dev)
        self.last_q_target = self.q_target.copy() if dev is None else self.q_target.clone()
        self.last_last_q_target = self.q_target.copy() if dev is None else self.q_target.clone()
        self.last_foot_contact = zeros((n, 4), dev, bool)
        self.feet_air_time_s = zeros((n, 4), dev)
        self.class_ids = full((n,), CLASS_ID["flat"], dev, int)
        if dev is not None:
            self._upload_timed_out = StagedUpload((n,), torch.bool, dev)
        # Observation noise: the host Generator for numpy, a generator of the device for tensors.
        self._noise_rng = self.rng if dev is None else torch.Generator(device=dev).manual_seed(cfg.seed)
        # Trench/bridge envs walk along the corridor they face (commands.py); NaN: free commands.
        self.corridor_heading_rad = np.full(n, np.nan)
        # The same axes and their tiles' centres as the env's arrays, for the per-step steering on
        # the env's device; written at the resets (only those rows cross).
        self._corridor_axis_rad = full((n,), np.nan, dev)
        self._corridor_centre_xy_m = zeros((n, 2), dev)
        # A share of stair/obstacle envs walks forward along its spawn heading; NaN: free commands.
        self.climb_heading_rad = np.full(n, np.nan)
        self.episodes = EpisodeTracker(n)
        self.finished: FinishedEpisodes | None = None  # terrain episodes that ended in the last step
        if self.curriculum.enabled:
            column_types = self.terrain.matrix.tile_types[0]
            self._own_class_of_column = np.array([CLASS_ID[CLASS_OF_TYPE[t]] for t in column_types])
        self.last_step: StepResult | None = None
        self.extras: dict = {}
        self._start_all_episodes()

    # --- VecEnv -----------------------------------------------------------------------------------

    @property
    def episode_length_buf(self) -> torch.Tensor:
        """Steps into the episode per env (a view of the env's own counter)."""
        return torch.from_numpy(self._episode_step)

    @episode_length_buf.setter
    def episode_length_buf(self, value: torch.Tensor) -> None:
        # OnPolicyRunner.learn(init_at_random_ep_len=True) assigns random lengths here, so that
        # time-outs and command resampling of the envs do not happen all in the same step.
        self._episode_step[:] = np.asarray(value.cpu().numpy(), dtype=np.int64)

    def get_observations(self) -> TensorDict:
        return self._obs

    def set_iteration(self, iteration: int) -> None:
        """Learning iteration, for the penalty curriculum (the runner hook calls this)."""
        self.rewards.iteration = iteration

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        with self._device_scope():
            return self._step(actions)

    def _step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        if self.array_device is None:
            a = actions.detach().cpu().numpy().astype(np.float64)
        else:
            a = actions.detach().to(self.array_device, self.q_target.dtype)
        xp = namespace(a)
        # A NaN action (never expected) must not reach the physics: hold the nominal pose instead.
        a = xp.nan_to_num(a, nan=0.0, posinf=0.0, neginf=0.0)
        self.last_last_q_target[:] = self.last_q_target
        self.last_q_target[:] = self.q_target
        self.actions, self.q_target = targets_from_action(a, self.cfg.clip_actions)
        res = self.backend.step(self.q_target)
        self.last_step = res
        self._episode_step += 1
        self._lived_steps += 1

        rpy = quat_wxyz_to_rpy(res.qpos[:, 3:7])
        self._steer_along_corridors(res.qpos[:, :2])
        self.commands.update_heading_yaw_rate(rpy[:, 2])
        finite = xp.all(xp.isfinite(res.qpos), axis=1) & xp.all(xp.isfinite(res.qvel), axis=1)
        terminated = res.base_contact | (xp.abs(rpy[:, 0]) > self.cfg.terminate_roll_rad) | ~finite
        # Leaving the terrain is cut like a time-out: bootstrapped, not penalised. The episode
        # counters are the host's: only their verdict goes to the device.
        timed_out = self._episode_step >= self.max_episode_length
        if self.array_device is not None:
            timed_out = self._upload_timed_out(timed_out)
        time_out = timed_out | self.terrain.off_field(res.qpos[:, :2])
        done = terminated | time_out

        foot_contact = res.foot_force_n > FOOT_CONTACT_FORCE_N
        # Air time, once per step here (never inside a reward term): a foot's swing time is
        # reported on the step it touches down, then reset.
        filtered_contact = foot_contact | self.last_foot_contact
        self.feet_air_time_s += self.dt_s
        touchdown = filtered_contact & (self.feet_air_time_s > self.dt_s)
        touchdown_air_time = xp.where(touchdown, self.feet_air_time_s, 0.0)
        self.feet_air_time_s = xp.where(filtered_contact, 0.0, self.feet_air_time_s)
        terrain_z = self.terrain.height_at(res.qpos[:, :2])
        foot_ground = self.terrain.height_at(res.foot_pos_world_m[:, :, :2].reshape(-1, 2)).reshape(-1, 4)
        state = RewardState(
            base_lin_vel_mps=res.base_lin_vel_local_mps,
            base_ang_vel_radps=res.base_gyro_radps,
            roll_rad=rpy[:, 0],
            pitch_rad=rpy[:, 1],
            base_height_m=res.qpos[:, 2] - terrain_z,
            commands=self.commands.commands,
            joint_pos_rad=res.qpos[:, 7:],
            joint_vel_radps=res.qvel[:, 6:],
            torques_nm=res.joint_torque_nm,
            q_target_rad=self.q_target,
            last_q_target_rad=self.last_q_target,
            last_last_q_target_rad=self.last_last_q_target,
            foot_height_m=res.foot_pos_world_m[:, :, 2] - C.FOOT_RADIUS_M - foot_ground,
            foot_vel_xy_world_mps=res.foot_vel_world_mps[:, :, :2],
            foot_contact=filtered_contact,
            thigh_contact=res.thigh_contact,
            foot_stumble=res.foot_stumble,
            terminated=terminated,
            touchdown_air_time_s=touchdown_air_time,
        )
        self.last_foot_contact = foot_contact
        heights = self._heights(res) if (self.uses_heights or self.cfg.adaptive_rewards) else None
        raw_class_ids = self.terrain.classify(heights) if heights is not None else None
        if self.cfg.adaptive_rewards and raw_class_ids is not None:
            self.class_ids = self._with_class_noise(raw_class_ids)
        reward, per_term = self.rewards.compute(state, self.class_ids)
        stumbling = xp.any(res.foot_stumble, axis=1)

        if self.array_device is None:
            log = {f"Episode_Reward/{k}": float(v.mean()) for k, v in per_term.items()}
        else:  # on the device one reduction for all the terms, not a kernel each
            means = xp.mean(xp.stack(list(per_term.values()), axis=1), axis=0)
            log = {f"Episode_Reward/{k}": means[i] for i, k in enumerate(per_term)}
        log["Metrics/terminated_frac"] = self._mean(xp.astype(terminated, float_dtype(xp, a)))
        log["Metrics/lin_vel_err_mps"] = self._mean(
            xp.abs(self.commands.commands[:, :2] - res.base_lin_vel_local_mps[:, :2])
        )
        log["Metrics/yaw_err_radps"] = self._mean(
            xp.abs(self.commands.commands[:, 2] - res.base_gyro_radps[:, 2])
        )
        log["Curriculum/penalty_factor"] = self.rewards.curriculum.factor(self.rewards.iteration)
        # The one read of the device per step (it waits for the step's physics and bookkeeping).
        host = self._read_step(done, terminated, res, raw_class_ids, stumbling)
        done_ids = np.nonzero(host["done"])[0]
        if self.curriculum.enabled:
            self._observe_terrain_episodes(host)
        self.finished = None
        if len(done_ids):
            if self.curriculum.enabled:
                log.update(self._finish_terrain_episodes(done_ids, host))
            self._reset_envs(done_ids)

        # Command resampling and pushes for envs still running.
        resample = np.nonzero((self._episode_step > 0) & (self._episode_step % self.resample_steps == 0))[0]
        self._resample_commands(resample)
        push_ids = self.pushes.due(self._episode_step)
        if len(push_ids):
            self.backend.add_base_velocity(push_ids, self.pushes.sample(len(push_ids)))

        if heights is not None and len(done_ids):
            # Reset envs moved to their spawn point: re-sample only their rows (sampling all
            # 1024 maps twice per step cost ~20 % of a terrain-task step).
            heights[ids_on(done_ids, heights)] = self._heights(self.last_step, done_ids)
        self._obs = self._observe(heights)
        self.extras = {"time_outs": to_torch(time_out & ~terminated), "log": log}
        rew = to_torch(xp.astype(reward, xp.float32))
        return self._obs, rew, to_torch(xp.astype(done, xp.int64)), self.extras

    def _mean(self, values: np.ndarray) -> float | torch.Tensor:
        """A logged mean: a float on the host, a 0-d tensor on the device (rsl_rl averages the
        steps' values at the end of the iteration, so no step waits for it)."""
        xp = namespace(values)
        return float(values.mean()) if self.array_device is None else xp.mean(values)

    def state_dict(self) -> dict:
        """What a checkpoint needs besides PPO's: the curriculum's tiles and the env's RNGs."""
        state = {"curriculum": self.curriculum.state_dict(), "rng": self.rng.bit_generator.state}
        if self.array_device is not None:
            state["noise_rng"] = self._noise_rng.get_state()  # the device's observation noise
        return state

    def load_state_dict(self, state: dict) -> int:
        """Restore state_dict() (of a checkpoint) and start every env's episode on its tile; returns
        how many envs moved to another terrain type to meet this run's env shares (0: an exact
        resume)."""
        self.curriculum.load_state_dict(state["curriculum"])
        self.rng.bit_generator.state = state["rng"]
        if self.array_device is not None and "noise_rng" in state:  # a checkpoint of a device run
            self._noise_rng.set_state(state["noise_rng"].cpu())
        moved = self.curriculum.rebalance()
        self._start_all_episodes()
        return moved

    def restart_on_tiles(self, levels: np.ndarray, cols: np.ndarray) -> None:
        """Every env starts a new episode on matrix tile (levels[i], cols[i]) (evaluation)."""
        if not self.curriculum.enabled:
            raise ValueError(f"restart_on_tiles needs the terrain matrix, not terrain {self.cfg.terrain!r}")
        levels, cols = np.asarray(levels), np.asarray(cols)
        if levels.shape != (self.num_envs,) or cols.shape != (self.num_envs,):
            raise ValueError(f"need one tile per env: {self.num_envs} levels and cols")
        rows, columns = self.terrain.rows, self.terrain.cols
        if not (np.all((levels >= 0) & (levels < rows)) and np.all((cols >= 0) & (cols < columns))):
            raise ValueError(f"tiles outside the {rows} x {columns} matrix")
        self.curriculum.levels[:] = levels
        self.curriculum.cols[:] = cols
        self._start_all_episodes()

    def _make_backend(self, cfg: EnvConfig) -> PhysicsBackend:
        """The physics of cfg.physics_backend, each model with its friction/mass variants."""
        if cfg.physics_backend not in PHYSICS_BACKENDS:
            raise ValueError(f"physics_backend {cfg.physics_backend!r}: expected one of {PHYSICS_BACKENDS}")
        warp = cfg.physics_backend == "warp"
        if not warp and cfg.physics_device != "cpu":
            raise ValueError(f"physics_device {cfg.physics_device!r}: the mujoco backend runs on the CPU")

        def compiled(family: str | None) -> mujoco.MjModel:
            spec = mujoco_model.build_spec(
                floor=self.terrain.has_plane,
                timestep_s=cfg.physics_dt_s,
                collision_model=cfg.collision_model,
                friction_model="elliptic" if warp else "noslip",
            )
            if family is None:
                self.terrain.attach_union_to_spec(spec)
            else:
                self.terrain.attach_to_spec(spec, family)
            add_contact_sensors(spec)
            model = spec.compile()
            disable_self_collisions(model)
            return model

        if warp:
            from training.warp_backend import MujocoWarpBackend  # warp only where it is asked for

            variants = make_model_variants(compiled(None), cfg.randomisation, self.rng)
            return MujocoWarpBackend(variants, cfg.num_envs, cfg.decimation, device=cfg.physics_device)
        # One model per terrain model family (the static boxes of discrete-obstacle tiles are
        # only in their envs' models), each with its friction variants.
        variants = []
        for family in self.terrain.model_families:
            variants += make_model_variants(compiled(family), cfg.randomisation, self.rng)
        return MujocoRolloutBackend(variants, cfg.num_envs, cfg.decimation, cfg.nthread)

    def close(self) -> None:
        self.backend.close()

    # --- internals --------------------------------------------------------------------------------

    def _device_scope(self) -> contextlib.AbstractContextManager:
        """Inference mode around every change of the env's tensors on the device: rsl_rl steps the
        env in inference mode, and a tensor made there may be changed in place only there."""
        return torch.inference_mode() if self.array_device is not None else contextlib.nullcontext()

    def _start_all_episodes(self) -> None:
        with self._device_scope():
            self._reset_envs(np.arange(self.num_envs))
            self.last_step = self.backend.step(self.q_target)
            self._obs = self._observe()

    def _steer_along_corridors(self, base_xy_m) -> None:
        """Heading targets of trench/bridge envs: back to their corridor's axis (commands.py),
        computed where the env's arrays are (nothing is read back from the device)."""
        if not np.isfinite(self.corridor_heading_rad).any():  # the host knows who has a corridor
            return
        axis = self._corridor_axis_rad
        xp = namespace(axis)
        offset = base_xy_m - self._corridor_centre_xy_m
        lateral = -xp.sin(axis) * offset[:, 0] + xp.cos(axis) * offset[:, 1]
        target = corridor_heading_target(axis, lateral, self.cfg.commands.corridor_lookahead_m)
        heading = self.commands.heading_target_rad
        heading[...] = xp.where(xp.isfinite(axis), target, heading)  # NaN axis: free commands

    def _read_step(
        self, done, terminated, res: StepResult, raw_class_ids, stumbling
    ) -> dict[str, np.ndarray]:
        """What the host needs of the step: done and fell flags, and on the terrain matrix the base
        x y, the planar commands, the classifier's ids (before class noise; absent without height
        maps) and the stumble flags, for the curriculum and the episode figures. numpy: the arrays
        themselves; on the device one (rows, N) float32 read (class ids are small integers, exact)."""
        values = {"done": done, "fell": terminated}
        if self.curriculum.enabled:
            values.update(base_x=res.qpos[:, 0], base_y=res.qpos[:, 1], stumbling=stumbling)
            values.update(command_x=self.commands.commands[:, 0], command_y=self.commands.commands[:, 1])
            if raw_class_ids is not None:
                values["class_id"] = raw_class_ids
        if self.array_device is None:
            return values
        xp = namespace(done)
        rows = to_host(xp.stack([xp.astype(v, xp.float32) for v in values.values()]))
        host = dict(zip(values, rows, strict=True))
        for key in ("done", "fell", "stumbling"):
            if key in host:
                host[key] = host[key] != 0
        if "class_id" in host:
            host["class_id"] = host["class_id"].astype(np.int64)
        return host

    def _observe_terrain_episodes(self, host: dict[str, np.ndarray]) -> None:
        """Host bookkeeping of the terrain episodes (numpy, (N,) vectors): radius from the tile
        centre, ground label under the base, classifier label, stumbles."""
        base_xy = np.stack([host["base_x"], host["base_y"]], axis=1)
        own_class = self._own_class_of_column[self.curriculum.cols]
        own_label = host["class_id"] == own_class if "class_id" in host else None
        on_own_ground = self.terrain.label_at(base_xy) == own_class
        all_ids = np.arange(self.num_envs)
        radius = np.linalg.norm(base_xy - self.curriculum.tile_centres(all_ids), axis=1)
        self.episodes.observe(radius, on_own_ground, own_label, host["stumbling"])

    def _finish_terrain_episodes(self, done_ids: np.ndarray, host: dict[str, np.ndarray]) -> dict:
        """Curriculum verdicts on finished episodes, moves up/down, and their per-type log values."""
        cur = self.curriculum
        fell = host["fell"][done_ids]
        # A time-out is judged by the time the episode lasted (the runner shortens first episodes
        # at random); a fall by the whole episode it cut short, as legged_gym judges every episode.
        elapsed_s = np.where(fell, self.cfg.episode_length_s, self._lived_steps[done_ids] * self.dt_s)
        base_xy = np.stack([host["base_x"][done_ids], host["base_y"][done_ids]], axis=1)
        commands = np.stack([host["command_x"][done_ids], host["command_y"][done_ids]], axis=1)
        moved_up, moved_down = cur.verdicts(cur.spawn_xy_m[done_ids], base_xy, commands, elapsed_s)
        types = cur.types_of(done_ids)
        log = {"Curriculum/terrain_level": cur.update(done_ids, base_xy, commands, elapsed_s)}
        for kind, level in cur.mean_level_by_type().items():
            log[f"Terrain/{kind}/level"] = level
        figures = self.episodes.finish(done_ids)
        self.finished = FinishedEpisodes(done_ids, types, moved_up, moved_down, fell, figures)
        values = episode_values(types, figures, moved_up, moved_down, fell)
        log.update({key: torch.from_numpy(v) for key, v in values.items()})
        return log

    def _reset_envs(self, env_ids: np.ndarray) -> None:
        """New episodes for env_ids: drawn on the host, their rows written to the backend and to
        the env's arrays (on the device: only these rows cross)."""
        n = len(env_ids)
        xy, yaw = self.curriculum.spawn(env_ids)
        narrow = self.curriculum.on_narrow_tile(env_ids)
        self.corridor_heading_rad[env_ids] = np.where(narrow, yaw, np.nan)
        put_rows(self._corridor_axis_rad, env_ids, self.corridor_heading_rad[env_ids])
        corridor_ids = env_ids[narrow]
        if len(corridor_ids):
            put_rows(self._corridor_centre_xy_m, corridor_ids, self.curriculum.tile_centres(corridor_ids))
        forward = self.curriculum.on_climb_tile(env_ids)
        forward &= self.rng.random(n) < self.cfg.commands.forward_on_climb_probability
        self.climb_heading_rad[env_ids] = np.where(forward, yaw, np.nan)
        cur = self.curriculum
        kit_positions = self.terrain.kit_positions(cur.levels[env_ids], cur.cols[env_ids])
        if kit_positions is not None:
            self.backend.set_mocap_pos(env_ids, kit_positions)
        qpos = np.zeros((n, 19))
        qpos[:, :2] = xy
        qpos[:, 2] = self.terrain.height_at(xy) + C.SPAWN_HEIGHT_M
        qpos[:, 3] = np.cos(yaw / 2)
        qpos[:, 6] = np.sin(yaw / 2)
        qpos[:, 7:] = C.NOMINAL_JOINT_POS + self.rng.uniform(-0.1, 0.1, (n, C.NUM_JOINTS))
        qvel = np.zeros((n, 18))
        qvel[:, :3] = self.rng.uniform(-0.3, 0.3, (n, 3))
        self.backend.set_state(env_ids, qpos, qvel)
        per_family = self.variants_per_family
        if per_family > 1 or (self._per_env_family and len(self.terrain.model_families) > 1):
            family = self.terrain.families_of(self.curriculum.cols[env_ids]) if self._per_env_family else 0
            self.backend.set_model_variant(env_ids, family * per_family + self.rng.integers(0, per_family, n))
        self._episode_step[env_ids] = 0
        self._lived_steps[env_ids] = 0
        self.episodes.reset(env_ids)
        rows = ids_on(env_ids, self.q_target)
        nominal = constant(C.NOMINAL_JOINT_POS, self.q_target)
        self.actions[rows] = 0.0
        self.q_target[rows] = nominal
        self.last_q_target[rows] = nominal
        self.last_last_q_target[rows] = nominal
        self.last_foot_contact[rows] = False
        self.feet_air_time_s[rows] = 0.0
        self._resample_commands(env_ids)
        if self.last_step is not None:
            # Observations after a reset show the spawn state, not the fall that ended the episode.
            put_rows(self.last_step.qpos, env_ids, qpos)
            put_rows(self.last_step.qvel, env_ids, qvel)
            put_rows(
                self.last_step.base_lin_vel_local_mps,
                env_ids,
                rotate_world_to_base(qpos[:, 3:7], qvel[:, :3]),
            )
            self.last_step.base_gyro_radps[rows] = 0.0

    def _resample_commands(self, env_ids: np.ndarray) -> None:
        corridor = self.corridor_heading_rad[env_ids]
        self.commands.resample(
            env_ids, np.where(np.isfinite(corridor), corridor, self.climb_heading_rad[env_ids])
        )

    def _heights(self, res: StepResult, env_ids: np.ndarray | None = None) -> np.ndarray:
        qpos = res.qpos if env_ids is None else res.qpos[ids_on(env_ids, res.qpos)]
        return self.terrain.sample_height_map(qpos[:, :2], qpos[:, 3:7])

    def _with_class_noise(self, raw_class_ids: np.ndarray) -> np.ndarray:
        """Paper Table III: a share of envs gets a random class instead of the classifier's (drawn
        on the host, the noisy rows sent to the device)."""
        ids = raw_class_ids.copy() if isinstance(raw_class_ids, np.ndarray) else raw_class_ids.clone()
        noisy = self.rng.random(len(ids)) < self.cfg.class_noise_probability
        put_rows(ids, np.flatnonzero(noisy), self.rng.integers(0, len(TERRAIN_CLASSES), int(noisy.sum())))
        return ids

    def _observe(self, heights: np.ndarray | None = None) -> TensorDict:
        res = self.last_step
        if heights is None and self.uses_heights:
            heights = self._heights(res)
        obs = build_batch_observation(
            res, self.commands.commands, self.actions, heights if self.uses_heights else None, self.obs_terms
        )
        if self.cfg.obs_noise:
            obs = obs_spec.add_noise(obs, self._noise_rng, self.obs_terms)
        obs_t = (
            torch.from_numpy(np.ascontiguousarray(obs, dtype=np.float32))
            if isinstance(obs, np.ndarray)
            else obs
        )
        return TensorDict({"policy": obs_t}, batch_size=[self.num_envs])


def robot_state_from_step(res: StepResult) -> "obs_spec.RobotState":
    """The shared obs builder's state struct from a backend step (quaternion reordered to x y z w)."""
    quat_wxyz = res.qpos[:, 3:7]
    return obs_spec.RobotState(
        base_pos_m=res.qpos[:, :3],
        base_quat_xyzw=namespace(quat_wxyz).concat([quat_wxyz[:, 1:], quat_wxyz[:, :1]], axis=1),
        base_lin_vel_body_mps=res.base_lin_vel_local_mps,
        base_ang_vel_body_radps=res.base_gyro_radps,
        joint_pos_rad=res.qpos[:, 7:],
        joint_vel_radps=res.qvel[:, 6:],
    )


def build_batch_observation(
    res: StepResult,
    commands: np.ndarray,
    last_actions: np.ndarray,
    heights: np.ndarray | None,
    obs_terms: tuple[str, ...],
) -> np.ndarray:
    """(N, num_obs) float32 observations through obs_spec.build_observation."""
    return obs_spec.build_observation(robot_state_from_step(res), commands, last_actions, heights, obs_terms)
