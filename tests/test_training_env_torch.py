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

import training.env
from training.backend import add_contact_sensors, disable_self_collisions, host_copy
from training.env import Solo12Env
from training.randomisation import make_model_variants
from training.tasks import FULL_TERMS, get_task
from training.terrain_curriculum import make_terrain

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

    def set_mocap_pos(self, *args):
        self._write("set_mocap_pos", *args)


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

    def set_mocap_pos(self, *args):
        self.writes.append(("set_mocap_pos", *(np.array(a, copy=True) for a in args)))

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
    """The Warp backend the env would build for cfg (training.env Solo12Env._make_backend); on the
    terrain matrix the env's own matrix (its seed is the first draw of the env's Generator)."""
    from training.warp_backend import MujocoWarpBackend

    terrain = make_terrain(cfg.terrain, np.random.default_rng(cfg.seed))
    spec = mujoco_model.build_spec(
        floor=terrain.has_plane,
        timestep_s=cfg.physics_dt_s,
        collision_model=cfg.collision_model,
        friction_model="elliptic",
    )
    terrain.attach_union_to_spec(spec)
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


# --- the terrain matrix (adaptive task): sampler, classifier and lookups on the device ---------------
#
# The same comparison on the adaptive task's terrain matrix (16 envs, 60 steps, staggered 15-step
# episodes, random actions: falls, time-outs, pushes, resamples, kit moves): height maps, class ids,
# ground heights and labels now come from the device (terrain_curriculum.MatrixTerrain on tensors).
# - Height maps of a step: numpy's float32 operations in numpy's order from the same float32 poses,
#   bound 1e-6 m (a float32 ulp at 8 m); measured equal.
# - Height maps of reset rows and the observations they give: the host env samples at its float64
#   spawn draw, the device env at that draw in float32 (what the physics gets in both); bounds and
#   measured in the observations' test (measured 8.9e-7 m, 4.6e-6 in the scaled observation).
# - Class ids may differ only where a feature sits within float32 rounding of a threshold
#   (tests/test_terrain_device.py): bound 1 % of the maps; measured none of 960. An env whose class
#   differs has another reward table that step: its reward is left out of the comparison then.
# - Other observations 2e-6 (measured 1.8e-7), rewards as for the flat task (measured 2e-8): ground
#   heights under base and feet are numpy's float64 rounded to float32, one more float32 rounding.
# - What the device env brings to the host per step: the one (rows, N) read (counted through
#   training.env.to_host); the corridor envs' heading targets are steered on the device.

TERRAIN_ENVS, TERRAIN_STEPS = 16, 60
HEIGHTS = slice(obs_spec.obs_size(FULL_TERMS) - 693, obs_spec.obs_size(FULL_TERMS))  # the last term
RESET_HEIGHTS_ATOL = 1e-4


def _terrain_config():
    env = get_task("adaptive").env
    return dataclasses.replace(
        env,
        num_envs=TERRAIN_ENVS,
        nthread=1,
        obs_noise=False,
        episode_length_s=0.15,  # 15 steps of 10 ms
        physics_backend="warp",
        physics_device="cpu",
        randomisation=dataclasses.replace(env.randomisation, push_period_s=0.07),
        commands=dataclasses.replace(env.commands, resample_period_s=0.11),
    )


def _record_terrain(env, calls: list) -> None:
    """Keep a host copy of every height map batch and class id batch the env's terrain gives."""
    for name in ("sample_height_map", "classify"):
        method = getattr(env.terrain, name)

        def recorded(*args, _method=method, _name=name):
            out = _method(*args)
            calls.append((_name, type(out), np.array(out.numpy() if isinstance(out, torch.Tensor) else out)))
            return out

        setattr(env.terrain, name, recorded)


@pytest.fixture(scope="module")
def terrain_rollout():
    cfg = _terrain_config()
    assert cfg.terrain == "matrix" and cfg.adaptive_rewards and "heights" in cfg.obs_terms
    recorded = _RecordedPhysics(_warp_physics(cfg))
    device_env = Solo12Env(cfg, backend=recorded)
    host_env = Solo12Env(cfg, backend=_HostCopyOfPhysics(recorded))
    calls = {"device": [], "host": []}
    _record_terrain(device_env, calls["device"])
    _record_terrain(host_env, calls["host"])
    # Staggered episodes (as the runner starts them): envs reset a few at a time.
    start = torch.randint(
        0, device_env.max_episode_length, (TERRAIN_ENVS,), generator=torch.Generator().manual_seed(3)
    )
    device_env.episode_length_buf = start
    host_env.episode_length_buf = start
    reads: list = []  # the shapes of what the device env brings to the host
    to_host = training.env.to_host

    def counted(values):
        if isinstance(values, torch.Tensor):
            reads.append(tuple(values.shape))
        return to_host(values)

    training.env.to_host = counted
    generator = torch.Generator().manual_seed(0)
    steps = {"device": [], "host": []}
    reads_per_step = []
    try:
        for i in range(TERRAIN_STEPS):
            actions = 1.5 * torch.randn(TERRAIN_ENVS, 12, generator=generator)
            for name, env in (("device", device_env), ("host", host_env)):
                env.set_iteration(100 + i)
                before = len(reads)
                obs, reward, done, extras = env.step(actions)
                if name == "device":
                    reads_per_step.append(reads[before:])
                log = {k: float(torch.as_tensor(v).float().mean()) for k, v in extras["log"].items()}
                steps[name].append(
                    (obs["policy"].clone(), reward.clone(), done.clone(), extras["time_outs"].clone(), log)
                )
                steps[name][-1] += (
                    env.class_ids.clone() if name == "device" else torch.from_numpy(env.class_ids),
                )
    finally:
        training.env.to_host = to_host
    yield steps, calls, recorded.writes, host_env.backend.writes, reads_per_step
    device_env.close()
    host_env.close()


def test_terrain_step_reads_only_small_vectors_from_the_device(terrain_rollout):
    steps, calls, _, _, reads_per_step = terrain_rollout
    assert all(kind is torch.Tensor for _, kind, _ in calls["device"])  # maps and ids stay tensors
    for reads in reads_per_step:
        # the one (rows, N) read of _read_step; the corridor steering reads nothing
        assert len(reads) == 1 and len(reads[0]) == 2 and reads[0][1] == TERRAIN_ENVS, reads
        assert reads[0][0] <= 8, reads  # done, fell, base x y, stumbling, commands x y, class id


def test_terrain_writes_heights_and_classes_match(terrain_rollout):
    steps, calls, device_writes, host_writes, _ = terrain_rollout
    kinds = [w[0] for w in device_writes]
    assert kinds.count("set_state") > 10 and "set_mocap_pos" in kinds
    assert len(device_writes) == len(host_writes)
    for dev, host in zip(device_writes, host_writes, strict=True):
        assert dev[0] == host[0]
        for a, b in zip(dev[1:], host[1:], strict=True):
            assert a.tobytes() == b.tobytes()
    assert [c[0] for c in calls["device"]] == [c[0] for c in calls["host"]]
    maps = differ = 0
    worst = {"step": 0.0, "reset": 0.0}
    previous = None
    for (name, _, dev), (_, _, host) in zip(calls["device"], calls["host"], strict=True):
        if name == "sample_height_map":
            assert dev.dtype == host.dtype == np.float32
            # After the step's classify: the reset rows' maps at their spawn state (float32 on the
            # device, float64 on the host: see the observations' test); else the same poses.
            kind = "reset" if previous == "classify" else "step"
            atol = RESET_HEIGHTS_ATOL / obs_spec.HEIGHT_SCALE if kind == "reset" else 1e-6
            np.testing.assert_allclose(dev, host, rtol=0, atol=atol)
            worst[kind] = max(worst[kind], float(np.abs(dev - host).max()))
        else:
            maps += len(host)
            differ += int((dev != host).sum())
        previous = name
    assert maps >= TERRAIN_ENVS * TERRAIN_STEPS
    assert differ <= 0.01 * maps, (differ, maps)
    print(f"class ids: {differ} of {maps} maps differ; largest height differences (m) {worst}")


def test_terrain_observations_rewards_and_dones_match(terrain_rollout):
    steps, _, _, _, _ = terrain_rollout
    done_total = 0
    worst = {"running": 0.0, "reset": 0.0, "reward": 0.0}
    for (o_d, r_d, d_d, t_d, log_d, c_d), (o_h, r_h, d_h, t_h, log_h, c_h) in zip(
        steps["device"], steps["host"], strict=True
    ):
        assert torch.equal(d_d, d_h) and torch.equal(t_d, t_h)
        running = ~d_h.bool()
        torch.testing.assert_close(o_d[running], o_h[running], atol=OBS_ATOL, rtol=0)
        # Reset rows show the spawn state: the host env's is its float64 draw, the device env's that
        # draw in float32 (what the physics gets in both), so their maps are sampled 3.8e-6 m apart
        # at most (half a float32 ulp at |x|, |y| < 128 m): on a stair edge (0.23 m per 5 cm cell)
        # 1.7e-5 m of height, 9e-5 after the scale of 5.
        reset_diff = (o_d[~running] - o_h[~running]).abs()
        assert torch.all(reset_diff[:, HEIGHTS] <= RESET_HEIGHTS_ATOL)
        assert torch.all(reset_diff[:, : HEIGHTS.start] <= OBS_ATOL)
        worst["running"] = max(worst["running"], float((o_d[running] - o_h[running]).abs().max()))
        if len(reset_diff):
            worst["reset"] = max(worst["reset"], float(reset_diff.max()))
        same_class = c_d == c_h
        torch.testing.assert_close(r_d[same_class], r_h[same_class], atol=REWARD_ATOL, rtol=REWARD_RTOL)
        worst["reward"] = max(worst["reward"], float((r_d - r_h)[same_class].abs().max()))
        assert log_d.keys() == log_h.keys()
        if bool(same_class.all()):
            for key in log_h:
                assert log_d[key] == pytest.approx(log_h[key], rel=1e-4, abs=1e-6, nan_ok=True), key
        done_total += int(d_h.sum())
    assert done_total > TERRAIN_ENVS
    print("largest differences:", worst)
