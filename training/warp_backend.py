"""MuJoCo Warp backend: the same `PhysicsBackend` on a GPU (or on Warp's CPU device, for tests).

One `mujoco_warp` Model holds every env as a world: the model variants of domain randomisation
(friction, base mass, PD gains) become per-world rows of the batched Model fields they change,
so all variants must share one structure (`VARIANT_FIELDS` are the only fields that may differ).
The terrain is one model for every env (terrain_curriculum's `attach_union_to_spec`): Warp steps
all worlds with one model, where the CPU backend gives each terrain family its own.

The StepResult stays on the device: torch tensors (float32) on `torch_device`, made from
zero-copy torch views of Warp's arrays by the same `SensorReadout` as the CPU backend, and the env
keeps its bookkeeping there (training/env.py). Per policy step nothing of the state crosses to the
host; the joint targets come in as a device tensor. Resets, pushes and variants write the rows of
their envs only, from host numpy. The fatal-overflow flags come back as 4 bools per step, read one
step late on CUDA so that the check never waits for the device. On CUDA the `decimation` physics
steps and the sensor copies of one policy step run as one captured CUDA graph.

MuJoCo Warp has no no-slip pass: build the model with `friction_model="elliptic"`
(solo12_description.mujoco_model.FRICTION_MODELS).
"""

import contextlib

import mujoco
import numpy as np
import torch
from solo12_description import mujoco_model

from training.backend import SensorReadout, StepResult, _layout

# The MjModel fields make_model_variants changes (training/randomisation.py): per world on Warp.
VARIANT_FIELDS = ("geom_friction", "body_mass", "actuator_gainprm", "actuator_biasprm")
# Fields a variant may not change: anything else that shapes the physics. Compared at start-up.
_CHECKED_FIELDS = (
    "opt.timestep",
    "geom_type",
    "geom_size",
    "geom_pos",
    "geom_contype",
    "geom_conaffinity",
    "geom_solref",
    "geom_priority",
    "body_pos",
    "body_inertia",
    "dof_damping",
    "dof_frictionloss",
    "hfield_data",
)
# Per-world contact and constraint capacity. A standing SOLO12 on a heightfield has 4-8 contacts
# (a foot sphere meets up to 2 hfield prisms); a fallen one with base and thighs on a box field
# up to ~30. An elliptic contact of condim 3 takes 3 constraint rows, plus the joint limits.
DEFAULT_NCONMAX = 48
DEFAULT_NJMAX = 192


def _field(model: mujoco.MjModel, name: str) -> np.ndarray:
    obj = model
    for part in name.split("."):
        obj = getattr(obj, part)
    return np.asarray(obj)


def check_variants(models: list[mujoco.MjModel]) -> None:
    """Variants on one Warp model: one layout, and equal outside VARIANT_FIELDS (ValueError)."""
    if not models:
        raise ValueError("need at least one MjModel")
    layouts = {_layout(m) + (m.nq, m.nv, m.nu, m.nsensordata) for m in models}
    if len(layouts) != 1:
        raise ValueError(
            f"MuJoCo Warp steps every env with one model structure; variants differ in layout {layouts}: "
            "build one model for every env (terrain attach_union_to_spec)"
        )
    for name in _CHECKED_FIELDS:
        base = _field(models[0], name)
        for i, m in enumerate(models[1:], start=1):
            if not np.array_equal(base, _field(m, name)):
                raise ValueError(f"model variant {i} differs in {name}, which the Warp backend cannot batch")
    if models[0].opt.noslip_iterations > 0:
        raise ValueError(
            "MuJoCo Warp has no no-slip pass: build the model with friction_model='elliptic' "
            "(solo12_description.mujoco_model)"
        )


class MujocoWarpBackend:
    """`models`: variants of one robot-and-terrain model, each env uses one of them (resets choose)."""

    one_model_for_all_envs = True

    def __init__(
        self,
        models: list[mujoco.MjModel],
        num_envs: int,
        decimation: int,
        device: str = "cuda:0",
        nconmax: int = DEFAULT_NCONMAX,
        njmax: int = DEFAULT_NJMAX,
    ) -> None:
        import mujoco_warp as mjw  # imported here: the CPU path never needs warp
        import warp as wp

        check_variants(models)
        self._wp, self._mjw = wp, mjw
        self.models = models
        self.num_envs = num_envs
        self.decimation = decimation
        self.physics_dt_s = float(models[0].opt.timestep)
        self.device = device
        base = models[0]
        self.readout = SensorReadout(base)
        self.nsensordata = base.nsensordata
        home = mujoco.MjData(base)
        mujoco_model.reset_to_home(base, home)
        with wp.ScopedDevice(device):
            self.model = mjw.put_model(base, batch_sizes={f: num_envs for f in VARIANT_FIELDS})
            self.data = mjw.put_data(base, home, nworld=num_envs, nconmax=nconmax, njmax=njmax)
            self._sensor_substeps = wp.zeros(decimation * num_envs * base.nsensordata, dtype=float)
        # Zero-copy torch views of the device arrays the env writes and reads.
        t = wp.to_torch
        # On CUDA every device write and launch goes on one stream, torch's and Warp's alike, so
        # the env's writes (targets, resets) are ordered before the step that reads them. A stream
        # of its own: CUDA graphs cannot be captured on the legacy default stream.
        self._torch_stream = torch.cuda.Stream(device) if wp.get_device(device).is_cuda else None
        if self._torch_stream is not None:
            wp.synchronize_device(device)
        self._qpos, self._qvel, self._ctrl = t(self.data.qpos), t(self.data.qvel), t(self.data.ctrl)
        self._warmstart = t(self.data.qacc_warmstart)
        self._mocap_pos = t(self.data.mocap_pos) if base.nmocap else None
        self._overflow = t(self.data.overflow)
        self._sensors = t(self._sensor_substeps).view(decimation, num_envs, base.nsensordata)
        self._variant_rows = {
            f: torch.tensor(np.stack([np.asarray(getattr(m, f)) for m in models]), dtype=torch.float32)
            for f in VARIANT_FIELDS
        }
        self._variant_views = {f: t(getattr(self.model, f)) for f in VARIANT_FIELDS}
        self.nmocap = base.nmocap
        self.variant_of_env = np.zeros(num_envs, dtype=np.int64)
        self.set_model_variant(np.arange(num_envs), np.zeros(num_envs, dtype=np.int64))
        self._graph = None
        self.torch_device = str(self._qpos.device)
        kinds = mjw.OverflowType  # solver iteration limits are not fatal; lost contacts are
        self._fatal_bits = [int(k) for k in (kinds.NEFC, kinds.BROADPHASE, kinds.NARROWPHASE, kinds.HFIELD)]
        self._fatal_bits_t = torch.tensor(
            self._fatal_bits, dtype=self._overflow.dtype, device=self._qpos.device
        )
        # On CUDA each step's flags go to pinned host memory without waiting; the next step reads them.
        self._overflow_seen = torch.zeros(len(self._fatal_bits), dtype=torch.bool)
        self._overflow_event = None
        if self._torch_stream is not None:
            self._overflow_seen = self._overflow_seen.pin_memory()
            self._overflow_event = torch.cuda.Event()

    def _on_stream(self) -> contextlib.AbstractContextManager:
        """Warp's device and, on CUDA, the backend's stream, ordered both ways with the caller's
        current stream: the env's tensors (targets, on its stream) are written before the backend
        reads them, and the env reads the state only after the backend's work on it."""
        stack = contextlib.ExitStack()
        stack.enter_context(self._wp.ScopedDevice(self.device))
        if self._torch_stream is not None:
            caller = torch.cuda.current_stream(self._torch_stream.device)
            self._torch_stream.wait_stream(caller)
            stack.callback(caller.wait_stream, self._torch_stream)  # runs last, back on the caller's
            stack.enter_context(torch.cuda.stream(self._torch_stream))
            stack.enter_context(self._wp.ScopedStream(self._wp.stream_from_torch(self._torch_stream)))
        return stack

    def _ids(self, env_ids: np.ndarray) -> torch.Tensor:
        return torch.as_tensor(np.asarray(env_ids, dtype=np.int64), device=self._qpos.device)

    def _rows(self, values: np.ndarray) -> torch.Tensor:
        if isinstance(values, torch.Tensor):
            return values.to(self._qpos.device, self._qpos.dtype)
        return torch.as_tensor(np.asarray(values), dtype=self._qpos.dtype).to(self._qpos.device)

    def set_state(self, env_ids: np.ndarray, qpos: np.ndarray, qvel: np.ndarray) -> None:
        with self._on_stream():
            ids = self._ids(env_ids)
            self._qpos[ids] = self._rows(qpos)
            self._qvel[ids] = self._rows(qvel)
            self._warmstart[ids] = 0.0  # a new episode: no solver warm start from the last one

    def add_base_velocity(self, env_ids: np.ndarray, delta_lin_vel_world_mps: np.ndarray) -> None:
        with self._on_stream():
            ids = self._ids(env_ids)
            self._qvel[ids, :3] += self._rows(delta_lin_vel_world_mps)

    def set_model_variant(self, env_ids: np.ndarray, variant_ids: np.ndarray) -> None:
        self.variant_of_env[env_ids] = variant_ids
        variants = torch.as_tensor(np.asarray(variant_ids, dtype=np.int64))
        with self._on_stream():
            ids = self._ids(env_ids)
            for name, view in self._variant_views.items():
                view[ids] = self._variant_rows[name][variants].to(view.device, view.dtype)

    def set_mocap_pos(self, env_ids: np.ndarray, positions_m: np.ndarray) -> None:
        """(n, nmocap, 3) world positions of the mocap bodies in envs env_ids, from the next step on."""
        positions = np.asarray(positions_m, dtype=np.float64)
        if positions.shape != (len(env_ids), self.nmocap, 3):
            expected = (len(env_ids), self.nmocap, 3)
            raise ValueError(f"mocap positions of shape {positions.shape}: expected {expected}")
        if self.nmocap:
            with self._on_stream():
                self._mocap_pos[self._ids(env_ids)] = self._rows(positions)

    def _substeps(self) -> None:
        wp, n = self._wp, self.num_envs * self.nsensordata
        for k in range(self.decimation):
            self._mjw.step(self.model, self.data)
            wp.copy(self._sensor_substeps, self.data.sensordata, dest_offset=k * n, src_offset=0, count=n)

    def step(self, joint_targets_rad: torch.Tensor) -> StepResult:
        """One policy step from (N, 12) joint targets (a device tensor; numpy is copied in)."""
        wp = self._wp
        if self._torch_stream is not None:
            self._check_overflow()  # of the last step
        with self._on_stream():
            self._ctrl[:] = self._rows(joint_targets_rad)
            if self._graph is not None:
                wp.capture_launch(self._graph)
            else:
                self._substeps()  # the first call compiles the kernels
                if self._torch_stream is not None:
                    with wp.ScopedCapture() as capture:
                        self._substeps()
                    self._graph = capture.graph
            seen = ((self._overflow[:, None] & self._fatal_bits_t) != 0).any(dim=0)
            self._overflow_seen.copy_(seen, non_blocking=self._torch_stream is not None)
            if self._overflow_event is not None:
                self._overflow_event.record(self._torch_stream)
        # On the caller's stream (its tensors are made and freed there): copies of the state (the
        # views change with the next step, a reset or a push); the sensor view is only gathered from.
        result = self.readout.result(self._qpos.clone(), self._qvel.clone(), self._sensors.permute(1, 0, 2))
        if self._torch_stream is None:
            self._check_overflow()  # Warp's CPU device: the flags are there already
        return result

    def _check_overflow(self) -> None:
        """Raise for the fatal overflow flags of the last step (on CUDA: waits for their copy)."""
        if self._overflow_event is not None:
            self._overflow_event.synchronize()  # no-op before the first record
        overflow = 0
        for bit, seen in zip(self._fatal_bits, self._overflow_seen.tolist(), strict=True):
            overflow |= bit if seen else 0
        if overflow:
            raise RuntimeError(
                f"MuJoCo Warp contact or constraint buffers overflowed (OverflowType {overflow}): "
                "raise nconmax/njmax (training.warp_backend DEFAULT_NCONMAX, DEFAULT_NJMAX)"
            )

    def close(self) -> None:
        self._graph = None
