"""Table IV attempts in PyBullet without ROS: the stack's own cores stepped in lockstep.

`--sim pybullet-lockstep` (table_iv): the physics of sim_node (solo12_sim.world.SimWorld, 1 kHz,
the same PD law and contact model), the bridge's SafetyStateMachine (stand-up, walking, tilt ->
damping, target plausibility), heightmap_node's sampler and the policy node's PolicyRuntime,
in one process on one simulated clock. What it leaves out is the transport and the host: no
DDS, no scheduling. So an attempt here differs from one through the stack (`--sim pybullet`)
by the transport and host timing only, and from MuJoCo (`--sim mujoco`) mainly by the
simulator. That is what it is for: telling a sim-to-sim gap (contacts, dynamics) from a stack
problem, with every attempt at its own start pose as in MuJoCo, faster than real time (2x on
this 2-core machine beside a training run).

The stack's rates, in simulated time: joint_states and imu every JOINT_STATE_PERIOD_MS (sim_node's
200 Hz), odom every ODOM_PERIOD_MS (100 Hz), height map every HEIGHT_MAP_PERIOD_MS (heightmap_node's
50 Hz, sampled at the odom pose), a policy tick every 10 ms on the newest joint state, and
its targets reach the bridge `latency_ms` later; the bridge commands the joints on each new
target and on its own 100 Hz timer, as pd_bridge_node does. Before an attempt, as the
PyBullet runner does on the stack: the robot settles passive at the start pose, the bridge
stands it up, the policy runs with a zero command, then walk; the attempt clock starts there.
The bridge's tilt damping is a fall; any other damping ends the attempt as an error.
"""

from __future__ import annotations

import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from solo12_description import constants as C
from solo12_description.orientation import roll_pitch_yaw
from solo12_pd_bridge.safety import SafetyConfig, SafetyStateMachine, State
from solo12_policy.bundle import PolicyBundle
from solo12_policy.policy_runtime import InputRejected, PolicyRuntime
from solo12_sim.world import PHYSICS_DT_S, SimWorld, WorldConfig
from solo12_terrain_classifier.courses import Course
from solo12_terrain_classifier.heightmap import HeightMapSampler

from evaluation.protocol import AttemptPlan, dropped_off_course, goal_of, heading_commands, left_course
from evaluation.pybullet_runner import SETTLE_AFTER_RESET_S, AttemptSamples, course_with_start
from evaluation.results import AttemptRecord, RowResult
from evaluation.scoring import score_if_decided

JOINT_STATE_PERIOD_MS = 5
ODOM_PERIOD_MS = 10
HEIGHT_MAP_PERIOD_MS = 20
POLICY_PERIOD_MS = round(1000 * C.POLICY_DT_S)
BRIDGE_PERIOD_MS = 10
SAMPLE_PERIOD_MS = 20  # the scorer's samples, as the PyBullet runner's 50 Hz odom samples
DECIDE_PERIOD_MS = 500
POLICY_WARMUP_MS = 200  # standing with the policy running before walk (fresh targets)
DEFAULT_LATENCY_MS = 2  # state -> command at the actuator, about what bench-loop measures


@dataclass
class _Pipeline:
    """One attempt's cores and the simulated clock (ms) they share."""

    world: SimWorld
    bridge: SafetyStateMachine
    policy: PolicyRuntime
    sampler: HeightMapSampler | None
    latency_ms: int
    now_ms: int = 0

    def __post_init__(self) -> None:
        self._in_flight: list[tuple[int, np.ndarray]] = []  # (due ms, targets) on the way to the bridge
        self.cmd_vel = np.zeros(3)
        self.state = None  # the last joint-state tick's reading (sim_node's newest sample)

    @property
    def now_s(self) -> float:
        return 1e-3 * self.now_ms

    def run_ms(self, ms: int, policy_on: bool) -> None:
        steps_per_ms = round(1e-3 / PHYSICS_DT_S)
        for _ in range(ms):
            self.world.step(steps_per_ms)
            self.now_ms += 1
            self._tick(policy_on)

    def _tick(self, policy_on: bool) -> None:
        now_ms, now_s = self.now_ms, self.now_s
        state = None
        if now_ms % JOINT_STATE_PERIOD_MS == 0:
            state = self.state = self.world.read_state()
            self.bridge.on_joint_state(now_s, C.JOINT_NAMES, state.joint_pos_rad, state.joint_vel_rad_s)
            self.bridge.on_imu(now_s, state.imu_quat_xyzw, state.imu_gyro_rad_s)
            self.policy.on_joint_state(C.JOINT_NAMES, state.joint_pos_rad, state.joint_vel_rad_s, None, now_s)
            self.policy.on_imu(state.imu_quat_xyzw, state.imu_gyro_rad_s, now_s)
        if now_ms % ODOM_PERIOD_MS == 0:
            state = state or self.world.read_state()
            self.policy.on_odom(state.base_pos_m, state.base_lin_vel_body_m_s, now_s)
            if self.sampler is not None and now_ms % HEIGHT_MAP_PERIOD_MS == 0:
                heights = self.sampler.sample_around(
                    state.base_pos_m[None, :2], state.base_quat_xyzw[None], quat_order="xyzw"
                )[0]
                self.policy.on_height_map(heights, now_s)
        if policy_on and now_ms % POLICY_PERIOD_MS == 0:
            self.policy.on_cmd_vel(*self.cmd_vel, now_s)
            result = self.policy.step(now_s)
            if result.q_target_rad is None:
                raise RuntimeError(f"policy step refused: {result.reason}")
            self._in_flight.append((now_ms + self.latency_ms, result.q_target_rad))
        delivered = False
        while self._in_flight and self._in_flight[0][0] <= now_ms:
            _, targets = self._in_flight.pop(0)
            self.bridge.on_targets(now_s, C.JOINT_NAMES, targets)
            delivered = True
        if delivered or now_ms % BRIDGE_PERIOD_MS == 0:
            self.world.set_command(self.bridge.step(now_s))


def _pipeline(bundle: PolicyBundle, course_file: Path, course: Course, latency_ms: int) -> _Pipeline:
    world = SimWorld(WorldConfig(course=str(course_file)))
    policy = PolicyRuntime(bundle, bundle.term_names, action_clip=bundle.action_clip)
    sampler = HeightMapSampler(course.field) if policy.uses_heights else None
    bridge = SafetyStateMachine(SafetyConfig(step_period_s=1e-3 * BRIDGE_PERIOD_MS))
    return _Pipeline(world, bridge, policy, sampler, latency_ms)


def _stand_up(p: _Pipeline) -> None:
    """Settle passive, stand up, run the policy standing, walk (the runner's preparation)."""
    p.run_ms(round(1000 * SETTLE_AFTER_RESET_S), policy_on=False)
    for request, wait_ms, policy_on in (
        ("stand_up", round(1000 * p.bridge.config.standup_duration_s) + 100, False),
        (None, POLICY_WARMUP_MS, True),
        ("walk", 0, True),
    ):
        if request is not None:
            accepted, message = p.bridge.request(request, p.now_s)
            if not accepted:
                raise RuntimeError(f"bridge refused {request}: {message}")
        p.run_ms(wait_ms, policy_on)
    if p.bridge.state is not State.WALKING:
        raise RuntimeError(f"bridge {p.bridge.state.value} after walk ({p.bridge.last_fault})")


def drive_attempt_lockstep(
    bundle: PolicyBundle,
    course: Course,
    plan: AttemptPlan,
    course_file: Path,
    latency_ms: int = DEFAULT_LATENCY_MS,
    max_time_s: float | None = None,
) -> AttemptRecord:
    """One attempt on a fresh world at the plan's start pose (course_file: the course, moved)."""
    goal = goal_of(course)
    if max_time_s is not None:
        goal = replace(goal, time_limit_s=min(goal.time_limit_s, max_time_s))
    p = _pipeline(bundle, course_file, course, latency_ms)
    try:
        _stand_up(p)
        samples = AttemptSamples()
        start_ms = p.now_ms
        while True:
            t_ms = p.now_ms - start_ms
            state = p.state  # read at this ms: SAMPLE_PERIOD_MS is a multiple of JOINT_STATE_PERIOD_MS
            rpy = roll_pitch_yaw(state.base_quat_xyzw, "xyzw")
            xyz = state.base_pos_m
            p.cmd_vel = heading_commands(course, [plan], xyz[None, :2], rpy[None, 2])[0]
            if p.bridge.state is State.DAMPING and not str(p.bridge.last_fault).startswith("tilt"):
                return AttemptRecord(plan, None, f"bridge damping, not a fall: {p.bridge.last_fault}")
            fall = p.bridge.state is State.DAMPING or bool(dropped_off_course(course, xyz)[0])
            ground = float(course.field.height_at(xyz[0], xyz[1]))
            samples.add(
                1e-3 * t_ms,
                xyz,
                xyz[2] - ground,
                rpy[0],
                rpy[1],
                fall,
                bool(left_course(course, xyz)[0]),
                state.base_contact,
            )
            if t_ms % DECIDE_PERIOD_MS == 0 and len(samples) >= 2:
                result = score_if_decided(samples.trajectory(), goal)
                if result is not None:
                    return AttemptRecord(plan, result)
            p.run_ms(SAMPLE_PERIOD_MS, policy_on=True)
    except RuntimeError as exc:
        return AttemptRecord(plan, None, str(exc))
    except InputRejected as exc:  # the policy node would refuse this input too: the stack's error
        return AttemptRecord(plan, None, f"policy input refused: {exc}")
    finally:
        p.world.close()


def run_row_pybullet_lockstep(
    bundle: PolicyBundle,
    course: Course,
    plans: list[AttemptPlan],
    row: str,
    latency_ms: int | None = None,
    progress=print,
    max_time_s: float | None = None,
) -> RowResult:
    """All attempts of one row, one after the other, each on a fresh world at its start pose
    (latency_ms: None for DEFAULT_LATENCY_MS)."""
    latency_ms = DEFAULT_LATENCY_MS if latency_ms is None else int(latency_ms)
    if latency_ms < 0:
        raise ValueError(f"latency_ms must be >= 0, got {latency_ms}")
    started = time.monotonic()
    result = RowResult(row, course.name, "pybullet-lockstep")
    with tempfile.TemporaryDirectory(prefix=f"solo12_lockstep_{row}_") as tmp:
        for plan in plans:
            try:
                course_file = course_with_start(course, plan, Path(tmp))
            except ValueError as exc:
                result.attempts.append(AttemptRecord(plan, None, str(exc)))
                continue
            record = drive_attempt_lockstep(bundle, course, plan, course_file, latency_ms, max_time_s)
            progress(
                f"  {row} attempt {plan.index}: {record.outcome}"
                + (f" ({record.error})" if record.error else "")
            )
            result.attempts.append(record)
    result.wall_s = time.monotonic() - started
    return result
