"""Export the actor of an rsl_rl PPO run as a policy bundle (solo12_policy.bundle, no pickle)."""

import subprocess
from pathlib import Path

import numpy as np
import torch
from solo12_policy.bundle import save_bundle

from training.tasks import EnvConfig

REPO_ROOT = Path(__file__).resolve().parent.parent


def git_commit() -> str:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=REPO_ROOT,
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        )
        return out.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def actor_layers(actor: torch.nn.Module) -> list[tuple[np.ndarray, np.ndarray]]:
    """(W, b) per Linear of the actor MLP, W as (in, out) = Linear.weight.T, in forward order."""
    linears = [m for m in actor.mlp if isinstance(m, torch.nn.Linear)]
    activations = {type(m).__name__ for m in actor.mlp if not isinstance(m, torch.nn.Linear)}
    if activations != {"ELU"}:
        raise ValueError(f"the bundle format runs ELU MLPs; this actor has activations {activations}")
    return [
        (lin.weight.detach().cpu().numpy().T.copy(), lin.bias.detach().cpu().numpy().copy())
        for lin in linears
    ]


def actor_normaliser(actor: torch.nn.Module) -> tuple[np.ndarray | None, np.ndarray | None]:
    """obs_mean, obs_std with rsl_rl's (x - mean) / (std + eps) folded into obs_std."""
    norm = actor.obs_normalizer
    if isinstance(norm, torch.nn.Identity):
        return None, None
    mean = norm.mean.detach().cpu().numpy()
    std = norm.std.detach().cpu().numpy() + norm.eps
    return mean, std


def export_actor(actor: torch.nn.Module, directory: Path, env_cfg: EnvConfig, training_info: dict) -> Path:
    """The actor as a bundle: observation terms and action clip from the env config it trained in."""
    mean, std = actor_normaliser(actor)
    info = dict(training_info)
    info.setdefault("commit", git_commit())
    info["export_commit"] = git_commit()
    return save_bundle(
        directory,
        actor_layers(actor),
        activation="elu",
        obs_mean=mean,
        obs_std=std,
        metadata_extra=info,
        term_names=env_cfg.obs_terms,
        action_clip=env_cfg.clip_actions,
    )
