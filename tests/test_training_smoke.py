"""A 2-iteration PPO run on a few envs exports a bundle that the policy node's loader accepts."""

import json

import numpy as np
import pytest
from solo12_policy import obs_spec
from solo12_policy.bundle import load_bundle

from training.train import train


def test_two_iteration_training_exports_loadable_bundle(tmp_path):
    out = tmp_path / "solo12_flat"
    path, iterations, wall_min = train(
        "flat",
        iterations=2,
        num_envs=8,
        out_dir=out,
        log_root=tmp_path / "logs",
        threads=1,
        quiet=True,
        desired_kl=0.005,
    )
    assert iterations == 2 and wall_min > 0.0
    bundle = load_bundle(path)  # the same checks the policy node makes
    assert bundle.term_names == obs_spec.BASELINE_OBS_TERMS
    assert bundle.obs_size == 48
    meta = json.loads((path / "metadata.json").read_text())
    assert meta["training"]["task"] == "flat"
    assert meta["training"]["iterations"] == 2
    assert meta["training"]["config"]["env"]["num_envs"] == 8
    assert meta["training"]["update_threads"] == 1  # the PPO update takes the rollout threads on the CPU
    assert meta["action"]["clip"] == meta["training"]["config"]["env"]["clip_actions"]
    assert meta["training"]["config"]["ppo"]["algorithm"]["desired_kl"] == 0.005  # the run's own target
    action = bundle.act(np.zeros((3, 48), dtype=np.float32))
    assert action.shape == (3, 12) and np.all(np.isfinite(action))
    # Checkpoints and TensorBoard logs went to the log root.
    assert list((tmp_path / "logs" / "flat").glob("*/model_*.pt"))
    assert list((tmp_path / "logs" / "flat").glob("*/events.out.tfevents.*"))


def test_the_ppo_update_runs_on_its_own_torch_threads_and_gives_them_back():
    import torch

    from training.train import _with_torch_threads, update_threads_for

    assert update_threads_for(None, 2, "cpu") == 2
    assert update_threads_for(None, 2, "cuda:0") is None  # the update runs on the GPU there
    assert update_threads_for(1, 2, "cpu") == 1
    seen = []
    update = _with_torch_threads(lambda: seen.append(torch.get_num_threads()), 2)
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        update()
        assert seen == [2] and torch.get_num_threads() == 1
    finally:
        torch.set_num_threads(before)


def test_exported_bundle_acts_like_the_rsl_rl_actor(tmp_path):
    import contextlib
    import dataclasses
    import io

    import torch

    from training.env import Solo12Env
    from training.export import export_actor
    from training.tasks import get_task
    from training.train import make_runner

    task = get_task("flat", num_envs=4, nthread=1)
    env = Solo12Env(task.env)
    with contextlib.redirect_stdout(io.StringIO()):
        runner = make_runner(dataclasses.replace(task), env, None, None)
    actor = runner.alg.get_policy()
    # Give the normaliser non-trivial statistics, as training does.
    actor.train()
    actor.update_normalization(env.get_observations().apply(lambda x: x * 3.0 + 1.0))
    actor.eval()
    path = export_actor(actor, tmp_path / "b", task.env, {"task": "flat"})
    bundle = load_bundle(path)
    assert bundle.action_clip == task.env.clip_actions  # the schema's field, from the env config
    obs = env.get_observations()
    with torch.inference_mode():
        expected = actor(obs).numpy()
    np.testing.assert_allclose(bundle.act(obs["policy"].numpy()), expected, rtol=1e-4, atol=1e-5)
    env.close()


def test_update_threads_below_one_are_refused_at_the_command_line():
    import argparse

    from training.train import add_update_threads_argument

    parser = argparse.ArgumentParser(prog="train")
    add_update_threads_argument(parser)
    assert parser.parse_args(["--update-threads", "3"]).update_threads == 3
    assert parser.parse_args([]).update_threads is None
    for bad in ("0", "-2", "two"):
        with pytest.raises(SystemExit):
            parser.parse_args(["--update-threads", bad])


def test_a_desired_kl_override_copies_the_ppo_config_and_refuses_nonsense():
    import argparse

    from training.tasks import get_task
    from training.train import positive_float, with_desired_kl

    ppo = get_task("adaptive").ppo
    tuned = with_desired_kl(ppo, 0.004)
    assert tuned["algorithm"]["desired_kl"] == 0.004
    assert ppo["algorithm"]["desired_kl"] == 0.01  # the task's own config is untouched
    for bad in (0.0, -0.01, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="desired-kl"):
            with_desired_kl(ppo, bad)
    for bad in ("0", "-0.01", "nan", "inf", "small"):
        with pytest.raises(argparse.ArgumentTypeError if bad != "small" else ValueError):
            positive_float(bad)  # argparse turns both into a usage error naming --desired-kl
    assert positive_float("0.005") == 0.005
    fixed = {**ppo, "algorithm": {**ppo["algorithm"], "schedule": "fixed"}}
    with pytest.raises(ValueError, match="adaptive"):
        with_desired_kl(fixed, 0.004)
