"""Self-describing policy bundles: save and load without pickle, refuse what can't be run.

A bundle is a directory:

- `policy.npz`: float32 arrays only (np.load(allow_pickle=False), so no code
  runs on load): W0, b0, ..., W{n-1}, b{n-1} of the actor MLP, with W_i of
  shape (in_features, out_features) = torch `Linear.weight.T`, b_i (out,);
  optionally obs_mean and obs_std (obs_size,): the policy sees
  (obs - obs_mean) / obs_std. For rsl_rl's EmpiricalNormalization, which
  divides by (std + eps), store obs_std = std + eps.
- `metadata.json`: format version, observation terms (name, size, scale,
  noise, clip, from solo12_policy.obs_spec), action size and joint order,
  nominal pose, action scale, action clip (the training env's bound on the
  raw action, solo12_policy.action_spec), Kp, Kd, torque limit, policy rate, height grid,
  terrain classes, network (activation, layer sizes), training info
  (task, commit, config, iterations: whatever save_bundle's metadata_extra
  holds) and the sha256 of policy.npz.

load_bundle checks everything against what this code produces (the obs spec,
the robot constants) and raises BundleError with one line saying what differs.

Format versions: 2 (written now) records the clip as `action.clip`. Version 1
bundles (every bundle exported before it) have no such field; their clip is the
training config train.py recorded, `training.config.env.clip_actions`, read in one
place (_version_1_action_clip). A bundle with neither is refused.
"""

import hashlib
import io
import json
import os
import zipfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from solo12_description import constants as C
from solo12_terrain_classifier.classes import TERRAIN_CLASSES

from solo12_policy import obs_spec
from solo12_policy.action_spec import check_action_clip
from solo12_policy.inference import ACTIVATIONS, FastMlp

FORMAT_NAME = "solo12_policy_bundle"
FORMAT_VERSION = 2  # what save_bundle writes
READABLE_FORMAT_VERSIONS = (1, 2)
WEIGHTS_FILE = "policy.npz"
METADATA_FILE = "metadata.json"
ACTION_SIZE = C.NUM_JOINTS


class BundleError(ValueError):
    """A bundle that can't be run here; the message says exactly why, in one line."""


@dataclass(frozen=True)
class BundleExpectation:
    """What the loading side can run; defaults are this code's spec and robot constants."""

    producible_terms: tuple[str, ...] = obs_spec.FULL_OBS_TERMS
    joint_names: tuple[str, ...] = C.JOINT_NAMES
    nominal_joint_pos_rad: tuple[float, ...] = tuple(C.NOMINAL_JOINT_POS.tolist())
    action_scale_rad: float = C.ACTION_SCALE_RAD
    kp_nm_per_rad: float = C.KP_NM_PER_RAD
    kd_nm_s_per_rad: float = C.KD_NM_S_PER_RAD
    torque_limit_nm: float = C.TORQUE_LIMIT_NM
    policy_rate_hz: float = C.POLICY_RATE_HZ
    height_grid_x_m: tuple[float, ...] = tuple(C.HEIGHT_MAP_X_M.tolist())
    height_grid_y_m: tuple[float, ...] = tuple(C.HEIGHT_MAP_Y_M.tolist())


@dataclass
class PolicyBundle:
    """A loaded, checked policy: `act(obs)` gives the raw action; action_spec.targets_from_action
    with `action_clip` turns it into joint targets."""

    path: Path
    metadata: dict
    term_names: tuple[str, ...]
    action_clip: float  # the training env's bound on the raw action (action.clip)
    layers: list[tuple[np.ndarray, np.ndarray]]
    activation: str
    obs_mean: np.ndarray | None
    obs_std: np.ndarray | None
    _mlp: FastMlp = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self._mlp = FastMlp(self.layers, self.activation, self.obs_mean, self.obs_std)

    @property
    def obs_size(self) -> int:
        return self._mlp.input_size

    @property
    def action_scale_rad(self) -> float:
        return float(self.metadata["action"]["scale_rad"])

    def act(self, obs: np.ndarray) -> np.ndarray:
        """obs (obs_size,) -> action (12,), or (N, obs_size) -> (N, 12); float32, a new array.

        ValueError for a wrong shape or a non-finite result (e.g. NaN in the observation).
        """
        obs = np.asarray(obs)
        if obs.shape[-1:] != (self.obs_size,) or obs.ndim > 2:
            raise ValueError(
                f"observation has shape {obs.shape}, expected ({self.obs_size},) or (N, {self.obs_size})"
            )
        action = self._mlp.forward_one(obs).copy() if obs.ndim == 1 else self._mlp.forward(obs)
        if not np.isfinite(action).all():
            raise ValueError("policy output is not finite (non-finite values in the observation?)")
        return action


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def save_bundle(
    directory: str | Path,
    layers: Sequence[tuple[np.ndarray, np.ndarray]],
    activation: str = "elu",
    obs_mean: np.ndarray | None = None,
    obs_std: np.ndarray | None = None,
    metadata_extra: Mapping | None = None,
    term_names: Sequence[str] = obs_spec.FULL_OBS_TERMS,
    *,
    action_clip: float,
) -> Path:
    """Write a bundle to `directory` (created if needed) and return its path.

    action_clip: the bound the training env clipped raw actions to (EnvConfig.clip_actions); no
    default, so an exporter cannot leave it out and the node run a different bound.
    metadata_extra: JSON-serialisable training info, stored as metadata["training"];
    expected keys: task, commit, config, iterations. The bundle is loaded back and
    checked before this returns, so a bundle that saves is one that loads.
    """
    directory = Path(directory)
    term_names = tuple(term_names)
    try:
        spec_size = obs_spec.obs_size(term_names)
    except ValueError as error:
        raise BundleError(str(error)) from None
    if activation not in ACTIVATIONS:
        raise BundleError(f"unknown activation {activation!r}; supported: {list(ACTIVATIONS)}")
    try:
        action_clip = check_action_clip(action_clip)
    except ValueError as error:
        raise BundleError(str(error)) from None
    arrays: dict[str, np.ndarray] = {}
    for i, (weight, bias) in enumerate(layers):
        arrays[f"W{i}"] = np.ascontiguousarray(weight, dtype=np.float32)
        arrays[f"b{i}"] = np.ascontiguousarray(bias, dtype=np.float32)
    if (obs_mean is None) != (obs_std is None):
        raise BundleError("give both obs_mean and obs_std, or neither")
    if obs_mean is not None:
        arrays["obs_mean"] = np.ascontiguousarray(obs_mean, dtype=np.float32)
        arrays["obs_std"] = np.ascontiguousarray(obs_std, dtype=np.float32)
    layer_sizes = _check_layers(arrays, len(layers), spec_size)

    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    weights_bytes = buffer.getvalue()
    try:
        training = json.loads(json.dumps(dict(metadata_extra or {})))
    except (TypeError, ValueError) as error:
        raise BundleError(f"metadata_extra is not JSON-serialisable: {error}") from None
    metadata = {
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        "observation": {
            "terms": obs_spec.describe_terms(term_names),
            "size": spec_size,
            "clip": obs_spec.OBS_CLIP,
        },
        "action": {
            "size": ACTION_SIZE,
            "joint_names": list(C.JOINT_NAMES),
            "nominal_joint_pos_rad": C.NOMINAL_JOINT_POS.tolist(),
            "scale_rad": C.ACTION_SCALE_RAD,
            "clip": action_clip,
        },
        "pd": {
            "kp_nm_per_rad": C.KP_NM_PER_RAD,
            "kd_nm_s_per_rad": C.KD_NM_S_PER_RAD,
            "torque_limit_nm": C.TORQUE_LIMIT_NM,
        },
        "policy_rate_hz": C.POLICY_RATE_HZ,
        "height_grid": {"x_m": C.HEIGHT_MAP_X_M.tolist(), "y_m": C.HEIGHT_MAP_Y_M.tolist()},
        "terrain_classes": list(TERRAIN_CLASSES),
        "network": {
            "activation": activation,
            "layer_sizes": layer_sizes,
            "obs_normalizer": obs_mean is not None,
        },
        "training": training,
        "weights_sha256": _sha256(weights_bytes),
    }
    directory.mkdir(parents=True, exist_ok=True)
    # Whole files or none: a reader never sees a half-written file (at worst a new policy.npz
    # with the old metadata, which the checksum refuses).
    for name, content in (
        (WEIGHTS_FILE, weights_bytes),
        (METADATA_FILE, json.dumps(metadata, indent=2) + "\n"),
    ):
        partial = directory / (name + ".partial")
        partial.write_bytes(content if isinstance(content, bytes) else content.encode())
        os.replace(partial, directory / name)
    load_bundle(directory)
    return directory


def _check_layers(arrays: Mapping[str, np.ndarray], num_layers: int, obs_size: int) -> list[int]:
    """Layer shapes chain from obs_size to ACTION_SIZE, weights finite; returns the layer sizes."""
    if num_layers < 1:
        raise BundleError("the network has no layers")
    sizes = [obs_size]
    for i in range(num_layers):
        weight, bias = arrays[f"W{i}"], arrays[f"b{i}"]
        if weight.ndim != 2 or weight.shape[0] != sizes[-1]:
            raise BundleError(
                f"layer {i}: W{i} has shape {weight.shape}, expected ({sizes[-1]}, out_features) "
                "(W is torch Linear.weight transposed)"
            )
        if bias.shape != (weight.shape[1],):
            raise BundleError(f"layer {i}: b{i} has shape {bias.shape}, expected ({weight.shape[1]},)")
        sizes.append(int(weight.shape[1]))
    if sizes[-1] != ACTION_SIZE:
        raise BundleError(f"the last layer gives {sizes[-1]} actions, expected {ACTION_SIZE}")
    for name, array in arrays.items():
        if not np.all(np.isfinite(array)):
            raise BundleError(f"{name} contains non-finite values")
    if "obs_mean" in arrays:
        for name in ("obs_mean", "obs_std"):
            if arrays[name].shape != (obs_size,):
                raise BundleError(f"{name} has shape {arrays[name].shape}, expected ({obs_size},)")
        if not np.all(arrays["obs_std"] > 0.0):
            raise BundleError("obs_std has entries <= 0")
    return sizes


def _get(metadata: Mapping, dotted: str):
    value = metadata
    for key in dotted.split("."):
        if not isinstance(value, Mapping) or key not in value:
            raise BundleError(f"{METADATA_FILE} lacks {dotted!r}")
        value = value[key]
    return value


def _close(a, b) -> bool:
    try:
        a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    except (TypeError, ValueError):
        return False
    return a.shape == b.shape and bool(np.allclose(a, b, rtol=1e-6, atol=1e-9))


def _check_terms(metadata: Mapping, expect: BundleExpectation) -> tuple[str, ...]:
    terms = _get(metadata, "observation.terms")
    if not isinstance(terms, list) or not all(isinstance(t, Mapping) and "name" in t for t in terms):
        raise BundleError("observation.terms must be a list of {name, size, scale, noise, clip}")
    names = tuple(str(t["name"]) for t in terms)
    for t in terms:
        name = t["name"]
        if name not in obs_spec.TERMS_BY_NAME:
            raise BundleError(
                f"unknown observation term {name!r}; the spec knows {list(obs_spec.FULL_OBS_TERMS)}"
            )
        if name not in expect.producible_terms:
            raise BundleError(
                f"observation term {name!r} can't be produced here (have {list(expect.producible_terms)})"
            )
        spec = obs_spec.TERMS_BY_NAME[name]
        if t.get("size") != spec.size:
            raise BundleError(f"observation term {name!r} has size {t.get('size')}, the spec has {spec.size}")
        if not _close(t.get("scale"), spec.scale_vector()):
            raise BundleError(
                f"observation term {name!r} has scale {t.get('scale')}, "
                f"the spec has {spec.scale_vector().tolist()}"
            )
        if not _close(t.get("clip"), spec.clip):
            raise BundleError(f"observation term {name!r} has clip {t.get('clip')}, the spec has {spec.clip}")
    try:
        obs_spec.spec_terms(names)
    except ValueError as error:
        raise BundleError(str(error)) from None
    if not _close(_get(metadata, "observation.clip"), obs_spec.OBS_CLIP):
        raise BundleError(
            f"observation.clip is {metadata['observation']['clip']}, the spec has {obs_spec.OBS_CLIP}"
        )
    if "heights" in names and not (
        _close(_get(metadata, "height_grid.x_m"), expect.height_grid_x_m)
        and _close(_get(metadata, "height_grid.y_m"), expect.height_grid_y_m)
    ):
        raise BundleError("height_grid x_m/y_m differ from constants.HEIGHT_MAP_X_M/Y_M")
    return names


def _check_robot(metadata: Mapping, expect: BundleExpectation) -> None:
    joint_names = tuple(_get(metadata, "action.joint_names"))
    if joint_names != expect.joint_names:
        raise BundleError(f"joint order {list(joint_names)} differs from {list(expect.joint_names)}")
    if _get(metadata, "action.size") != ACTION_SIZE:
        raise BundleError(f"action.size is {metadata['action']['size']}, expected {ACTION_SIZE}")
    checks = (
        ("policy_rate_hz", expect.policy_rate_hz, "Hz"),
        ("action.nominal_joint_pos_rad", expect.nominal_joint_pos_rad, "rad"),
        ("action.scale_rad", expect.action_scale_rad, "rad"),
        ("pd.kp_nm_per_rad", expect.kp_nm_per_rad, "N m/rad"),
        ("pd.kd_nm_s_per_rad", expect.kd_nm_s_per_rad, "N m s/rad"),
        ("pd.torque_limit_nm", expect.torque_limit_nm, "N m"),
    )
    for key, expected, unit in checks:
        value = _get(metadata, key)
        if not _close(value, expected):
            shown = list(expected) if isinstance(expected, tuple) else expected
            raise BundleError(f"{key} is {value}, this stack runs {shown} {unit}")


def _version_1_action_clip(metadata: Mapping) -> float:
    """The clip of a format-1 bundle: train.py recorded the env config, clip_actions included."""
    try:
        value = metadata["training"]["config"]["env"]["clip_actions"]
    except (KeyError, TypeError):
        raise BundleError(
            "format_version 1 bundle without training.config.env.clip_actions: its action clip is "
            "unknown; re-export it from its checkpoint (training.train --resume CKPT --iterations 0)"
        ) from None
    try:
        return check_action_clip(value)
    except ValueError as error:
        raise BundleError(f"training.config.env.clip_actions: {error}") from None


def _action_clip(metadata: Mapping) -> float:
    if metadata["format_version"] == 1:
        return _version_1_action_clip(metadata)
    try:
        return check_action_clip(_get(metadata, "action.clip"))
    except ValueError as error:
        raise BundleError(f"action.clip: {error}") from None


def load_bundle(directory: str | Path, expect: BundleExpectation | None = None) -> PolicyBundle:
    """Load and check a bundle; BundleError (one line) for anything this stack can't run."""
    expect = expect or BundleExpectation()
    directory = Path(directory)
    weights_path, metadata_path = directory / WEIGHTS_FILE, directory / METADATA_FILE
    for path in (weights_path, metadata_path):
        if not path.is_file():
            raise BundleError(f"missing {path}")
    try:
        metadata = json.loads(metadata_path.read_text())
    except (UnicodeDecodeError, ValueError) as error:
        raise BundleError(f"{metadata_path} is not valid JSON: {error}") from None
    if not isinstance(metadata, dict) or metadata.get("format") != FORMAT_NAME:
        raise BundleError(f"{metadata_path} is not a {FORMAT_NAME} (format {metadata.get('format')!r})")
    if metadata.get("format_version") not in READABLE_FORMAT_VERSIONS:
        raise BundleError(
            f"format_version {metadata.get('format_version')!r}, this loader reads "
            f"{' and '.join(map(str, READABLE_FORMAT_VERSIONS))}"
        )

    weights_bytes = weights_path.read_bytes()
    digest = _sha256(weights_bytes)
    if digest != _get(metadata, "weights_sha256"):
        raise BundleError(
            f"sha256 mismatch: {weights_path} is {digest[:12]}..., metadata says "
            f"{str(metadata['weights_sha256'])[:12]}... (file changed or truncated)"
        )
    try:
        with np.load(io.BytesIO(weights_bytes), allow_pickle=False) as npz:
            arrays = {name: npz[name] for name in npz.files}
    except (ValueError, OSError, EOFError, zipfile.BadZipFile, KeyError) as error:
        raise BundleError(f"{weights_path} is not a readable npz: {str(error).splitlines()[0]}") from None
    for name, array in arrays.items():
        if array.dtype != np.float32:
            raise BundleError(f"{name} in {WEIGHTS_FILE} is {array.dtype}, expected float32")

    term_names = _check_terms(metadata, expect)
    _check_robot(metadata, expect)
    action_clip = _action_clip(metadata)
    activation = _get(metadata, "network.activation")
    if activation not in ACTIVATIONS:
        raise BundleError(f"unknown activation {activation!r}; supported: {list(ACTIVATIONS)}")
    num_layers = sum(1 for name in arrays if name.startswith("W"))
    expected_names = {f"{p}{i}" for i in range(num_layers) for p in "Wb"}
    if _get(metadata, "network.obs_normalizer"):
        expected_names |= {"obs_mean", "obs_std"}
    if set(arrays) != expected_names:
        raise BundleError(
            f"{WEIGHTS_FILE} holds {sorted(arrays)}, expected {sorted(expected_names)} "
            "(W0, b0, ... and obs_mean/obs_std when network.obs_normalizer is true)"
        )
    sizes = _check_layers(arrays, num_layers, obs_spec.obs_size(term_names))
    if sizes != _get(metadata, "network.layer_sizes"):
        raise BundleError(
            f"network.layer_sizes is {metadata['network']['layer_sizes']}, the weights give {sizes}"
        )
    return PolicyBundle(
        path=directory,
        metadata=metadata,
        term_names=term_names,
        action_clip=action_clip,
        layers=[(arrays[f"W{i}"], arrays[f"b{i}"]) for i in range(num_layers)],
        activation=activation,
        obs_mean=arrays.get("obs_mean"),
        obs_std=arrays.get("obs_std"),
    )
