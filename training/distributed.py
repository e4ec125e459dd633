"""Multi-GPU training under torchrun: what each rank needs beyond what rsl_rl does itself.

rsl_rl's OnPolicyRunner already runs data-parallel PPO when WORLD_SIZE > 1 (it reads RANK,
LOCAL_RANK and WORLD_SIZE, joins the NCCL process group, broadcasts the parameters at start and
all-reduces the gradients; only rank 0 logs and saves). Left to the project:
- each rank its own GPU (cuda:LOCAL_RANK) and its own seed (seed + RANK), so the ranks' envs,
  terrains and commands differ;
- the curriculum: every rank's env has its own tile levels, so a checkpoint (written by rank 0)
  holds every rank's env state, gathered at the iterations it is written, and a resume gives each
  rank its own.
"""

import os
from dataclasses import dataclass

import torch


@dataclass(frozen=True)
class Ranks:
    rank: int = 0
    local_rank: int = 0
    world_size: int = 1

    @property
    def distributed(self) -> bool:
        return self.world_size > 1


SINGLE_PROCESS = Ranks()


def ranks_from_environment() -> Ranks:
    """torchrun's RANK, LOCAL_RANK and WORLD_SIZE (one process without them)."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return SINGLE_PROCESS
    return Ranks(int(os.environ.get("RANK", "0")), int(os.environ.get("LOCAL_RANK", "0")), world)


def rank_device(device: str, ranks: Ranks) -> str:
    """The torch device of this rank: cuda:LOCAL_RANK under torchrun, `device` otherwise."""
    if not ranks.distributed:
        return device
    if not device.startswith("cuda"):
        raise ValueError(f"torchrun with WORLD_SIZE={ranks.world_size} trains on GPUs: pass --device cuda")
    return f"cuda:{ranks.local_rank}"


def check_device(device: str) -> None:
    """A clear ValueError for a device this torch cannot use (no CUDA, or no such GPU)."""
    if device == "cpu":
        return
    if not device.startswith("cuda"):
        raise ValueError(f"--device {device!r}: expected cpu, cuda or cuda:N")
    if not torch.cuda.is_available():
        raise ValueError(f"--device {device}: this torch ({torch.__version__}) sees no CUDA device")
    index = device.partition(":")[2]
    if index and (not index.isdigit() or int(index) >= torch.cuda.device_count()):
        raise ValueError(f"--device {device}: this machine has {torch.cuda.device_count()} GPU(s)")


def gather_states(state: dict, ranks: Ranks) -> list[dict]:
    """Every rank's `state`, in rank order (a collective: every rank must call it)."""
    if not ranks.distributed:
        return [state]
    states: list[dict] = [{} for _ in range(ranks.world_size)]
    torch.distributed.all_gather_object(states, state)
    return states


def own_state(states: list[dict], ranks: Ranks) -> tuple[dict, str | None]:
    """This rank's entry of a checkpoint's per-rank states, and a note when the world size changed
    (rank r then takes entry r mod the count saved)."""
    if not states:
        raise ValueError("checkpoint holds no per-rank env states")
    note = None
    if len(states) != ranks.world_size:
        note = (
            f"checkpoint from {len(states)} rank(s), resumed on {ranks.world_size}: "
            f"rank {ranks.rank} continues rank {ranks.rank % len(states)}'s curriculum"
        )
    return states[ranks.rank % len(states)], note
