"""The vectorised env: shapes, no NaN, the obs equals the shared builder's, time-outs vs terminations."""

import dataclasses

import numpy as np
import torch
from solo12_description import constants as C
from solo12_policy import obs_spec

from training.env import Solo12Env
from training.kinematics import quat_wxyz_to_rpy, rotate_world_to_base
from training.randomisation import RandomisationConfig
from training.tasks import get_task


def small_env(**kw) -> Solo12Env:
    cfg = dataclasses.replace(get_task("flat").env, num_envs=4, nthread=1, **kw)
    return Solo12Env(cfg)


def test_reset_and_step_shapes_no_nan():
    env = small_env()
    obs = env.get_observations()
    assert obs["policy"].shape == (4, obs_spec.obs_size(obs_spec.BASELINE_OBS_TERMS)) == (4, 48)
    assert env.max_episode_length == 2000  # 20 s at 100 Hz
    for _ in range(5):
        obs, rew, dones, extras = env.step(torch.zeros(4, 12))
        assert obs["policy"].shape == (4, 48)
        assert rew.shape == (4,) and dones.shape == (4,)
        assert extras["time_outs"].shape == (4,)
        assert torch.isfinite(obs["policy"]).all() and torch.isfinite(rew).all()
        assert all(np.isfinite(v) for v in extras["log"].values())
    assert any(k.startswith("Episode_Reward/reward_tracking_lin_vel") for k in extras["log"])
    # NaN actions are replaced, not passed to the physics.
    obs, rew, _, _ = env.step(torch.full((4, 12), float("nan")))
    assert torch.isfinite(obs["policy"]).all() and torch.isfinite(rew).all()
    env.close()


def test_obs_equals_shared_builder():
    env = small_env(obs_noise=False)
    action = torch.full((4, 12), 0.2)
    obs, _, _, _ = env.step(action)
    res = env.last_step
    w, x, y, z = res.qpos[:, 3:7].T
    state = obs_spec.RobotState(
        base_pos_m=res.qpos[:, :3],
        base_quat_xyzw=np.stack([x, y, z, w], axis=1),
        base_lin_vel_body_mps=res.base_lin_vel_local_mps,
        base_ang_vel_body_radps=res.base_gyro_radps,
        joint_pos_rad=res.qpos[:, 7:],
        joint_vel_radps=res.qvel[:, 6:],
    )
    expected = obs_spec.build_observation(
        state, env.commands.commands, np.full((4, 12), 0.2), None, obs_spec.BASELINE_OBS_TERMS
    )
    np.testing.assert_allclose(obs["policy"].numpy(), expected, rtol=1e-6, atol=1e-6)
    # Base-frame velocity is the free joint's world velocity rotated into the base frame.
    np.testing.assert_allclose(
        res.base_lin_vel_local_mps, rotate_world_to_base(res.qpos[:, 3:7], res.qvel[:, :3]), atol=1e-9
    )
    env.close()


def test_time_out_is_not_a_termination():
    env = small_env(episode_length_s=0.05, randomisation=RandomisationConfig(enabled=False))
    assert env.max_episode_length == 5
    for i in range(5):
        _, _, dones, extras = env.step(torch.zeros(4, 12))
        if i < 4:
            assert not dones.any()
    assert dones.all() and extras["time_outs"].all()
    env.close()


def test_random_initial_episode_lengths_reach_the_env():
    env = small_env(episode_length_s=0.05)
    env.episode_length_buf = torch.tensor([4, 0, 0, 0])  # what init_at_random_ep_len does
    _, _, dones, extras = env.step(torch.zeros(4, 12))
    assert dones.tolist() == [1, 0, 0, 0] and bool(extras["time_outs"][0])
    assert env.episode_length_buf.tolist() == [0, 1, 1, 1]
    env.close()


def test_upside_down_base_terminates_without_time_out():
    env = small_env(randomisation=RandomisationConfig(enabled=False))
    qpos = np.zeros((1, 19))
    qpos[0, :3] = [0.0, 0.0, 0.3]
    qpos[0, 3:7] = [0.0, 1.0, 0.0, 0.0]  # roll = pi
    qpos[0, 7:] = C.NOMINAL_JOINT_POS
    env.backend.set_state(np.array([0]), qpos, np.zeros((1, 18)))
    _, _, dones, extras = env.step(torch.zeros(4, 12))
    assert dones[0] and not extras["time_outs"][0]
    assert not dones[1:].any()
    env.close()


def test_rpy_of_known_rotations():
    half = np.pi / 4  # 90 degrees about z: w = cos 45, z = sin 45
    quats = np.array([[np.cos(half), 0.0, 0.0, np.sin(half)], [np.cos(0.1), np.sin(0.1), 0.0, 0.0]])
    rpy = quat_wxyz_to_rpy(quats)
    np.testing.assert_allclose(rpy[0], [0.0, 0.0, np.pi / 2], atol=1e-12)
    np.testing.assert_allclose(rpy[1], [0.2, 0.0, 0.0], atol=1e-12)
    # A yaw of 90 degrees: the world x axis is the base's -y axis.
    world_x = np.array([[1.0, 0.0, 0.0]])
    np.testing.assert_allclose(rotate_world_to_base(quats[:1], world_x), [[0.0, -1.0, 0.0]], atol=1e-12)


def test_leaving_the_heightfield_is_a_time_out_not_a_termination():
    # Level hfield of +-30 m: a base 29.5 m out is within the 1 m edge margin; past the edge it
    # would fall without end, piling up foot-clearance cost.
    env = small_env(
        terrain="level_hfield", collision_model="primitives", randomisation=RandomisationConfig(enabled=False)
    )
    qpos = np.zeros((1, 19))
    qpos[0, :3] = [29.5, 0.0, C.SPAWN_HEIGHT_M]
    qpos[0, 3] = 1.0
    qpos[0, 7:] = C.NOMINAL_JOINT_POS
    env.backend.set_state(np.array([0]), qpos, np.zeros((1, 18)))
    _, _, dones, extras = env.step(torch.zeros(4, 12))
    assert dones.tolist() == [1, 0, 0, 0] and extras["time_outs"].tolist() == [1, 0, 0, 0]
    env.close()


def test_matrix_terrain_edge_margin():
    from types import SimpleNamespace

    from solo12_terrain_classifier.heightfield import HeightField

    from training.terrain_curriculum import OFF_FIELD_MARGIN_M, MatrixTerrain

    zeros = np.zeros((101, 51), dtype=np.float32)  # x 0..10 m, y 0..5 m at 0.1 m
    terrain = SimpleNamespace(field=HeightField(zeros, 0.1, (0.0, 0.0), zeros.astype(np.uint8)))
    m = OFF_FIELD_MARGIN_M
    xy = np.array([[5, 2.5], [m + 0.01, 2.5], [m - 0.01, 2.5], [5, 5 - m + 0.01], [10 - m + 0.01, 1]])
    assert MatrixTerrain.off_field(terrain, xy).tolist() == [False, False, True, True, True]


def test_standing_feet_carry_the_weight_and_never_stumble():
    env = small_env(obs_noise=False, randomisation=RandomisationConfig(enabled=False))
    for _ in range(100):
        env.step(torch.zeros(4, 12))
        assert not env.last_step.foot_stumble.any()
    force = env.last_step.foot_net_force_n  # world frame: the feet press down on the ground
    weight = sum(env.backend.models[0].body_mass) * 9.81
    np.testing.assert_allclose(-force[:, :, 2].sum(axis=1), weight, rtol=0.05)
    assert np.abs(force[:, :, :2]).max() < 0.5 * np.abs(force[:, :, 2]).max()
    env.close()


def test_a_flat_env_restores_its_own_state():
    # A flat run's checkpoint resumes (its curriculum state is every env on tile (0, 0)).
    env = small_env()
    state = env.state_dict()
    assert env.load_state_dict(state) == 0  # no env moved; before the fix: AttributeError (no cols)
    env.close()
