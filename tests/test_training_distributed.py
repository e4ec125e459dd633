"""Multi-GPU bookkeeping under torchrun (training/distributed.py): devices, ranks, per-rank states.

The collectives themselves are torch.distributed's and rsl_rl's; this checks what the project
adds around them, without GPUs.
"""

import pytest
import torch

from training.distributed import SINGLE_PROCESS, Ranks, own_state, rank_device, ranks_from_environment
from training.train import train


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


@pytest.mark.skipif(torch.cuda.is_available(), reason="this machine has CUDA: nothing to refuse")
def test_a_cuda_device_without_cuda_is_refused_with_the_reason(tmp_path):
    with pytest.raises(ValueError, match="sees no CUDA device"):
        train("flat", iterations=1, num_envs=8, log_root=tmp_path, quiet=True, device="cuda")
