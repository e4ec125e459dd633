"""Multi-GPU bookkeeping under torchrun (training/distributed.py): devices, ranks, per-rank states.

The collectives themselves are torch.distributed's and rsl_rl's; this checks what the project
adds around them, without GPUs.
"""

import contextlib
import copy
import io

import pytest
import torch

from training.distributed import (
    SINGLE_PROCESS,
    Ranks,
    check_device,
    own_state,
    rank_device,
    ranks_from_environment,
)
from training.env import Solo12Env
from training.tasks import get_task
from training.train import make_runner, train


def test_ranks_come_from_torchruns_environment(monkeypatch):
    monkeypatch.delenv("WORLD_SIZE", raising=False)
    assert ranks_from_environment() == SINGLE_PROCESS
    monkeypatch.setenv("WORLD_SIZE", "4")
    monkeypatch.setenv("RANK", "3")
    monkeypatch.setenv("LOCAL_RANK", "1")
    assert ranks_from_environment() == Ranks(rank=3, local_rank=1, world_size=4)


def test_each_rank_takes_its_local_gpu():
    assert rank_device("cpu", SINGLE_PROCESS) == "cpu"
    assert rank_device("cuda:1", SINGLE_PROCESS) == "cuda:1"
    assert rank_device("cuda", Ranks(rank=3, local_rank=1, world_size=4)) == "cuda:1"
    with pytest.raises(ValueError, match="--device cuda"):
        rank_device("cpu", Ranks(rank=0, local_rank=0, world_size=2))


def test_a_resume_gives_each_rank_its_own_curriculum():
    states = [{"env_state": r} for r in range(4)]
    state, note = own_state(states, Ranks(rank=2, local_rank=0, world_size=4))
    assert state == {"env_state": 2} and note is None
    state, note = own_state(states[:2], Ranks(rank=3, local_rank=1, world_size=4))
    assert state == {"env_state": 1} and "rank 3 continues rank 1's" in note
    with pytest.raises(ValueError, match="no per-rank env states"):
        own_state([], SINGLE_PROCESS)


def test_a_device_that_is_not_there_is_refused_with_the_reason(tmp_path):
    check_device("cpu")
    with pytest.raises(ValueError, match="expected cpu, cuda or cuda:N"):
        check_device("gpu0")
    with pytest.raises(ValueError, match=r"sees no CUDA device|GPU\(s\)"):
        check_device(f"cuda:{torch.cuda.device_count() + 3}")  # no such GPU, CUDA or not
    if not torch.cuda.is_available():
        with pytest.raises(ValueError, match="sees no CUDA device"):
            train("flat", iterations=1, num_envs=8, log_root=tmp_path, quiet=True, device="cuda")


def test_checkpoints_hold_every_ranks_curriculum_and_a_resume_takes_its_own(tmp_path, monkeypatch):
    """Two ranks simulated in one process: the gather is replaced by one that returns this env's
    state and a second rank's with other tile levels (torch.distributed needs NCCL and GPUs)."""
    import training.train as train_module

    def gather_two_ranks(state: dict, ranks: Ranks) -> list[dict]:
        other = copy.deepcopy(state)
        curriculum = other["env_state"]["curriculum"]
        curriculum["levels"] = [(int(level) + 3) % 10 for level in curriculum["levels"]]
        return [state, other]

    monkeypatch.setattr(train_module, "gather_states", gather_two_ranks)
    task = get_task("adaptive", num_envs=40, nthread=1)
    env = Solo12Env(task.env)
    with contextlib.redirect_stdout(io.StringIO()):
        runner = make_runner(task, env, tmp_path, save_interval=1)
    train_module.install_checkpoint_state(runner, env, Ranks(rank=0, local_rank=0, world_size=2))
    with contextlib.redirect_stdout(io.StringIO()):
        runner.learn(2)
    env.close()
    infos = torch.load(tmp_path / "model_1.pt", weights_only=False)["infos"]
    assert len(infos["rank_states"]) == 2
    assert infos["env_state"]["curriculum"] == infos["rank_states"][0]["env_state"]["curriculum"]

    resumed = Solo12Env(task.env)
    with contextlib.redirect_stdout(io.StringIO()):
        runner = make_runner(task, resumed, None, None)
    train_module.resume_from(runner, resumed, str(tmp_path / "model_1.pt"), Ranks(1, 1, 2))
    assert resumed.curriculum.levels.tolist() == infos["rank_states"][1]["env_state"]["curriculum"]["levels"]
    assert runner.current_learning_iteration == 2
    resumed.close()
