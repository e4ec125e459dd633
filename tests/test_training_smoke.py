"""A 2-iteration PPO run on a few envs exports a bundle that the policy node's loader accepts."""

import json

import numpy as np
from solo12_policy import obs_spec
from solo12_policy.bundle import load_bundle

from training.train import train


def test_two_iteration_training_exports_loadable_bundle(tmp_path):
    out = tmp_path / "solo12_flat"
    path, iterations, wall_min = train(
        "flat", iterations=2, num_envs=8, out_dir=out, log_root=tmp_path / "logs", threads=1, quiet=True
    )
    assert iterations == 2 and wall_min > 0.0
    bundle = load_bundle(path)  # the same checks the policy node makes
    assert bundle.term_names == obs_spec.BASELINE_OBS_TERMS
    assert bundle.obs_size == 48
    meta = json.loads((path / "metadata.json").read_text())
    assert meta["training"]["task"] == "flat"
    assert meta["training"]["iterations"] == 2
    assert meta["training"]["config"]["env"]["num_envs"] == 8
    action = bundle.act(np.zeros((3, 48), dtype=np.float32))
    assert action.shape == (3, 12) and np.all(np.isfinite(action))
    # Checkpoints and TensorBoard logs went to the log root.
    assert list((tmp_path / "logs" / "flat").glob("*/model_*.pt"))
    assert list((tmp_path / "logs" / "flat").glob("*/events.out.tfevents.*"))
