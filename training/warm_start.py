"""Warm start: begin a task from a checkpoint trained on fewer observation terms.

The observation spec always orders terms the same way, and the blind layout
(48 values) is a prefix of the full one (741: the same 48, then 693 heights).
A policy that already walks on flat ground can therefore seed a terrain
policy: its first-layer weights take the shared columns, the new columns start
at zero (so at iteration 0 the new policy acts exactly like the old one), and
PPO learns what the height map adds. This is the usual network-surgery warm
start (e.g. teacher-to-student or "policy widening"); on 2 CPU cores it turns
hours of re-learning to walk into minutes of learning terrain.
"""

from __future__ import annotations

from pathlib import Path

import torch

FIRST_LAYER = "mlp.0.weight"
NORMALISER_STATS = ("obs_normalizer._mean", "obs_normalizer._var", "obs_normalizer._std")


def widen_state_dict(old: dict[str, torch.Tensor], new: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """`new`'s shapes filled from `old`: observation prefix copied, new inputs neutral.

    Only the input side may differ (first layer columns, normaliser stats); every other tensor
    must match in shape, or a ValueError names it.
    """
    old_inputs = old[FIRST_LAYER].shape[1]
    new_inputs = new[FIRST_LAYER].shape[1]
    if new_inputs < old_inputs:
        raise ValueError(f"cannot narrow a policy from {old_inputs} to {new_inputs} observations")
    out = {}
    for key, target in new.items():
        if key not in old:
            raise ValueError(f"checkpoint lacks {key!r}")
        source = old[key]
        if key == FIRST_LAYER:
            widened = torch.zeros_like(target)
            widened[:, :old_inputs] = source
            out[key] = widened
        elif key in NORMALISER_STATS:
            # New inputs: mean 0, var/std 1 (an identity normalisation until statistics arrive).
            widened = torch.zeros_like(target) if key.endswith("_mean") else torch.ones_like(target)
            widened[..., :old_inputs] = source
            out[key] = widened
        elif source.shape != target.shape:
            raise ValueError(f"{key}: checkpoint shape {tuple(source.shape)} != model {tuple(target.shape)}")
        else:
            out[key] = source.clone()
    return out


def warm_start(runner, checkpoint: Path) -> int:
    """Load actor and critic of `checkpoint` into `runner`'s (wider) models; returns its iteration."""
    saved = torch.load(checkpoint, map_location="cpu", weights_only=False)
    for name in ("actor", "critic"):
        model = getattr(runner.alg, name)
        model.load_state_dict(widen_state_dict(saved[f"{name}_state_dict"], model.state_dict()))
    return int(saved.get("iter", 0))
