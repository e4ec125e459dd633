"""Physics backends of the vectorised env: N SOLO12s stepped in batch, read back from sensors only.

The env talks to a backend through `PhysicsBackend` (set states, step joint targets for one policy
step, read `StepResult`), so the MuJoCo Warp backend (training/warp_backend.py) replaces the CPU
one without touching the env. The CPU backend uses one persistent `mujoco.rollout.Rollout` thread pool with
one MjData per thread; the position actuators of the model are the PD law with the torque limit,
evaluated every physics step, so ctrl = joint targets q* held for `decimation` steps.
A backend's StepResult holds numpy arrays (float64, on the host: the CPU backend) or torch tensors
on the physics device (`torch_device`, MuJoCo Warp), and the env keeps its bookkeeping there.
"""

import dataclasses
from dataclasses import dataclass
from typing import Protocol

import mujoco
import numpy as np
from mujoco import rollout
from solo12_description import constants as C
from solo12_description import mujoco_model
from solo12_description.arrays import constant, namespace

from training.host_device import to_host
from training.kinematics import rotate_world_to_base

STATE_SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS  # time, qpos, qvel (no activations in this model)
CONTACT_BODIES = (C.BASE_LINK,) + C.THIGH_LINKS
# A foot stumbles when its net contact force is mostly horizontal: it pushes into a vertical face
# (a box, a riser) instead of standing on ground. A foot on ground meets a force inside its
# friction cone, horizontal <= mu x vertical, and training's friction stays <= 1.25
# (randomisation.py), so a ratio of 2 never flags a foot on ground, however it slips. The floor
# of 2 N ignores grazing touches (a standing SOLO12 foot carries ~6 N).
STUMBLE_FORCE_RATIO = 2.0
STUMBLE_MIN_FORCE_N = 2.0


@dataclass
class StepResult:
    """Batch state after one policy step; per-substep arrays where a max/mean over substeps matters.
    numpy arrays, or torch tensors on the physics device (PhysicsBackend.torch_device)."""

    qpos: np.ndarray  # (N, 19) world: base xyz, quat wxyz, joints
    qvel: np.ndarray  # (N, 18) free joint: world linear, base-frame angular; joints
    base_lin_vel_local_mps: np.ndarray  # (N, 3)
    base_gyro_radps: np.ndarray  # (N, 3)
    joint_torque_nm: np.ndarray  # (N, 12) of the last substep
    # Sensor readings below are those mj_step computed before its last integration (5 ms old).
    foot_pos_world_m: np.ndarray  # (N, 4, 3)
    foot_vel_world_mps: np.ndarray  # (N, 4, 3)
    foot_force_n: np.ndarray  # (N, 4) max over substeps
    foot_net_force_n: np.ndarray  # (N, 4, 3) world frame, on the ground (- on the foot), last substep
    foot_stumble: np.ndarray  # (N, 4) bool, any substep (STUMBLE_FORCE_RATIO)
    base_contact: np.ndarray  # (N,) bool, any substep
    thigh_contact: np.ndarray  # (N, 4) bool, any substep


def host_copy(res: StepResult) -> StepResult:
    """A numpy copy of a StepResult (floats as float64): what the Warp backend returned before the
    env's bookkeeping moved to the device; for evaluators and tests that read it on the host."""

    def host(values) -> np.ndarray:
        if isinstance(values, np.ndarray):
            return values.copy()
        array = to_host(values)  # a CPU tensor: a view of its memory, so astype/copy make the copy
        return array.astype(np.float64) if array.dtype.kind == "f" else array.copy()

    return StepResult(**{f.name: host(getattr(res, f.name)) for f in dataclasses.fields(res)})


class PhysicsBackend(Protocol):
    num_envs: int
    decimation: int
    physics_dt_s: float
    # True: every env steps on the same model structure (Warp), so the env gives each env a
    # friction/mass variant only; False: also the model of its terrain family (CPU).
    one_model_for_all_envs: bool
    # None: StepResults are numpy on the host; else torch tensors on this torch device, where the
    # env then keeps its per-step arrays too. set_state & co. take host numpy rows either way.
    torch_device: str | None

    def set_state(self, env_ids: np.ndarray, qpos: np.ndarray, qvel: np.ndarray) -> None: ...

    def add_base_velocity(self, env_ids: np.ndarray, delta_lin_vel_world_mps: np.ndarray) -> None: ...

    def set_model_variant(self, env_ids: np.ndarray, variant_ids: np.ndarray) -> None: ...

    def set_mocap_pos(self, env_ids: np.ndarray, positions_m: np.ndarray) -> None: ...

    def step(self, joint_targets_rad: np.ndarray) -> StepResult: ...  # (N, 12), on torch_device if set

    def close(self) -> None: ...


def add_contact_sensors(spec: mujoco.MjSpec) -> None:
    """Contact sensors on the base and thighs (found count) and on the feet (net force, world
    frame): the rollout API returns no mjData.contact."""
    for body in CONTACT_BODIES:
        spec.add_sensor(
            name=body + "_contact",
            type=mujoco.mjtSensor.mjSENS_CONTACT,
            objtype=mujoco.mjtObj.mjOBJ_BODY,
            objname=body,
            intprm=[1, 0, 1],  # data = found; no reduction; one slot
        )
    for foot in C.FOOT_NAMES:
        spec.add_sensor(
            name=foot + "_net_force",
            type=mujoco.mjtSensor.mjSENS_CONTACT,
            objtype=mujoco.mjtObj.mjOBJ_BODY,
            objname=foot,
            intprm=[2, 3, 1],  # data = force; reduce = net force, in the world frame; one slot
        )


def stumbling(net_force_n: np.ndarray) -> np.ndarray:
    """(..., 3) net contact forces of feet -> (...) bool: mostly horizontal (STUMBLE_FORCE_RATIO)."""
    xp = namespace(net_force_n)
    planar = net_force_n[..., :2]
    horizontal = xp.sqrt(xp.sum(planar * planar, axis=-1))  # np.linalg.norm's own sum
    vertical = xp.abs(net_force_n[..., 2])
    return (horizontal > STUMBLE_FORCE_RATIO * vertical) & (horizontal > STUMBLE_MIN_FORCE_N)


def disable_self_collisions(model: mujoco.MjModel) -> None:
    """Robot geoms collide with the world's geoms (floor, terrain, the terrain's mocap boxes) only,
    not with each other.

    Measured under random actions: the leg-leg mesh pairs cost ~40 % of the step; walking
    policies hardly touch leg to leg, and thigh/base contacts with the ground stay detected.
    """
    body = model.geom_bodyid
    world = (body == 0) | (model.body_mocapid[body] >= 0)
    model.geom_contype[:] = np.where(world, 0, 1)
    model.geom_conaffinity[:] = np.where(world, 1, 0)


class SensorReadout:
    """Where each reading sits in a model's sensordata, and the batch `StepResult` of one policy
    step from it: every backend reads the same sensors the same way."""

    def __init__(self, model: mujoco.MjModel) -> None:
        s = mujoco_model.sensor_slices(model)
        self._foot_pos = [s[f + "_pos"] for f in C.FOOT_NAMES]
        self._foot_vel = [s[f + "_vel"] for f in C.FOOT_NAMES]
        self._foot_touch = np.array([s[f + "_touch"].start for f in C.FOOT_NAMES])
        self._torque = np.array([s[j + "_torque"].start for j in C.JOINT_NAMES])
        self._contact = np.array([s[b + "_contact"].start for b in CONTACT_BODIES])
        self._foot_net_force = np.array([s[f + "_net_force"].start + np.arange(3) for f in C.FOOT_NAMES])

    def result(self, qpos: np.ndarray, qvel: np.ndarray, sensors: np.ndarray) -> StepResult:
        """qpos (N, nq), qvel (N, nv) after the step; sensors (N, substeps, nsensordata); numpy, or
        torch tensors on one device (the result is then on that device, in their dtype)."""
        xp = namespace(qpos, sensors)

        def at(index: np.ndarray):  # index arrays go to the device once
            return constant(index, sensors, dtype=xp.int64)

        last = sensors[:, -1]
        contacts = xp.max(sensors[:, :, at(self._contact)], axis=1) > 0.5
        # Base velocities from the state, not the sensors: mj_step evaluates sensors before it
        # integrates, so sensordata lags the returned state by one physics step. The free joint's
        # linear velocity is in the world frame, its angular velocity in the base frame.
        return StepResult(
            qpos=qpos,
            qvel=qvel,
            base_lin_vel_local_mps=rotate_world_to_base(qpos[:, 3:7], qvel[:, :3]),
            base_gyro_radps=xp.asarray(qvel[:, 3:6], copy=True),
            joint_torque_nm=last[:, at(self._torque)],
            foot_pos_world_m=xp.stack([last[:, s] for s in self._foot_pos], axis=1),
            foot_vel_world_mps=xp.stack([last[:, s] for s in self._foot_vel], axis=1),
            foot_force_n=xp.max(sensors[:, :, at(self._foot_touch)], axis=1),
            foot_net_force_n=last[:, at(self._foot_net_force)],
            foot_stumble=xp.any(stumbling(sensors[:, :, at(self._foot_net_force)]), axis=1),
            base_contact=contacts[:, 0],
            thigh_contact=contacts[:, 1:],
        )


def _layout(model: mujoco.MjModel) -> tuple[int, ...]:
    """What an MjData's memory layout depends on, beyond the size signature all variants share."""
    return (model.nbody, model.ngeom, model.nmocap, model.nhfield, model.nhfielddata, model.nmesh)


class MujocoRolloutBackend:
    """CPU backend: `models` are variants (friction, mass; terrain model families, see
    terrain_curriculum.MatrixTerrain) of one robot model, each env uses one of them.

    rollout needs its MjData to match the models it steps, so envs whose models differ in
    layout (a family with extra static geoms) are stepped in one rollout call per layout.
    """

    one_model_for_all_envs = False
    torch_device = None  # numpy StepResults

    def __init__(
        self, models: list[mujoco.MjModel], num_envs: int, decimation: int, nthread: int = 2
    ) -> None:
        if not models:
            raise ValueError("need at least one MjModel")
        sizes = {(m.nq, m.nv, m.nu, m.nsensordata) for m in models}
        if len(sizes) != 1:
            raise ValueError(f"model variants differ in size signature: {sizes}")
        self.models = models
        self.num_envs = num_envs
        self.decimation = decimation
        self.physics_dt_s = float(models[0].opt.timestep)
        self.nthread = nthread
        m = models[0]
        self._layouts = [_layout(model) for model in models]
        first_of_layout = {}
        for model, layout in zip(models, self._layouts, strict=True):
            first_of_layout.setdefault(layout, model)
        self._datas = {
            layout: [mujoco.MjData(model) for _ in range(max(1, nthread))]
            for layout, model in first_of_layout.items()
        }
        self._rollout = rollout.Rollout(nthread=nthread)
        self.nstate = mujoco.mj_stateSize(m, STATE_SPEC)
        data = mujoco.MjData(m)
        mujoco_model.reset_to_home(m, data)
        home = np.zeros(self.nstate)
        mujoco.mj_getState(m, data, home, STATE_SPEC)
        self.state = np.tile(home, (num_envs, 1))
        self._out_state = np.zeros((num_envs, decimation, self.nstate))
        self._out_sensor = np.zeros((num_envs, decimation, m.nsensordata))
        # Controls: the joint targets, then (terrain kits, training/terrain_kits.py) the mocap
        # body positions of each env, which rollout sets every physics step.
        self.nu, self.nmocap = m.nu, m.nmocap
        self._control_spec = mujoco.mjtState.mjSTATE_CTRL
        if m.nmocap:
            self._control_spec |= mujoco.mjtState.mjSTATE_MOCAP_POS
        self._ctrl = np.zeros((num_envs, decimation, m.nu + 3 * m.nmocap))
        mocap_bodies = np.argsort(np.where(m.body_mocapid >= 0, m.body_mocapid, m.nbody))[: m.nmocap]
        self._ctrl[:, :, m.nu :] = m.body_pos[mocap_bodies].ravel()
        self.variant_of_env = np.zeros(num_envs, dtype=np.int64)
        self.set_model_variant(np.arange(num_envs), np.zeros(num_envs, dtype=np.int64))
        self.readout = SensorReadout(m)
        self._qpos = slice(1, 1 + m.nq)
        self._qvel = slice(1 + m.nq, 1 + m.nq + m.nv)

    def set_state(self, env_ids: np.ndarray, qpos: np.ndarray, qvel: np.ndarray) -> None:
        self.state[env_ids, self._qpos] = qpos
        self.state[env_ids, self._qvel] = qvel

    def add_base_velocity(self, env_ids: np.ndarray, delta_lin_vel_world_mps: np.ndarray) -> None:
        start = self._qvel.start
        self.state[env_ids, start : start + 3] += delta_lin_vel_world_mps

    def set_model_variant(self, env_ids: np.ndarray, variant_ids: np.ndarray) -> None:
        self.variant_of_env[env_ids] = variant_ids
        self._env_models = [self.models[v] for v in self.variant_of_env]
        env_layouts = [self._layouts[v] for v in self.variant_of_env]
        self._groups = []  # (MjData per thread, env ids, their models, output arrays)
        for layout in dict.fromkeys(env_layouts):
            ids = np.array([i for i, lay in enumerate(env_layouts) if lay == layout], dtype=np.int64)
            outputs = (self._out_state, self._out_sensor)
            if len(ids) < self.num_envs:
                outputs = (
                    np.zeros((len(ids), *self._out_state.shape[1:])),
                    np.zeros((len(ids), *self._out_sensor.shape[1:])),
                )
            self._groups.append((self._datas[layout], ids, [self._env_models[i] for i in ids], outputs))

    def set_mocap_pos(self, env_ids: np.ndarray, positions_m: np.ndarray) -> None:
        """(n, nmocap, 3) world positions of the mocap bodies in envs env_ids, from the next step on."""
        positions = np.asarray(positions_m, dtype=np.float64)
        if positions.shape != (len(env_ids), self.nmocap, 3):
            expected = (len(env_ids), self.nmocap, 3)
            raise ValueError(f"mocap positions of shape {positions.shape}: expected {expected}")
        self._ctrl[env_ids, :, self.nu :] = positions.reshape(len(env_ids), 1, -1)

    def step(self, joint_targets_rad: np.ndarray) -> StepResult:
        self._ctrl[:, :, : self.nu] = joint_targets_rad[:, None, :]
        for datas, ids, models, (out_state, out_sensor) in self._groups:
            whole = len(ids) == self.num_envs
            # skip_checks: the Python-side checks over a 1000-model list cost ~40 % of the step.
            self._rollout.rollout(
                models,
                datas,
                self.state if whole else self.state[ids],
                self._ctrl if whole else self._ctrl[ids],
                control_spec=self._control_spec,
                nstep=self.decimation,
                skip_checks=True,
                state=out_state,
                sensordata=out_sensor,
            )
            if not whole:
                self._out_state[ids] = out_state
                self._out_sensor[ids] = out_sensor
        self.state[:] = self._out_state[:, -1]
        qpos, qvel = self.state[:, self._qpos].copy(), self.state[:, self._qvel].copy()
        return self.readout.result(qpos, qvel, self._out_sensor)

    def close(self) -> None:
        if self._rollout is not None:
            self._rollout.close()
            self._rollout = None
