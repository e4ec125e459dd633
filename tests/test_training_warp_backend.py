"""The MuJoCo Warp backend on Warp's CPU device against the CPU MuJoCo backend, same model.

Both backends step one compiled model (elliptic friction cones, the primitive collision model,
two friction variants over four envs) from the same states with the same joint targets: 0.5 s
standing, then 1 s of an open-loop trot. Tolerances, from what was measured (2026-12-17):
- on the plane the two engines run the same contact and solver code, Warp in float32: base
  height and joints agree to ~1e-6 m / 1e-5 rad over the whole rollout;
- on a heightfield Warp generates hfield contacts its own way (its convex collision of each
  prism), so single-step foot impacts differ (up to ~9 N on one foot) while the weight they carry
  agrees; after 1 s of trotting the base differs by 1.5 mm in height, 4 mm in x/y, joints by
  0.02 rad. The bounds below are 3-5x those figures: a wrong contact frame, a variant on the
  wrong env or a lost substep moves them by centimetres, tenths of a radian and tens of newtons.

The first run compiles Warp's kernels for the CPU (about a minute per model on this machine,
cached in ~/.cache/warp after that).
"""

import copy
import json

import numpy as np
import pytest
import torch
from solo12_description import constants as C
from solo12_description import mujoco_model
from solo12_terrain_classifier import engines
from solo12_terrain_classifier.heightfield import HeightField

from training.backend import MujocoRolloutBackend, add_contact_sensors, disable_self_collisions, host_copy
from training.randomisation import RandomisationConfig, make_model_variants
from training.warp_backend import MujocoWarpBackend, check_variants

NUM_ENVS, DECIMATION = 4, 2
STAND_STEPS, WALK_STEPS = 50, 100  # policy steps of 10 ms
TROT_PHASE = np.array([0.0, np.pi, np.pi, 0.0])  # FL FR HL HR: diagonal pairs together
# (standing: base z m, joints rad, summed vertical foot force / weight) per ground
STAND_TOL = {"plane": (1e-4, 1e-3, 0.01), "hfield": (5e-4, 0.01, 0.02)}
# (walking: base z m, base x/y m, joints rad, mean summed vertical foot force / weight)
WALK_TOL = {"plane": (1e-4, 1e-4, 1e-3, 0.01), "hfield": (5e-3, 0.02, 0.1, 0.05)}


def _model(ground: str):
    spec = mujoco_model.build_spec(
        floor=ground == "plane", timestep_s=0.005, collision_model="primitives", friction_model="elliptic"
    )
    if ground == "hfield":  # +-3 cm bumps under every foot, 5 cm cells as in training
        x = np.linspace(-2.0, 2.0, 81)
        heights = 0.03 * np.sin(2 * np.pi * x / 1.0)[None, :] * np.cos(2 * np.pi * x / 1.3)[:, None]
        field = HeightField(heights.astype(np.float32), 0.05, (-2.0, -2.0), np.zeros(heights.shape, np.uint8))
        engines.add_heightfield_to_mjspec(spec, field, name="terrain")
        mujoco_model.use_heightfield_contacts(spec, "terrain")
    add_contact_sensors(spec)
    model = spec.compile()
    disable_self_collisions(model)
    return model


def _trot_targets(step: int) -> np.ndarray:
    targets = np.tile(C.NOMINAL_JOINT_POS, (NUM_ENVS, 1)).astype(np.float64)
    if step >= STAND_STEPS:
        phase = 2 * np.pi * 2.0 * (step - STAND_STEPS) * 0.01 + TROT_PHASE  # 2 Hz
        targets[:, 1::3] += 0.3 * np.sin(phase)  # hip pitch
        targets[:, 2::3] -= 0.4 * np.maximum(0.0, np.sin(phase))  # knee lifts the swing foot
    return targets


@pytest.fixture(scope="module", params=["plane", "hfield"])
def rollouts(request):
    """Both backends' StepResults over the stand-then-trot rollout on one ground."""
    model = _model(request.param)
    variants = make_model_variants(model, RandomisationConfig(num_model_variants=2), np.random.default_rng(0))
    cpu = MujocoRolloutBackend(variants, NUM_ENVS, DECIMATION, nthread=1)
    warp = MujocoWarpBackend(variants, NUM_ENVS, DECIMATION, device="cpu")
    envs = np.arange(NUM_ENVS)
    home = np.concatenate([[0.0, 0.0, C.SPAWN_HEIGHT_M, 1.0, 0.0, 0.0, 0.0], C.NOMINAL_JOINT_POS])
    qpos = np.tile(home, (NUM_ENVS, 1))
    qpos[:, 0] = [0.0, 0.3, -0.4, 0.7]  # different bumps under each env
    for backend in (cpu, warp):
        backend.set_model_variant(envs, np.array([0, 1, 0, 1]))  # friction 0.5 and 1.25
        backend.set_state(envs, qpos, np.zeros((NUM_ENVS, 18)))
    results = {"cpu": [], "warp": []}
    for step in range(STAND_STEPS + WALK_STEPS):
        targets = _trot_targets(step)
        results["cpu"].append(cpu.step(targets))
        results["warp"].append(host_copy(warp.step(targets)))  # float32 device tensors -> numpy
    cpu.close()
    warp.close()
    return request.param, results, float(sum(model.body_mass) * 9.81)


def _vertical_load(result) -> np.ndarray:
    return -result.foot_net_force_n[..., 2].sum(axis=1)


def test_standing_robot_matches(rollouts):
    ground, results, weight = rollouts
    z_tol, joint_tol, load_tol = STAND_TOL[ground]
    cpu, warp = results["cpu"][STAND_STEPS - 1], results["warp"][STAND_STEPS - 1]
    assert np.all(cpu.qpos[:, 2] > 0.1), "the CPU reference fell: the test setup is wrong"
    assert np.abs(cpu.qpos[:, 2] - warp.qpos[:, 2]).max() < z_tol
    assert np.abs(cpu.qpos[:, 7:] - warp.qpos[:, 7:]).max() < joint_tol
    for result in (cpu, warp):  # the feet carry the weight in both engines
        assert np.abs(_vertical_load(result) / weight - 1.0).max() < load_tol
    assert np.abs(cpu.foot_force_n.sum(axis=1) - warp.foot_force_n.sum(axis=1)).max() < load_tol * weight
    assert not warp.base_contact.any() and not warp.thigh_contact.any() and not warp.foot_stumble.any()


def test_trotting_robot_matches(rollouts):
    ground, results, weight = rollouts
    z_tol, xy_tol, joint_tol, load_tol = WALK_TOL[ground]
    cpu, warp = results["cpu"][-1], results["warp"][-1]
    moved = np.linalg.norm(cpu.qpos[:, :2] - results["cpu"][STAND_STEPS - 1].qpos[:, :2], axis=1)
    assert moved.max() > 0.005, "the open-loop trot did not move the base: the test setup is wrong"
    assert np.abs(cpu.qpos[:, 2] - warp.qpos[:, 2]).max() < z_tol
    assert np.abs(cpu.qpos[:, :2] - warp.qpos[:, :2]).max() < xy_tol
    assert np.abs(cpu.qpos[:, 7:] - warp.qpos[:, 7:]).max() < joint_tol
    walking = slice(STAND_STEPS, None)
    mean_load = {k: np.mean([_vertical_load(r) for r in results[k][walking]], axis=0) for k in results}
    assert np.abs(mean_load["cpu"] - mean_load["warp"]).max() < load_tol * weight
    assert np.abs(warp.joint_torque_nm).max() <= C.TORQUE_LIMIT_NM + 1e-6


def test_variants_that_change_structure_are_refused():
    plane = _model("plane")
    with pytest.raises(ValueError, match="one model structure"):
        check_variants([plane, _model("hfield")])
    heavier_thigh = copy.copy(plane)
    heavier_thigh.body_inertia[2] *= 2.0
    with pytest.raises(ValueError, match="body_inertia"):
        check_variants([plane, heavier_thigh])
    noslip = mujoco_model.build_spec(floor=True, collision_model="primitives", friction_model="noslip")
    add_contact_sensors(noslip)
    with pytest.raises(ValueError, match="no no-slip pass"):
        check_variants([noslip.compile()])


def test_the_terrain_env_steps_on_one_model_with_every_familys_boxes():
    from training.env import Solo12Env
    from training.tasks import get_task

    task = get_task("adaptive", num_envs=8, nthread=1, physics_backend="warp", physics_device="cpu")
    env = Solo12Env(task.env)
    cpu_env = Solo12Env(get_task("adaptive", num_envs=8, nthread=1).env)
    static_boxes = {m.ngeom for m in cpu_env.backend.models}  # kits model, then each family's
    kits_geoms = min(static_boxes)
    assert env.backend.models[0].ngeom == kits_geoms + sum(n - kits_geoms for n in static_boxes)
    assert env.variants_per_family == len(env.backend.models)  # one family: every variant
    obs = env.get_observations()
    for _ in range(5):
        obs, reward, done, _ = env.step(torch.zeros(8, 12))
    assert torch.isfinite(obs["policy"]).all() and torch.isfinite(reward).all()
    # Robots stand on their tiles: the base above the ground under it.
    assert isinstance(env.last_step.qpos, torch.Tensor) and env.device == "cpu"  # bookkeeping in torch
    qpos = host_copy(env.last_step).qpos
    ground = env.terrain.height_at(qpos[:, :2])
    assert np.all(qpos[:, 2] - ground > 0.1)
    env.close()
    cpu_env.close()


def test_training_on_the_warp_backend_exports_a_bundle(tmp_path):
    from solo12_policy.bundle import load_bundle

    from training.train import train

    path, iterations, _ = train(
        "flat",
        iterations=2,
        num_envs=8,
        out_dir=tmp_path / "bundle",
        log_root=tmp_path / "logs",
        threads=1,
        quiet=True,
        backend="warp",
        device="cpu",
    )
    meta = json.loads((path / "metadata.json").read_text())["training"]
    assert iterations == 2 and meta["physics_backend"] == "warp"
    assert meta["config"]["env"]["physics_device"] == "cpu"
    action = load_bundle(path).act(np.zeros((1, 48), dtype=np.float32))
    assert np.all(np.isfinite(action))
