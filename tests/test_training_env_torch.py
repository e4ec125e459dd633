"""The env's bookkeeping in torch on the physics device against its numpy bookkeeping, same physics.

Two envs of one config share one MuJoCo Warp physics (Warp's CPU device): the device env steps
it and keeps its per-step arrays as float32 torch tensors; the host env gets a float64 numpy copy
of every StepResult the physics returned (what the Warp backend gave before) and keeps numpy
arrays, as the CPU backend's env does. Both draw resets, commands, pushes and class noise from
their own host Generator with the same seed, so their draws agree only if both envs make them in
the same order: the test checks that every reset row they write is the same, bit for bit.

Tolerances (the only difference is float32 against float64 arithmetic on the same float32
physics): float32 rounds at 6e-8 relative, 4.8e-7 absolute for values in [4, 8), and the
observations (|obs| <= 6.5 here) pass through a few float32 operations each (the base velocity
rotation, the gravity's quaternion products, the scale). Measured (2026-12-17, 16 envs, 60 steps,
both configs) the largest observation difference was 1.2e-7 and the largest reward difference
9e-8 on rewards up to 0.43 per step. Bounds: obs 2e-6 (4 float32 steps at |obs| < 8), rewards
1e-6 absolute + 1e-5 relative. Dones and time-outs are flags of the same physics and must be
equal. Observation noise is off in the comparison (its draws are the device generator's); its
own test is below.

The first run compiles Warp's kernels for the CPU (~80 s beside a training run, cached in
~/.cache/warp after that).
"""

import dataclasses

import numpy as np
import pytest
import torch
from solo12_description import constants as C
from solo12_description import mujoco_model
from solo12_policy import obs_spec

from training.backend import add_contact_sensors, disable_self_collisions, host_copy
from training.env import Solo12Env
from training.randomisation import make_model_variants
from training.tasks import FULL_TERMS, get_task

NUM_ENVS, STEPS = 16, 60
OBS_ATOL = 2e-6
REWARD_ATOL, REWARD_RTOL = 1e-6, 1e-5


class _RecordedPhysics:
    """The device env's backend: the Warp physics, keeping a host copy of every result and of every
    row the env writes."""

    def __init__(self, backend) -> None:
        self.backend = backend
        self.results: list = []
        self.writes: list = []

    def __getattr__(self, name):
        return getattr(self.backend, name)

    def step(self, targets):
        result = self.backend.step(targets)
        self.results.append(host_copy(result))  # before the env writes reset rows into it
        self.last_targets = targets.detach().double().numpy()
        return result

    def _write(self, name, *args):
        self.writes.append((name, *(np.array(a, copy=True) for a in args)))
        getattr(self.backend, name)(*args)

    def set_state(self, *args):
        self._write("set_state", *args)

    def add_base_velocity(self, *args):
        self._write("add_base_velocity", *args)

    def set_model_variant(self, *args):
        self._write("set_model_variant", *args)


class _HostCopyOfPhysics:
    """The host env's backend: the same physics, as numpy copies; its writes are only recorded (the
    device env made the same ones)."""

    one_model_for_all_envs = True
    torch_device = None  # numpy bookkeeping

    def __init__(self, recorded: _RecordedPhysics) -> None:
        self.recorded = recorded
        self.models = recorded.models
        self.writes: list = []
        self.steps = 0

    def step(self, targets):
        # The device env ran the physics with its float32 targets; these are the host's float64 ones.
        np.testing.assert_allclose(targets, self.recorded.last_targets, rtol=0, atol=1e-6)
        result = self.recorded.results[self.steps]
        self.steps += 1
        return host_copy(result)

    def set_state(self, *args):
        self.writes.append(("set_state", *(np.array(a, copy=True) for a in args)))

    def add_base_velocity(self, *args):
        self.writes.append(("add_base_velocity", *(np.array(a, copy=True) for a in args)))

    def set_model_variant(self, *args):
        self.writes.append(("set_model_variant", *(np.array(a, copy=True) for a in args)))

    def close(self) -> None:
        pass


def _config(adaptive: bool):
    """The flat task with short episodes, frequent pushes and command changes, so that 60 steps
    see time-outs, falls, resets, pushes, resamples and heading-mode yaw rates. adaptive: the
    per-class reward tables with the paper's class noise, on the flat terrain's height maps."""
    env = get_task("flat").env
    cfg = dataclasses.replace(
        env,
        num_envs=NUM_ENVS,
        nthread=1,
        obs_noise=False,
        episode_length_s=0.25,
        physics_backend="warp",
        physics_device="cpu",
        randomisation=dataclasses.replace(env.randomisation, push_period_s=0.07),
        commands=dataclasses.replace(env.commands, resample_period_s=0.11),
    )
    if adaptive:
        cfg = dataclasses.replace(
            cfg, adaptive_rewards=True, obs_terms=FULL_TERMS, class_noise_probability=0.3
        )
    return cfg


def _warp_physics(cfg):
    """The Warp backend the env would build for cfg (training.env Solo12Env._make_backend)."""
    from training.warp_backend import MujocoWarpBackend

    spec = mujoco_model.build_spec(
        floor=True,
        timestep_s=cfg.physics_dt_s,
        collision_model=cfg.collision_model,
        friction_model="elliptic",
    )
    add_contact_sensors(spec)
    model = spec.compile()
    disable_self_collisions(model)
    variants = make_model_variants(model, cfg.randomisation, np.random.default_rng(0))
    return MujocoWarpBackend(variants, cfg.num_envs, cfg.decimation, device="cpu")


@pytest.fixture(scope="module", params=["flat", "adaptive_tables"])
def rollout(request):
    """Both envs over STEPS random-action steps: per step (obs, reward, done, time_out, log) of each."""
    cfg = _config(adaptive=request.param == "adaptive_tables")
    recorded = _RecordedPhysics(_warp_physics(cfg))
    device_env = Solo12Env(cfg, backend=recorded)
    host_env = Solo12Env(cfg, backend=_HostCopyOfPhysics(recorded))
    assert device_env.device == "cpu" and device_env.array_device == "cpu" and host_env.array_device is None
    assert isinstance(device_env.q_target, torch.Tensor) and isinstance(host_env.q_target, np.ndarray)
    generator = torch.Generator().manual_seed(0)
    steps = {"device": [], "host": []}
    for i in range(STEPS):
        actions = 1.5 * torch.randn(NUM_ENVS, 12, generator=generator)
        for name, env in (("device", device_env), ("host", host_env)):
            env.set_iteration(100 + i)  # the penalty curriculum's factor ramps (flat: 30-230)
            obs, reward, done, extras = env.step(actions)
            log = {k: float(torch.as_tensor(v).float().mean()) for k, v in extras["log"].items()}
            steps[name].append(
                (obs["policy"].clone(), reward.clone(), done.clone(), extras["time_outs"].clone(), log)
            )
        # Commands: the host's float64 draws, rounded to float32 on the device.
        np.testing.assert_allclose(
            device_env.commands.commands.numpy(), host_env.commands.commands, atol=1e-6
        )
    yield request.param, steps, recorded.writes, host_env.backend.writes
    device_env.close()
    host_env.close()


def test_both_envs_draw_and_write_the_same_resets_and_pushes(rollout):
    _, steps, device_writes, host_writes = rollout
    kinds = [w[0] for w in device_writes]
    assert kinds.count("set_state") > 2 and "add_base_velocity" in kinds, "the rollout saw no resets/pushes"
    assert len(device_writes) == len(host_writes)
    for dev, host in zip(device_writes, host_writes, strict=True):
        assert dev[0] == host[0]
        for a, b in zip(dev[1:], host[1:], strict=True):
            assert a.tobytes() == b.tobytes()  # the same host draws, bit for bit


def test_observations_rewards_and_dones_match(rollout):
    kind, steps, _, _ = rollout
    done_total = 0
    for (o_d, r_d, d_d, t_d, log_d), (o_h, r_h, d_h, t_h, log_h) in zip(
        steps["device"], steps["host"], strict=True
    ):
        assert o_d.dtype == o_h.dtype == torch.float32 and r_d.dtype == r_h.dtype == torch.float32
        assert torch.equal(d_d, d_h) and torch.equal(t_d, t_h)
        torch.testing.assert_close(o_d, o_h, atol=OBS_ATOL, rtol=0)
        torch.testing.assert_close(r_d, r_h, atol=REWARD_ATOL, rtol=REWARD_RTOL)
        assert log_d.keys() == log_h.keys()
        for key in log_h:
            assert log_d[key] == pytest.approx(log_h[key], rel=1e-4, abs=1e-6), key
        done_total += int(d_h.sum())
    assert done_total > NUM_ENVS, "the rollout ended too few episodes to test resets"
    if kind == "adaptive_tables":  # the class tables change the reward: some terms differ by class
        assert steps["host"][0][0].shape[1] == obs_spec.obs_size(FULL_TERMS)


def test_device_observation_noise_has_the_spec_amplitude():
    """add_noise on a tensor: U(-1, 1) * noise_vector from the device's generator, reproducible."""
    obs = torch.zeros(4096, obs_spec.obs_size(obs_spec.BASELINE_OBS_TERMS))
    amplitude = torch.as_tensor(obs_spec.noise_vector(obs_spec.BASELINE_OBS_TERMS), dtype=torch.float32)
    noisy = obs_spec.add_noise(obs, torch.Generator().manual_seed(1), obs_spec.BASELINE_OBS_TERMS)
    again = obs_spec.add_noise(obs, torch.Generator().manual_seed(1), obs_spec.BASELINE_OBS_TERMS)
    assert torch.equal(noisy, again) and noisy.dtype == torch.float32
    assert torch.all(noisy.abs() <= amplitude + 1e-7)
    # Uniform: over 4096 draws the extremes come within 1 % of the amplitude, the mean near 0.
    noisy_terms = amplitude > 0
    assert torch.all(noisy.abs().amax(dim=0)[noisy_terms] > 0.99 * amplitude[noisy_terms])
    assert torch.all(noisy.mean(dim=0).abs() < 0.05 * amplitude.clamp(min=1e-9))


def test_shared_specs_keep_numpy_for_numpy_and_torch_for_torch():
    """The ROS nodes' numpy calls get float64 numpy as before; tensors stay tensors."""
    from solo12_policy.action_spec import targets_from_action

    action = np.full((2, 12), 0.5)
    clipped, q_target = targets_from_action(action, 10.0)
    assert isinstance(q_target, np.ndarray) and q_target.dtype == np.float64
    t_clipped, t_target = targets_from_action(torch.from_numpy(action).float(), 10.0)
    assert isinstance(t_target, torch.Tensor) and t_target.dtype == torch.float32
    np.testing.assert_allclose(t_target.numpy(), q_target, atol=1e-6)
    np.testing.assert_array_equal(q_target, np.tile(C.NOMINAL_JOINT_POS + C.ACTION_SCALE_RAD * 0.5, (2, 1)))


def test_a_checkpoint_keeps_the_device_noise_generator():
    cfg = dataclasses.replace(_config(adaptive=False), num_envs=4, obs_noise=True)
    env = Solo12Env(cfg)
    saved = env.state_dict()
    env.step(torch.zeros(4, 12))  # its observation noise advances the generator
    env.load_state_dict(saved)  # the saved generator, then the restart's observation draws from it
    replay = torch.Generator().set_state(saved["noise_rng"])
    torch.rand((4, obs_spec.obs_size(cfg.obs_terms)), generator=replay)
    assert torch.equal(env._noise_rng.get_state(), replay.get_state())
    env.close()
