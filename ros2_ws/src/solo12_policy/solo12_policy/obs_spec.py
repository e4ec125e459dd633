"""The policy observation, once: layout, scales, noise, clips and the builder (paper Table II).

One ordered spec drives the training env, its noise vector, the policy bundle's
metadata and the policy node, so the vector can't drift between them. ROS-free;
every function takes a leading batch axis (..., n) or a single robot (n,).

Layout (741 values): base_lin_vel 3, base_ang_vel 3, projected_gravity 3,
commands 3, joint_pos 12, joint_vel 12, actions 12, heights 693 (33 x 21 grid
of constants.HEIGHT_MAP_*, flat index ix * 21 + iy). The no-height-map
baseline names every term but "heights" (48 values); a subset always keeps
the spec's order.

Conventions (legged_gym `compute_observations`): each term is scaled, then
clipped to its own `clip` (a bound on the *scaled* value), then the whole
vector is clipped to +-OBS_CLIP. Noise is given in physical units before
scaling, so its amplitude in the observation is noise * noise_level * scale
(legged_gym `_get_noise_scale_vec`), uniform in [-1, 1] times that.

The builder takes numpy (float64 arithmetic, float32 out: what the policy node runs) or torch
tensors (the training env on the physics device: the tensors' own dtype, on their device), one
formula for both (solo12_description.arrays).
"""

import functools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from solo12_description import constants as C
from solo12_description.arrays import as_float, constant, is_numpy, namespace

OBS_CLIP = 100.0  # legged_gym clip_observations, on the whole scaled vector
HEIGHT_SCALE = 5.0
HEIGHT_CLIP_M = 0.25  # clip(base_z - NOMINAL_BASE_HEIGHT_M - h) to +-0.25 m before scaling


@dataclass(frozen=True)
class ObsTerm:
    """One named block of the observation.

    scale: one factor for the whole term, or one per element.
    noise: uniform noise amplitude in the term's physical units, before scaling.
    clip: bound on the scaled value of this term.
    """

    name: str
    size: int
    scale: float | tuple[float, ...]
    noise: float
    clip: float

    def scale_vector(self) -> np.ndarray:
        """Per-element scale, shape (size,)."""
        return np.broadcast_to(np.asarray(self.scale, dtype=np.float64), (self.size,)).copy()


OBS_TERMS: tuple[ObsTerm, ...] = (
    ObsTerm("base_lin_vel", 3, 2.0, 0.1, OBS_CLIP),  # m/s, base frame
    ObsTerm("base_ang_vel", 3, 0.25, 0.2, OBS_CLIP),  # rad/s, base frame
    ObsTerm("projected_gravity", 3, 1.0, 0.05, OBS_CLIP),  # unit vector, base frame
    ObsTerm("commands", 3, (2.0, 2.0, 0.25), 0.0, OBS_CLIP),  # vx, vy (m/s), yaw rate (rad/s)
    ObsTerm("joint_pos", 12, 1.0, 0.01, OBS_CLIP),  # q - NOMINAL_JOINT_POS (rad)
    ObsTerm("joint_vel", 12, 0.05, 1.5, OBS_CLIP),  # rad/s
    ObsTerm("actions", 12, 1.0, 0.0, OBS_CLIP),  # previous raw policy action
    ObsTerm("heights", C.HEIGHT_MAP_SIZE, HEIGHT_SCALE, 0.1, HEIGHT_CLIP_M * HEIGHT_SCALE),  # m
)
TERMS_BY_NAME: dict[str, ObsTerm] = {term.name: term for term in OBS_TERMS}
FULL_OBS_TERMS: tuple[str, ...] = tuple(term.name for term in OBS_TERMS)
BASELINE_OBS_TERMS: tuple[str, ...] = tuple(name for name in FULL_OBS_TERMS if name != "heights")


@dataclass
class RobotState:
    """What the observation needs of the robot, batch shape (...) in front of each array.

    base_quat_xyzw is world <- base (ROS / PyBullet order); velocities are in the base frame.
    """

    base_pos_m: np.ndarray  # (..., 3) in the world (odom) frame
    base_quat_xyzw: np.ndarray  # (..., 4)
    base_lin_vel_body_mps: np.ndarray  # (..., 3)
    base_ang_vel_body_radps: np.ndarray  # (..., 3)
    joint_pos_rad: np.ndarray  # (..., 12), constants.JOINT_NAMES order
    joint_vel_radps: np.ndarray  # (..., 12)


def spec_terms(term_names: Sequence[str]) -> tuple[ObsTerm, ...]:
    """The spec's terms for these names; ValueError for unknown, repeated or reordered names."""
    names = tuple(term_names)
    unknown = [name for name in names if name not in TERMS_BY_NAME]
    if unknown:
        raise ValueError(f"unknown observation term(s) {unknown}; the spec knows {list(FULL_OBS_TERMS)}")
    if len(set(names)) != len(names):
        raise ValueError(f"observation terms repeat a name: {list(names)}")
    order = [FULL_OBS_TERMS.index(name) for name in names]
    if order != sorted(order):
        expected = [name for name in FULL_OBS_TERMS if name in names]
        raise ValueError(f"observation terms {list(names)} are not in the spec's order {expected}")
    if not names:
        raise ValueError("an observation needs at least one term")
    return tuple(TERMS_BY_NAME[name] for name in names)


def obs_size(term_names: Sequence[str] = FULL_OBS_TERMS) -> int:
    """Length of the observation made of these terms (741 for the full spec, 48 for the baseline)."""
    return sum(term.size for term in spec_terms(term_names))


def term_slices(term_names: Sequence[str] = FULL_OBS_TERMS) -> dict[str, slice]:
    """Where each named term sits in the observation vector."""
    slices, start = {}, 0
    for term in spec_terms(term_names):
        slices[term.name] = slice(start, start + term.size)
        start += term.size
    return slices


def _concat_per_term(term_names: Sequence[str], values_of_term) -> np.ndarray:
    return np.concatenate([values_of_term(term) for term in spec_terms(term_names)])


def scale_vector(term_names: Sequence[str] = FULL_OBS_TERMS) -> np.ndarray:
    """Per-element observation scale, shape (obs_size,)."""
    return _concat_per_term(term_names, ObsTerm.scale_vector)


def clip_vector(term_names: Sequence[str] = FULL_OBS_TERMS) -> np.ndarray:
    """Per-element bound on the scaled observation, shape (obs_size,)."""
    return _concat_per_term(term_names, lambda term: np.full(term.size, min(term.clip, OBS_CLIP)))


def noise_vector(term_names: Sequence[str] = FULL_OBS_TERMS, noise_level: float = 1.0) -> np.ndarray:
    """Uniform noise amplitude per element in observation units: noise * noise_level * scale."""
    if not np.isfinite(noise_level) or noise_level < 0.0:
        raise ValueError(f"noise_level must be finite and >= 0, got {noise_level}")
    return _concat_per_term(term_names, lambda term: term.noise * noise_level * term.scale_vector())


@functools.lru_cache(maxsize=32)
def _noise_amplitude_f32(term_names: tuple[str, ...], noise_level: float) -> np.ndarray:
    """noise_vector as float32, once per term list (add_noise runs every training step)."""
    amplitude = noise_vector(term_names, noise_level).astype(np.float32)
    amplitude.setflags(write=False)
    return amplitude


def add_noise(
    obs: np.ndarray,
    rng,
    term_names: Sequence[str] = FULL_OBS_TERMS,
    noise_level: float = 1.0,
) -> np.ndarray:
    """obs + U(-1, 1) * noise_vector, clipped again to +-OBS_CLIP (legged_gym order).

    rng: a numpy Generator for numpy obs, a torch.Generator on the obs' device for torch obs (the
    draws are the one step that differs between the two).
    """
    amplitude = _noise_amplitude_f32(tuple(term_names), float(noise_level))
    if tuple(obs.shape[-1:]) != amplitude.shape:
        raise ValueError(f"observation has shape {tuple(obs.shape)}, expected (..., {amplitude.size})")
    xp = namespace(obs)
    # float32 throughout, in place: the training env adds noise to 1024 x 741 values every step.
    if is_numpy(xp):
        noisy = rng.random(obs.shape, dtype=np.float32)
    else:
        noisy = xp.rand(obs.shape, generator=rng, dtype=obs.dtype, device=obs.device)
    noisy *= 2.0
    noisy -= 1.0
    noisy *= constant(amplitude, obs)
    noisy += obs
    if is_numpy(xp):
        return np.clip(noisy, -OBS_CLIP, OBS_CLIP, out=noisy)
    return xp.clip(noisy, -OBS_CLIP, OBS_CLIP)


def describe_terms(term_names: Sequence[str] = FULL_OBS_TERMS) -> list[dict]:
    """JSON-ready description of the terms (what a policy bundle stores)."""
    return [
        {
            "name": term.name,
            "size": term.size,
            "scale": term.scale_vector().tolist(),
            "noise": term.noise,
            "clip": term.clip,
        }
        for term in spec_terms(term_names)
    ]


def projected_gravity(quat_xyzw: np.ndarray) -> np.ndarray:
    """Gravity direction in the base frame, R^T (0, 0, -1), for world <- base quaternions (..., 4).

    Quaternions are normalised first (IMU quaternions drift off unit length).
    """
    xp = namespace(quat_xyzw)
    q = as_float(xp, quat_xyzw)
    if tuple(q.shape[-1:]) != (4,):
        raise ValueError(f"quaternion has shape {tuple(q.shape)}, expected (..., 4) in x y z w order")
    norm = xp.sqrt(xp.sum(q * q, axis=-1, keepdims=True))  # np.linalg.norm's own sum
    # On a device this test would wait for the device; there a zero quaternion gives non-finite
    # values, which build_observation's check reports.
    if is_numpy(xp) and not np.all(norm > 1e-9):
        raise ValueError("quaternion of zero length or non-finite; expected a rotation in x y z w order")
    unit = q / norm
    x, y, z, w = (unit[..., i] for i in range(4))
    # Third row of R (x y z w), i.e. R^T e_z, negated. R[2] = (2(xz - wy), 2(yz + wx), 1 - 2(x^2 + y^2)).
    return -xp.stack((2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)), axis=-1)


@functools.lru_cache(maxsize=32)
def _layout(term_names: tuple[str, ...]) -> tuple[tuple[ObsTerm, ...], np.ndarray, np.ndarray, np.ndarray]:
    """Terms, per-element scale and clip bounds of a layout, computed once per layout."""
    terms = spec_terms(term_names)
    scale, upper = scale_vector(term_names), clip_vector(term_names)
    lower = -upper
    for array in (scale, lower, upper):
        array.flags.writeable = False  # shared by every call
    return terms, scale, lower, upper


# Which inputs each term is made of, to name the culprit of a non-finite value.
_INPUTS_OF_TERM = {
    "base_lin_vel": ("state.base_lin_vel_body_mps",),
    "base_ang_vel": ("state.base_ang_vel_body_radps",),
    "projected_gravity": ("state.base_quat_xyzw",),
    "commands": ("command",),
    "joint_pos": ("state.joint_pos_rad",),
    "joint_vel": ("state.joint_vel_radps",),
    "actions": ("last_action",),
    "heights": ("state.base_pos_m", "terrain_heights_m"),
}


def build_observation(
    state: RobotState,
    command: np.ndarray,
    last_action: np.ndarray,
    terrain_heights_m: np.ndarray | None,
    term_names: Sequence[str] = FULL_OBS_TERMS,
    check_finite: bool = True,
) -> np.ndarray:
    """The scaled, clipped observation (..., obs_size(term_names)) as float32.

    command: (..., 3) vx, vy (m/s), yaw rate (rad/s). last_action: (..., 12) the previous
    raw policy output. terrain_heights_m: (..., 693) absolute terrain heights (m) of the
    yaw-aligned grid around the base, needed only when "heights" is named.
    ValueError (naming the input) for a wrong shape or, with check_finite, a non-finite value.
    """
    names = tuple(term_names)
    terms, scale, lower, upper = _layout(names)
    xp = namespace(state.base_pos_m, state.base_quat_xyzw, state.joint_pos_rad, command, last_action)
    base_pos = as_float(xp, state.base_pos_m)
    if base_pos.ndim < 1 or base_pos.shape[-1] != 3:
        raise ValueError(f"state.base_pos_m has shape {tuple(base_pos.shape)}, expected (..., 3)")
    batch = tuple(base_pos.shape[:-1])
    nj = C.NUM_JOINTS
    inputs = {
        "state.base_pos_m": (base_pos, 3),
        "state.base_quat_xyzw": (state.base_quat_xyzw, 4),
        "state.base_lin_vel_body_mps": (state.base_lin_vel_body_mps, 3),
        "state.base_ang_vel_body_radps": (state.base_ang_vel_body_radps, 3),
        "state.joint_pos_rad": (state.joint_pos_rad, nj),
        "state.joint_vel_radps": (state.joint_vel_radps, nj),
        "command": (command, 3),
        "last_action": (last_action, nj),
    }
    if "heights" in names:
        if terrain_heights_m is None:
            raise ValueError("the observation names 'heights' but no terrain_heights_m were given")
        inputs["terrain_heights_m"] = (terrain_heights_m, C.HEIGHT_MAP_SIZE)
    a = {}
    for name, (value, size) in inputs.items():
        array = as_float(xp, value, like=base_pos)
        if tuple(array.shape) != batch + (size,):
            raise ValueError(f"{name} has shape {tuple(array.shape)}, expected {batch + (size,)}")
        a[name] = array
    # On a device each test of the values waits for the device: there one test, of the result
    # (a non-finite quaternion makes the gravity term non-finite).
    on_host = is_numpy(xp)

    def raw_term(name: str) -> np.ndarray:
        # The term's physical value before scaling.
        if name == "base_lin_vel":
            return a["state.base_lin_vel_body_mps"]
        if name == "base_ang_vel":
            return a["state.base_ang_vel_body_radps"]
        if name == "projected_gravity":
            quat = a["state.base_quat_xyzw"]
            if check_finite and on_host and not np.isfinite(quat).all():  # else its normalisation fails first
                raise ValueError("state.base_quat_xyzw contains non-finite values")
            return projected_gravity(quat)
        if name == "commands":
            return a["command"]
        if name == "joint_pos":
            return a["state.joint_pos_rad"] - constant(C.NOMINAL_JOINT_POS, base_pos)
        if name == "joint_vel":
            return a["state.joint_vel_radps"]
        if name == "actions":
            return a["last_action"]
        if name == "heights":
            return a["state.base_pos_m"][..., 2:3] - C.NOMINAL_BASE_HEIGHT_M - a["terrain_heights_m"]
        raise AssertionError(f"spec term {name!r} has no builder")  # spec and builder out of step

    raw = xp.concat([raw_term(term.name) for term in terms], axis=-1)
    if check_finite and not bool(xp.all(xp.isfinite(raw))):
        bad = [n for t in terms for n in _INPUTS_OF_TERM[t.name] if not bool(xp.all(xp.isfinite(a[n])))]
        raise ValueError(f"{', '.join(dict.fromkeys(bad)) or 'an input'} contains non-finite values")
    # Scale, then clip each element to its term's bound (heights +-1.25, the rest +-OBS_CLIP).
    raw = xp.clip(raw * constant(scale, raw), constant(lower, raw), constant(upper, raw))
    return xp.astype(raw, xp.float32)
