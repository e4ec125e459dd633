"""Training, the policy node and the MuJoCo evaluator agree: same state -> same observation and targets.

One policy, exported from the training env's config (training.export, so the bundle's action clip
is the env's), runs three ways on the same robot states:

- the training env (training.env.Solo12Env on rough-slope tiles of the terrain matrix, the
  741-value observation);
- PolicyRuntime, the policy node's ROS-free core, fed what the node's subscriptions would carry
  in that state: joint_states by name (in a different order), imu (x y z w), odom, and the height
  map heightmap_node would publish (the sampler at the odom pose, through the topic's codec);
- the MuJoCo evaluator's policy step (evaluation.mujoco_runner.policy_step).

Every step must give the same observation and the same joint targets; from the second step on the
observation carries the previous (clipped) action. The policy's actions exceed the clip on some
joints and not on others, so a changed clip, scale or nominal pose in any one path fails here.
"""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest
import torch
from solo12_description import constants as C
from solo12_policy.bundle import load_bundle
from solo12_policy.policy_runtime import PolicyRuntime
from solo12_terrain_classifier.height_map_msg import decode_height_map_image, fill_height_map_image

from evaluation import mujoco_runner
from training.env import Solo12Env
from training.export import export_actor
from training.randomisation import RandomisationConfig
from training.tasks import get_task

CLIP = 0.8  # not the default 10: a path that ignores the bundle's clip shows
NUM_ENVS = 2
STEPS = 4
# The node's single-observation inference and the env's batched one round differently in float32
# (~1e-6 on an action); a changed clip, scale or nominal pose moves a target by far more.
ATOL = 1e-5


class RecordingPolicy:
    """The bundle, keeping the observations it is asked to act on (as the node's policy object)."""

    def __init__(self, bundle) -> None:
        self.bundle = bundle
        self.term_names = bundle.term_names
        self.action_clip = bundle.action_clip
        self.observations: list[np.ndarray] = []

    def act(self, obs: np.ndarray) -> np.ndarray:
        self.observations.append(np.array(obs))
        return self.bundle.act(obs)


def random_actor(obs_size: int, seed: int = 0) -> SimpleNamespace:
    """An rsl_rl-shaped actor (mlp, obs_normalizer) of random weights; actions of about +-1."""
    torch.manual_seed(seed)
    mlp = torch.nn.Sequential(torch.nn.Linear(obs_size, 32), torch.nn.ELU(), torch.nn.Linear(32, 12))
    with torch.no_grad():
        mlp[2].weight.mul_(30.0)
    return SimpleNamespace(mlp=mlp, obs_normalizer=torch.nn.Identity())


@pytest.fixture(scope="module")
def env_and_bundle(tmp_path_factory):
    cfg = dataclasses.replace(
        get_task("adaptive").env,
        num_envs=NUM_ENVS,
        nthread=1,
        obs_noise=False,
        randomisation=RandomisationConfig(enabled=False, max_push_mps=0.0),
        clip_actions=CLIP,
    )
    env = Solo12Env(cfg)
    # Rough slopes: the ground around the robot is uneven, so a height map turned by a wrong yaw
    # differs (by 3-7 cm here) where on a level spawn area it would not.
    rough = np.flatnonzero(env.terrain.matrix.tile_types[0] == "rough_slope")[:NUM_ENVS]
    env.restart_on_tiles(np.full(NUM_ENVS, 5), rough)
    directory = tmp_path_factory.mktemp("parity") / "bundle"
    bundle = load_bundle(export_actor(random_actor(env.num_obs), directory, cfg, {"task": "parity"}))
    yield env, bundle
    env.close()


def feed_as_the_node_would(
    rt: PolicyRuntime, sampler, res, i: int, command: np.ndarray, now_s: float
) -> None:
    """What policy_node's callbacks hand the runtime when robot i is in state `res`."""
    names = C.JOINT_NAMES[::-1]  # a driver may list the joints in any order; the node maps by name
    rt.on_joint_state(names, res.qpos[i, 7:][::-1], res.qvel[i, 6:][::-1], stamp=now_s, now_s=now_s)
    w, x, y, z = res.qpos[i, 3:7]  # MuJoCo w x y z -> the IMU message's x y z w
    rt.on_imu((x, y, z, w), res.base_gyro_radps[i], now_s)
    rt.on_odom(res.qpos[i, :3], res.base_lin_vel_local_mps[i], now_s)
    # heightmap_node: the sampler at the odom pose (x y z w), published and decoded as an Image.
    heights = sampler.sample_around(res.qpos[i : i + 1, :2], np.array([[x, y, z, w]]), quat_order="xyzw")[0]
    rt.on_height_map(decode_height_map_image(fill_height_map_image(SimpleNamespace(), heights)), now_s)
    update = rt.on_cmd_vel(*command, now_s)
    assert update.accepted and not update.clipped_axes, update.reason  # the env's command, unchanged


def test_training_node_and_evaluator_give_the_same_observation_and_targets(env_and_bundle):
    env, bundle = env_and_bundle
    assert bundle.action_clip == CLIP  # exported from the env's config
    sampler = env.terrain.sampler  # the field's HeightMapSampler, the class heightmap_node runs
    runtimes = [
        PolicyRuntime(RecordingPolicy(bundle), bundle.term_names, action_clip=bundle.action_clip)
        for _ in range(NUM_ENVS)
    ]
    clipped_somewhere = free_somewhere = False
    for step in range(STEPS):
        res = env.last_step
        env_obs = env.get_observations()["policy"].numpy()
        commands = env.commands.commands.copy()
        last_actions = env.actions.copy()

        now_s = 10.0 + 0.01 * step
        node = []
        for i, rt in enumerate(runtimes):
            feed_as_the_node_would(rt, sampler, res, i, commands[i], now_s)
            result = rt.step(now_s + 0.001)
            assert result.reason == "" and not result.height_map_stale
            node.append(result.q_target_rad)
        node_obs = np.stack([rt.policy.observations[-1] for rt in runtimes])
        np.testing.assert_allclose(node_obs, env_obs, rtol=0.0, atol=ATOL, err_msg=f"node obs, step {step}")

        evaluator_policy = RecordingPolicy(bundle)
        evaluator = mujoco_runner.policy_step(evaluator_policy, res, commands, last_actions, sampler)
        np.testing.assert_allclose(
            evaluator_policy.observations[-1],
            env_obs,
            rtol=0.0,
            atol=ATOL,
            err_msg=f"evaluator obs, step {step}",
        )

        actions = bundle.act(env_obs)
        clipped_somewhere |= bool(np.any(np.abs(actions) > CLIP))
        free_somewhere |= bool(np.any(np.abs(actions) < CLIP))
        _, _, dones, _ = env.step(torch.from_numpy(actions))
        assert not dones.any()  # a reset would put nominal targets in env.q_target

        np.testing.assert_allclose(
            np.stack(node), env.q_target, rtol=0.0, atol=ATOL, err_msg=f"node, step {step}"
        )
        np.testing.assert_allclose(
            evaluator.q_target_rad, env.q_target, rtol=0.0, atol=ATOL, err_msg=f"evaluator, step {step}"
        )
        np.testing.assert_allclose(evaluator.action, env.actions, rtol=0.0, atol=ATOL)
        np.testing.assert_allclose(
            np.stack([rt.last_action for rt in runtimes]), env.actions, rtol=0.0, atol=ATOL
        )
    assert clipped_somewhere and free_somewhere  # both the clip and the scale are exercised


def test_the_evaluator_loop_sends_policy_step_targets_to_the_physics(env_and_bundle, monkeypatch):
    """run_row_mujoco takes every target it steps the physics with from policy_step."""
    from solo12_terrain_classifier.courses import load_course

    from evaluation.protocol import plan_attempts

    _, bundle = env_and_bundle
    given, sent = [], []

    def recording_policy_step(*args):
        targets = real_policy_step(*args)
        given.append(targets.q_target_rad.copy())
        return targets

    def recording_backend(*args, **kwargs):
        backend = real_build_course_backend(*args, **kwargs)
        real_step = backend.step

        def step(q_target):
            sent.append(np.array(q_target, dtype=np.float64))
            return real_step(q_target)

        backend.step = step
        return backend

    real_policy_step, real_build_course_backend = (
        mujoco_runner.policy_step,
        mujoco_runner.build_course_backend,
    )
    monkeypatch.setattr(mujoco_runner, "policy_step", recording_policy_step)
    monkeypatch.setattr(mujoco_runner, "build_course_backend", recording_backend)
    course = load_course("planar")
    mujoco_runner.run_row_mujoco(
        bundle, course, plan_attempts(course, 1, seed=0), "planar", nthread=1, max_time_s=0.05
    )
    assert len(given) == 5 and len(sent) == 6  # 5 policy steps after the nominal first state
    np.testing.assert_array_equal(sent[0], np.tile(C.NOMINAL_JOINT_POS, (1, 1)))
    for targets, stepped in zip(given, sent[1:], strict=True):
        np.testing.assert_array_equal(stepped, targets)
