"""Policy bundles: round trip, hand-computed inference, fast path == reference, every refusal."""

import hashlib
import io
import json
from pathlib import Path

import numpy as np
import pytest
from solo12_description import constants as C
from solo12_policy import obs_spec
from solo12_policy.bundle import (
    METADATA_FILE,
    WEIGHTS_FILE,
    BundleError,
    BundleExpectation,
    load_bundle,
    save_bundle,
)
from solo12_policy.inference import FastMlp, reference_forward

BASELINE = obs_spec.BASELINE_OBS_TERMS  # 48 inputs: small, quick networks
CLIP = 10.0  # the action clip every bundle here records
REPO_ROOT = Path(__file__).resolve().parent.parent


def random_layers(sizes, seed=0):
    rng = np.random.default_rng(seed)
    return [
        (rng.uniform(-1, 1, (a, b)) / np.sqrt(a), rng.uniform(-0.1, 0.1, b))
        for a, b in zip(sizes[:-1], sizes[1:], strict=False)
    ]


def small_bundle(tmp_path, **kwargs):
    layers = random_layers([48, 16, 8, 12])
    return save_bundle(tmp_path / "b", layers, "elu", term_names=BASELINE, action_clip=CLIP, **kwargs)


def edit_metadata(directory, change):
    path = directory / METADATA_FILE
    metadata = json.loads(path.read_text())
    change(metadata)
    path.write_text(json.dumps(metadata))


def replace_weights(directory, arrays_or_bytes):
    """Write new policy.npz content and a matching sha256, so only the content is wrong."""
    if isinstance(arrays_or_bytes, bytes):
        data = arrays_or_bytes
    else:
        buffer = io.BytesIO()
        np.savez(buffer, **arrays_or_bytes)
        data = buffer.getvalue()
    (directory / WEIGHTS_FILE).write_bytes(data)
    edit_metadata(directory, lambda m: m.update(weights_sha256=hashlib.sha256(data).hexdigest()))


def refusal(directory, **kwargs) -> str:
    with pytest.raises(BundleError) as info:
        load_bundle(directory, **kwargs)
    message = str(info.value)
    assert "\n" not in message  # one line, for the node's exit reason
    return message


def test_hand_computed_action():
    # W0 copies the first 12 observations, ELU, then 2 * h + 0.5.
    w0 = np.zeros((48, 12))
    w0[np.arange(12), np.arange(12)] = 1.0
    layers = [(w0, np.zeros(12)), (2.0 * np.eye(12), np.full(12, 0.5))]
    obs = np.zeros(48, dtype=np.float32)
    obs[:3] = [-1.0, 0.0, 1.0]
    # ELU(-1) = e^-1 - 1 = -0.6321206 -> 2 * -0.6321206 + 0.5 = -0.7642411; ELU(0) = 0 -> 0.5; 1 -> 2.5
    expected = np.full(12, 0.5)
    expected[:3] = [-0.7642411, 0.5, 2.5]
    np.testing.assert_allclose(reference_forward(layers, obs), expected, atol=1e-7)
    np.testing.assert_allclose(FastMlp(layers).forward_one(obs), expected, atol=1e-6)


def test_round_trip_keeps_weights_and_describes_the_robot(tmp_path):
    extra = {"task": "flat", "commit": "abc123", "config": {"num_envs": 4096}, "iterations": 1500}
    directory = small_bundle(tmp_path, metadata_extra=extra)
    assert sorted(p.name for p in directory.iterdir()) == [METADATA_FILE, WEIGHTS_FILE]
    bundle = load_bundle(directory)
    for (w, b), (w_saved, b_saved) in zip(bundle.layers, random_layers([48, 16, 8, 12]), strict=True):
        np.testing.assert_array_equal(w, w_saved.astype(np.float32))
        np.testing.assert_array_equal(b, b_saved.astype(np.float32))
    m = bundle.metadata
    assert bundle.term_names == BASELINE and bundle.obs_size == 48
    assert m["action"]["joint_names"] == list(C.JOINT_NAMES)
    assert m["action"]["nominal_joint_pos_rad"] == C.NOMINAL_JOINT_POS.tolist()
    assert m["action"]["scale_rad"] == C.ACTION_SCALE_RAD == bundle.action_scale_rad
    assert m["action"]["clip"] == CLIP == bundle.action_clip
    assert m["format_version"] == 2
    assert m["pd"] == {"kp_nm_per_rad": 3.0, "kd_nm_s_per_rad": 0.2, "torque_limit_nm": 1.9}
    assert m["policy_rate_hz"] == 100.0
    assert m["network"] == {"activation": "elu", "layer_sizes": [48, 16, 8, 12], "obs_normalizer": False}
    assert m["training"] == extra
    assert [t["name"] for t in m["observation"]["terms"]] == list(BASELINE)
    assert m["observation"]["terms"][3]["scale"] == [2.0, 2.0, 0.25]
    assert m["weights_sha256"] == hashlib.sha256((directory / WEIGHTS_FILE).read_bytes()).hexdigest()


def test_fast_path_equals_the_float64_reference_on_the_real_shape(tmp_path):
    sizes = [741, 512, 256, 128, 12]
    rng = np.random.default_rng(5)
    mean, std = rng.normal(0, 0.5, 741), rng.uniform(0.2, 2.0, 741)
    bundle = load_bundle(
        save_bundle(tmp_path / "full", random_layers(sizes), "elu", mean, std, action_clip=CLIP)
    )
    obs = rng.normal(0.0, 1.0, (32, 741)).astype(np.float32)
    reference = reference_forward(bundle.layers, obs, "elu", bundle.obs_mean, bundle.obs_std)
    single = np.stack([bundle.act(o) for o in obs])
    assert single.shape == (32, 12) and single.dtype == np.float32
    assert np.max(np.abs(single - reference)) < 1e-5
    assert np.max(np.abs(bundle.act(obs) - reference)) < 1e-5  # batched path
    # act returns its own array: the next call doesn't overwrite it.
    first = bundle.act(obs[0])
    bundle.act(obs[1])
    np.testing.assert_array_equal(first, single[0])


@pytest.mark.parametrize("activation", ["relu", "tanh"])
def test_other_activations_match_the_reference(tmp_path, activation):
    bundle = load_bundle(
        save_bundle(
            tmp_path / activation,
            random_layers([48, 32, 12]),
            activation,
            term_names=BASELINE,
            action_clip=CLIP,
        )
    )
    obs = np.random.default_rng(1).normal(size=(8, 48)).astype(np.float32)
    reference = reference_forward(bundle.layers, obs, activation)
    assert np.max(np.abs(np.stack([bundle.act(o) for o in obs]) - reference)) < 1e-5


def test_act_rejects_wrong_shapes_and_nan(tmp_path):
    bundle = load_bundle(small_bundle(tmp_path))
    with pytest.raises(ValueError, match="shape \\(741,\\), expected \\(48,\\)"):
        bundle.act(np.zeros(741))
    obs = np.zeros(48)
    obs[5] = np.nan
    with pytest.raises(ValueError, match="not finite"):
        bundle.act(obs)


def test_missing_files(tmp_path):
    assert "missing" in refusal(tmp_path / "nowhere")
    directory = small_bundle(tmp_path)
    (directory / WEIGHTS_FILE).unlink()
    assert f"missing {directory / WEIGHTS_FILE}" in refusal(directory)


def test_changed_or_truncated_weights_fail_the_checksum(tmp_path):
    directory = small_bundle(tmp_path)
    data = (directory / WEIGHTS_FILE).read_bytes()
    (directory / WEIGHTS_FILE).write_bytes(data[: len(data) // 2])
    assert "sha256 mismatch" in refusal(directory)


def test_corrupt_npz_with_a_matching_checksum(tmp_path):
    directory = small_bundle(tmp_path)
    replace_weights(directory, (directory / WEIGHTS_FILE).read_bytes()[:100])
    assert "not a readable npz" in refusal(directory)


def test_pickled_objects_are_never_loaded(tmp_path):
    directory = small_bundle(tmp_path)
    arrays = dict(np.load(directory / WEIGHTS_FILE))
    arrays["W0"] = np.array([{"payload": 1}], dtype=object)  # needs pickle to load
    replace_weights(directory, arrays)
    assert "not a readable npz" in refusal(directory)


def test_bad_metadata_json(tmp_path):
    directory = small_bundle(tmp_path)
    (directory / METADATA_FILE).write_text("{not json")
    assert "not valid JSON" in refusal(directory)


@pytest.mark.parametrize(
    ("change", "expected"),
    [
        (
            lambda m: m["observation"]["terms"][0].update(name="foot_contacts"),
            "unknown observation term 'foot_contacts'",
        ),
        (lambda m: m["observation"]["terms"][4].update(size=8), "'joint_pos' has size 8, the spec has 12"),
        (lambda m: m["observation"]["terms"][5].update(scale=[0.1] * 12), "'joint_vel' has scale"),
        (lambda m: m["observation"]["terms"].reverse(), "not in the spec's order"),
        (lambda m: m["action"]["joint_names"].reverse(), "joint order"),
        (lambda m: m.update(policy_rate_hz=50.0), "policy_rate_hz is 50.0, this stack runs 100.0 Hz"),
        (lambda m: m["pd"].update(kp_nm_per_rad=5.0), "pd.kp_nm_per_rad is 5.0"),
        (lambda m: m["action"].update(scale_rad=0.25), "action.scale_rad is 0.25"),
        (lambda m: m["network"].update(activation="gelu"), "unknown activation 'gelu'"),
        (lambda m: m["network"].update(layer_sizes=[48, 64, 12]), "network.layer_sizes is [48, 64, 12]"),
        (lambda m: m.update(format_version=3), "format_version 3, this loader reads 1 and 2"),
        (lambda m: m["action"].pop("clip"), "lacks 'action.clip'"),
        (
            lambda m: m["action"].update(clip=-1.0),
            "action.clip: action clip must be finite and > 0, got -1.0",
        ),
        (lambda m: m["action"].update(clip="10"), "action.clip: action clip must be a number"),
        (lambda m: m.pop("pd"), "lacks 'pd.kp_nm_per_rad'"),
    ],
)
def test_mismatched_metadata_is_refused_with_what_differs(tmp_path, change, expected):
    directory = small_bundle(tmp_path)
    edit_metadata(directory, change)
    assert expected in refusal(directory)


def as_version_1(metadata, training):
    """What exporters wrote before action.clip existed: format 1, the clip only in the training config."""
    metadata.update(format_version=1, training=training)
    metadata["action"].pop("clip", None)


def test_version_1_bundles_take_the_clip_from_their_training_config(tmp_path):
    directory = small_bundle(tmp_path)
    edit_metadata(directory, lambda m: as_version_1(m, {"config": {"env": {"clip_actions": 4.0}}}))
    assert load_bundle(directory).action_clip == 4.0
    edit_metadata(directory, lambda m: as_version_1(m, {"task": "flat"}))
    message = refusal(directory)
    assert "format_version 1 bundle without training.config.env.clip_actions" in message
    edit_metadata(directory, lambda m: as_version_1(m, {"config": {"env": {"clip_actions": 0.0}}}))
    assert "training.config.env.clip_actions: action clip must be finite and > 0" in refusal(directory)


def test_the_shipped_bundles_load_with_their_training_clip():
    shipped = sorted((REPO_ROOT / "policies").glob("*/metadata.json"))
    assert shipped, "no bundles under policies/"
    for metadata_path in shipped:
        recorded = json.loads(metadata_path.read_text())["training"]["config"]["env"]["clip_actions"]
        assert load_bundle(metadata_path.parent).action_clip == recorded == 10.0


def test_save_refuses_a_bad_clip(tmp_path):
    for bad in (0.0, -1.0, float("inf"), float("nan"), None, True):
        with pytest.raises(BundleError, match="action clip must be"):
            save_bundle(tmp_path / "a", random_layers([48, 12]), term_names=BASELINE, action_clip=bad)
    assert not (tmp_path / "a").exists()


def test_terms_the_node_cannot_produce(tmp_path):
    directory = save_bundle(tmp_path / "full", random_layers([741, 8, 12]), "elu", action_clip=CLIP)
    expect = BundleExpectation(producible_terms=BASELINE)  # e.g. no height map source
    assert "'heights' can't be produced here" in refusal(directory, expect=expect)


def test_inconsistent_layer_shapes(tmp_path):
    layers = random_layers([48, 16, 12])
    with pytest.raises(
        BundleError, match="layer 1: W1 has shape \\(8, 12\\), expected \\(16, out_features\\)"
    ):
        save_bundle(
            tmp_path / "a",
            [layers[0], random_layers([8, 12])[0]],
            "elu",
            term_names=BASELINE,
            action_clip=CLIP,
        )
    torch_layout = [(layers[0][0].T, layers[0][1]), layers[1]]  # Linear.weight not transposed
    with pytest.raises(BundleError, match="transposed"):
        save_bundle(tmp_path / "b", torch_layout, "elu", term_names=BASELINE, action_clip=CLIP)
    with pytest.raises(BundleError, match="gives 16 actions, expected 12"):
        save_bundle(tmp_path / "c", layers[:1], "elu", term_names=BASELINE, action_clip=CLIP)
    # Loading checks shapes too, even when the checksum matches.
    directory = small_bundle(tmp_path)
    arrays = dict(np.load(directory / WEIGHTS_FILE))
    arrays["b1"] = np.zeros(9, dtype=np.float32)
    replace_weights(directory, arrays)
    assert "b1 has shape (9,), expected (8,)" in refusal(directory)


def test_non_finite_weights(tmp_path):
    layers = random_layers([48, 16, 12])
    layers[0][0][3, 4] = np.nan
    with pytest.raises(BundleError, match="W0 contains non-finite"):
        save_bundle(tmp_path / "a", layers, "elu", term_names=BASELINE, action_clip=CLIP)
    directory = small_bundle(tmp_path)
    arrays = dict(np.load(directory / WEIGHTS_FILE))
    arrays["b2"][0] = np.inf
    replace_weights(directory, arrays)
    assert "b2 contains non-finite" in refusal(directory)


def test_normaliser_needs_both_parts_and_positive_std(tmp_path):
    layers = random_layers([48, 12])
    with pytest.raises(BundleError, match="both obs_mean and obs_std"):
        save_bundle(
            tmp_path / "a", layers, "elu", obs_mean=np.zeros(48), term_names=BASELINE, action_clip=CLIP
        )
    with pytest.raises(BundleError, match="obs_std has entries <= 0"):
        save_bundle(
            tmp_path / "b", layers, "elu", np.zeros(48), np.zeros(48), term_names=BASELINE, action_clip=CLIP
        )


def test_bench_checks_exactness_and_ends_with_the_summary_line(tmp_path, capsys):
    from solo12_policy import bench_inference

    assert bench_inference.main(["--random", "--calls", "50", "--warmup", "5"]) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    values = dict(pair.split("=") for pair in last.split())
    assert list(values)[-2:] == ["inference_us_median", "inference_us_p99"]
    assert float(values["max_abs_err"]) <= 1e-5 and values["policy"] == "random"
    assert float(values["inference_us_median"]) > 0.0


def test_save_refuses_before_writing_anything(tmp_path):
    with pytest.raises(BundleError, match="unknown activation 'gelu'"):
        save_bundle(tmp_path / "a", random_layers([48, 12]), "gelu", term_names=BASELINE, action_clip=CLIP)
    with pytest.raises(BundleError, match="unknown observation term"):
        save_bundle(
            tmp_path / "b", random_layers([48, 12]), "elu", term_names=("foot_contacts",), action_clip=CLIP
        )
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()
