"""Checkpoints hold the curriculum: a resumed terrain run starts every env on the tile it had."""

import contextlib
import io

import numpy as np
import pytest
import torch

from training.env import Solo12Env
from training.tasks import get_task
from training.train import make_runner, resume_from, train

ENVS = 40  # two per column of the 10 x 20 matrix


def test_a_resumed_run_goes_on_with_the_saved_tiles(tmp_path):
    train(
        "adaptive",
        iterations=2,
        num_envs=ENVS,
        out_dir=tmp_path / "bundle",
        log_root=tmp_path / "logs",
        save_interval=1,
        threads=1,
        quiet=True,
    )
    checkpoint = sorted((tmp_path / "logs" / "adaptive").glob("*/model_1.pt"))[0]
    saved = torch.load(checkpoint, weights_only=False)["infos"]["env_state"]
    levels = np.array(saved["curriculum"]["levels"])
    assert levels.shape == (ENVS,) and levels.min() >= 0 and levels.max() <= 9

    task = get_task("adaptive", num_envs=ENVS, nthread=1)
    env = Solo12Env(task.env)
    env.curriculum.levels[:] = 0  # a fresh run's rows, whatever they were
    with contextlib.redirect_stdout(io.StringIO()):
        runner = make_runner(task, env, None, None)
    resume_from(runner, env, str(checkpoint))
    assert env.curriculum.levels.tolist() == levels.tolist()
    assert env.curriculum.cols.tolist() == saved["curriculum"]["cols"]
    assert runner.current_learning_iteration == 2
    # Every env starts anew on its saved tile.
    centres = env.terrain.matrix.tile_centers_xy[env.curriculum.levels, env.curriculum.cols]
    assert np.all(np.abs(env.curriculum.spawn_xy_m - centres) <= 0.5)
    env.close()


def test_a_checkpoint_for_another_number_of_envs_is_refused():
    task = get_task("adaptive", num_envs=ENVS, nthread=1)
    env = Solo12Env(task.env)
    state = env.state_dict()
    other = Solo12Env(get_task("adaptive", num_envs=20, nthread=1).env)
    with pytest.raises(ValueError, match="40 envs; this run has 20"):
        other.load_state_dict(state)
    env.close()
    other.close()
