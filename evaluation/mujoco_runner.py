"""Table IV attempts in MuJoCo: every attempt of a row as one env of one batch, on the course.

Reuses the training sidecar's pieces so the policy sees in evaluation exactly what it saw in
training: the SOLO12 MuJoCo model with the training's collision geometry (primitives) on the
course's ground (the floor plane for a level course without boxes, else the course's physics
heightfield and its boxes, the treads, walls and decks with vertical faces, via
solo12_terrain_classifier.engines.add_course_to_mjspec), the rollout backend (training.backend:
PD position actuators, `decimation` physics steps per policy step), the observation builder of
the training env (training.env.build_batch_observation over solo12_policy.obs_spec), the
shared height-map sampler on the course's sampled field and the shared action -> joint target
step (solo12_policy.action_spec.targets_from_action with the bundle's action clip): policy_step.
No observation noise, pushes or friction randomisation: the paper's evaluation measures the
policy, not the noise.

An attempt starts from its plan's start pose at the spawn height with the nominal joint pose,
as a training episode does, and is scored by evaluation.scoring at 100 Hz. With stand_s > 0 the
policy first holds a stand there at a zero command for that long, and the attempt clock starts
after it: the start a robot gets on the stack, where the bridge stands it up and the policy
runs at a zero command before walk. A policy that walks when commanded from its first step can
still fail to start from a stand (a still stance it never leaves); stand_s shows that. The batch
stops once every attempt's outcome is final (success, fall, base contact, off course, stuck) or
the time limit has passed. Base contact is the training's termination signal, the contact sensor on
base_link (training.backend StepResult.base_contact: any physics step of the policy step): the
base touching the ground, a wall, a riser or a box. A diverged simulation (NaN state) counts as
a fall; that env is put back at its start so the batch goes on.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
from solo12_description import constants as C
from solo12_description import mujoco_model
from solo12_policy.action_spec import ActionTargets, targets_from_action
from solo12_policy.bundle import PolicyBundle
from solo12_terrain_classifier.courses import Course
from solo12_terrain_classifier.engines import add_course_to_mjspec
from solo12_terrain_classifier.heightmap import HeightMapSampler

from evaluation.protocol import AttemptPlan, dropped_off_course, goal_of, heading_commands, left_course
from evaluation.results import AttemptRecord, RowResult
from evaluation.scoring import Trajectory, score_attempt, score_if_decided
from training.backend import MujocoRolloutBackend, StepResult, add_contact_sensors, disable_self_collisions
from training.env import build_batch_observation
from training.kinematics import quat_wxyz_to_rpy
from training.tasks import EnvConfig

ENV_DEFAULTS = EnvConfig()
DECIDE_EVERY_STEPS = 50  # check for final outcomes every 0.5 s of simulated time
LEVEL_TOLERANCE_M = 1e-9
TERRAIN_GEOM = "terrain"


def is_level_at_zero(course: Course) -> bool:
    low, high = course.field.height_range_m
    return abs(low) < LEVEL_TOLERANCE_M and abs(high) < LEVEL_TOLERANCE_M


def build_course_backend(course: Course, num_envs: int, nthread: int = 2) -> MujocoRolloutBackend:
    """The training model (EnvConfig().collision_model: primitives) on the course's ground, as a
    rollout backend.

    A level course at z = 0 without boxes gets the model's floor plane, the ground the flat task
    trains on; any other course its physics ground (engines.add_course_to_mjspec: physics_field
    as an hfield plus the course's boxes: stair treads, obstacles, trench walls, bridge deck),
    every ground geom with the training's heightfield contact settings
    (mujoco_model.use_ground_contacts: the prisms of an hfield add tilted contacts per foot
    sphere that the plane has not). The height map and the scoring read course.field.
    """
    level = is_level_at_zero(course) and not course.boxes
    spec = mujoco_model.build_spec(
        floor=level, timestep_s=ENV_DEFAULTS.physics_dt_s, collision_model=ENV_DEFAULTS.collision_model
    )
    if not level:
        add_course_to_mjspec(spec, course, name=TERRAIN_GEOM)
    add_contact_sensors(spec)
    model = spec.compile()
    disable_self_collisions(model)
    decimation = int(round(C.POLICY_DT_S / ENV_DEFAULTS.physics_dt_s))
    return MujocoRolloutBackend([model], num_envs, decimation, nthread)


def start_states(course: Course, plans: list[AttemptPlan]) -> tuple[np.ndarray, np.ndarray]:
    """(N, 19) qpos and (N, 18) qvel: spawn height above the terrain, nominal joints, at rest."""
    n = len(plans)
    pose = np.array([p.start_pose for p in plans], dtype=np.float64)
    qpos = np.zeros((n, 19))
    qpos[:, :2] = pose[:, :2]
    qpos[:, 2] = course.field.height_at(pose[:, 0], pose[:, 1]) + C.SPAWN_HEIGHT_M
    qpos[:, 3] = np.cos(pose[:, 2] / 2)  # w x y z, yaw only
    qpos[:, 6] = np.sin(pose[:, 2] / 2)
    qpos[:, 7:] = C.NOMINAL_JOINT_POS
    return qpos, np.zeros((n, 18))


class _Recorder:
    """Per-attempt base samples at the policy rate, as scoring.Trajectory."""

    def __init__(self, n: int, max_steps: int) -> None:
        self.t = np.zeros(max_steps + 1)
        self.xy = np.zeros((max_steps + 1, n, 2))
        self.height = np.zeros((max_steps + 1, n))
        self.roll = np.zeros((max_steps + 1, n))
        self.pitch = np.zeros((max_steps + 1, n))
        self.fall = np.zeros((max_steps + 1, n), dtype=bool)
        self.left = np.zeros((max_steps + 1, n), dtype=bool)
        self.contact = np.zeros((max_steps + 1, n), dtype=bool)
        self.count = 0

    def add(self, t_s, xy, height, roll, pitch, fall, left, contact) -> None:
        k = self.count
        self.t[k], self.xy[k], self.height[k], self.roll[k], self.pitch[k] = t_s, xy, height, roll, pitch
        self.fall[k], self.left[k], self.contact[k] = fall, left, contact
        self.count += 1

    def trajectory(self, i: int) -> Trajectory:
        k = self.count
        return Trajectory(
            self.t[:k].copy(),
            self.xy[:k, i].copy(),
            self.height[:k, i].copy(),
            self.roll[:k, i].copy(),
            self.pitch[:k, i].copy(),
            external_fall=np.maximum.accumulate(self.fall[:k, i]),  # once fallen, fallen
            left_course=self.left[:k, i].copy(),
            base_contact=self.contact[:k, i].copy(),
        )


def policy_step(
    bundle: PolicyBundle,
    res: StepResult,
    commands: np.ndarray,
    last_actions: np.ndarray,
    sampler: HeightMapSampler | None,
) -> ActionTargets:
    """One policy step of the batch as the training env takes it: heights around each base (the
    shared sampler and yaw), the training observation, the bundle's action, the joint targets."""
    heights = None
    if sampler is not None:
        heights = sampler.sample_around(res.qpos[:, :2], res.qpos[:, 3:7], quat_order="wxyz")
    obs = build_batch_observation(res, commands, last_actions, heights, bundle.term_names)
    return targets_from_action(bundle.act(obs), bundle.action_clip)


def run_row_mujoco(
    bundle: PolicyBundle,
    course: Course,
    plans: list[AttemptPlan],
    row: str,
    nthread: int = 2,
    max_time_s: float | None = None,
    stand_s: float = 0.0,
) -> RowResult:
    """All attempts of one row, batched; max_time_s caps the course's time limit (tests);
    stand_s: seconds of policy steps at a zero command before the attempt clock starts."""
    if not (stand_s >= 0.0 and np.isfinite(stand_s)):
        raise ValueError(f"stand_s must be a finite number >= 0, got {stand_s!r}")
    started = time.monotonic()
    goal = goal_of(course)
    limit_s = goal.time_limit_s if max_time_s is None else min(goal.time_limit_s, max_time_s)
    n = len(plans)
    sampler = HeightMapSampler(course.field) if "heights" in bundle.term_names else None
    backend = build_course_backend(course, n, nthread)
    try:
        qpos0, qvel0 = start_states(course, plans)
        backend.set_state(np.arange(n), qpos0, qvel0)
        res = backend.step(np.tile(C.NOMINAL_JOINT_POS, (n, 1)))  # first state, as the training env
        actions = np.zeros((n, C.NUM_JOINTS))
        for _ in range(int(round(stand_s / C.POLICY_DT_S))):
            actions, q_target = policy_step(bundle, res, np.zeros((n, 3)), actions, sampler)
            res = backend.step(q_target)
        max_steps = int(round(limit_s / C.POLICY_DT_S))
        recorder = _Recorder(n, max_steps)
        diverged = np.zeros(n, dtype=bool)
        decided: list = [None] * n
        for step in range(max_steps + 1):
            diverged |= _restart_diverged(backend, res, qpos0, qvel0)
            rpy = quat_wxyz_to_rpy(res.qpos[:, 3:7])
            xy = res.qpos[:, :2]
            height = res.qpos[:, 2] - course.field.height_at(xy[:, 0], xy[:, 1])
            fall = diverged | dropped_off_course(course, res.qpos[:, :3])
            left = left_course(course, res.qpos[:, :3])
            contact = res.base_contact & ~diverged  # a restarted env's sensor is from before the restart
            recorder.add(step * C.POLICY_DT_S, xy, height, rpy[:, 0], rpy[:, 1], fall, left, contact)
            if step % DECIDE_EVERY_STEPS == 0 and step > 0:
                for i in range(n):
                    if decided[i] is None:
                        decided[i] = score_if_decided(recorder.trajectory(i), goal)
                if all(d is not None for d in decided):
                    break
            if step == max_steps:
                break
            cmd = heading_commands(course, plans, xy, rpy[:, 2])
            actions, q_target = policy_step(bundle, res, cmd, actions, sampler)
            res = backend.step(q_target)
    finally:
        backend.close()
    results = RowResult(row, course.name, "mujoco", wall_s=0.0)
    for i, plan in enumerate(plans):
        trajectory = recorder.trajectory(i)
        scored = score_attempt(trajectory, replace(goal, time_limit_s=limit_s))
        results.attempts.append(AttemptRecord(plan, scored))
    results.wall_s = time.monotonic() - started
    return results


def _restart_diverged(
    backend: MujocoRolloutBackend, res: StepResult, qpos0: np.ndarray, qvel0: np.ndarray
) -> np.ndarray:
    """Envs whose state went non-finite: back to their start (so the batch stays finite)."""
    bad = ~(np.all(np.isfinite(res.qpos), axis=1) & np.all(np.isfinite(res.qvel), axis=1))
    if np.any(bad):
        ids = np.flatnonzero(bad)
        backend.set_state(ids, qpos0[ids], qvel0[ids])
        res.qpos[ids], res.qvel[ids] = qpos0[ids], qvel0[ids]
        res.base_lin_vel_local_mps[ids] = 0.0
        res.base_gyro_radps[ids] = 0.0
    return bad
