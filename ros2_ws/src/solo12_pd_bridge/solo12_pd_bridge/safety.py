"""The PD bridge's safety state machine and watchdogs, ROS-free (bridge node and hardware driver).

States and what `step(now_s)` commands in each:

    passive      zero gains, zero torque: the joints are free
    standing_up  q_ref interpolates linearly from the measured pose to NOMINAL_JOINT_POS over
                 standup_duration_s, STANDUP gains; then `standing`
    standing     hold NOMINAL_JOINT_POS with STANDUP gains
    walking      q_ref = the latest policy targets clipped to the joint limits, KP/KD of constants
    damping      kp 0, kd SAFETY_KD: latched until the operator asks for stand_up or passive

Requests (`request(name, now_s)` -> (accepted, message)):

    stand_up  from passive or damping (the operator's reset), or from walking (stop walking,
              back to the nominal pose); needs fresh joint states and IMU and an upright base
    walk      only from standing, and only while fresh targets arrive
    damp      from any state
    passive   from any state but walking (damp first: going limp mid-stride drops the robot)

Faults, checked at every step in the active states (standing_up, standing, walking), each
latches damping with a reason: joint states older than joint_state_timeout_s (20 ms), IMU
older than imu_timeout_s, |roll| or |pitch| above tilt_limit_rad, and, while walking, targets
older than target_timeout_s (50 ms) or implausible ones (below). A bad message (non-finite
value, wrong joint names or count, broken quaternion) is rejected by its `on_*` method with a
one-line reason and never stored, so it is never forwarded; if only bad messages keep coming,
the input's watchdog fires and the damping reason names the last rejection. Every transition
carries a reason and goes to `on_transition` and `transitions`.

Target plausibility (the policy's q*, before clipping to the joint limits):
- rate: a target further from the previous one than target_rate_limit_rad_s (80 rad/s, the
  joint velocity at which the hardware trips its safety) times the time between them, that
  time taken as at least target_rate_window_s (20 ms, two policy periods: a tick that comes
  early after a late one is not a fast one), so at least 1.6 rad. Such a target is rejected
  (and the next is judged against it); while walking it latches damping on arrival. Measured
  with the shipped bundles walking in the sim stack on a loaded 2-core machine (flat on the
  demo, yaw and square cmd_vel courses, adaptive on all_but_inclines, rough on inclines_stairs:
  10,659 targets as a subscriber received them): at most 0.43 rad between targets up to 20 ms
  apart, at most 14 rad/s over longer gaps (up to 1.0 rad after 0.1-0.5 s stalls of the policy);
  no target used more than 27 % of this allowance.
- saturation: a joint's target beyond its limit for longer than target_saturation_timeout_s
  (0.5 s) of walking latches damping: the policy is then pinned against a limit, or someone
  else is publishing. Measured as above: the flat bundle's HL_HAA target lies beyond 1.2 rad
  for 0.14-0.18 % of the targets, at most 59 ms at a stretch; the other bundles' never.

A watchdog only counts time the watcher was awake: when `step` itself comes late (more than
step_period_s after the previous step, e.g. the process was descheduled on a loaded machine),
the lateness is added to the timeouts for that one check, because inputs that arrived meanwhile
may still be queued unread. A dead input is then caught one step later, never missed.

All times are seconds on one monotonic clock chosen by the caller (tests pass their own).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from enum import StrEnum

import numpy as np
from solo12_description import constants as C
from solo12_description.orientation import roll_pitch_yaw

from solo12_pd_bridge.joint_command_codec import CommandError, JointCommand
from solo12_pd_bridge.joint_order import JointNameError, clip_to_joint_limits, name_permutation, ordered


class State(StrEnum):
    PASSIVE = "passive"
    STANDING_UP = "standing_up"
    STANDING = "standing"
    WALKING = "walking"
    DAMPING = "damping"


ACTIVE_STATES = frozenset({State.STANDING_UP, State.STANDING, State.WALKING})
REQUESTS = ("stand_up", "walk", "damp", "passive")
INPUTS = ("joint_states", "imu", "joint_targets")


@dataclass(frozen=True)
class SafetyConfig:
    target_timeout_s: float = 0.05  # policy targets older than this while walking -> damping
    joint_state_timeout_s: float = 0.02  # measured joint states older than this -> damping
    imu_timeout_s: float = 0.05  # IMU older than this -> damping (no tilt check without it)
    tilt_limit_rad: float = 1.0  # |roll| or |pitch| beyond this -> damping
    standup_duration_s: float = 1.5
    standup_kp: float = C.STANDUP_KP_NM_PER_RAD
    standup_kd: float = C.STANDUP_KD_NM_S_PER_RAD
    walk_kp: float = C.KP_NM_PER_RAD
    walk_kd: float = C.KD_NM_S_PER_RAD
    safety_kd: float = C.SAFETY_KD_NM_S_PER_RAD
    target_rate_limit_rad_s: float = C.MAX_JOINT_VELOCITY_RAD_S  # faster-moving targets: implausible
    target_rate_window_s: float = 0.02  # the rate is taken over at least this time (two policy periods)
    target_saturation_timeout_s: float = 0.5  # a target beyond its joint limit this long -> damping
    # How often step() is meant to run: pd_bridge_node sets 1 / rate_hz (100 Hz by default).
    step_period_s: float = 0.005

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"SafetyConfig.{name} must be finite and > 0, got {value!r}")


@dataclass(frozen=True)
class Transition:
    time_s: float
    source: State
    target: State
    reason: str


def roll_pitch_from_quat_xyzw(quat_xyzw: np.ndarray) -> tuple[float, float]:
    """Roll and pitch (rad, ZYX Euler) of a unit quaternion world <- base, order x y z w."""
    roll, pitch, _ = roll_pitch_yaw(quat_xyzw, "xyzw")
    return float(roll), float(pitch)


class SafetyStateMachine:
    """Decides, from requests and the freshness and sanity of the inputs, what the joints get."""

    def __init__(
        self,
        config: SafetyConfig | None = None,
        on_transition: Callable[[Transition], None] | None = None,
        history: int = 100,
    ) -> None:
        self.config = config or SafetyConfig()
        self._on_transition = on_transition
        self.transitions: deque[Transition] = deque(maxlen=history)
        self._state = State.PASSIVE
        self.last_fault: str | None = None
        self.last_rejection: dict[str, str] = {}
        self.rejected_counts: dict[str, int] = dict.fromkeys(INPUTS, 0)
        # Rejections since the input's last accepted message: they explain a stale watchdog.
        self._rejected_since_accept: dict[str, str] = {}
        # Latest accepted inputs and when they arrived (None: never).
        self._q_measured: np.ndarray | None = None
        self._joint_state_time_s: float | None = None
        self._roll_pitch: tuple[float, float] = (0.0, 0.0)
        self._imu_time_s: float | None = None
        self._q_target: np.ndarray | None = None
        self._target_time_s: float | None = None
        # Plausibility: the previous well-formed target (raw) and when it came; since when each
        # joint's target lies beyond its limit (nan: inside), counted from the walk's start.
        self._previous_target: tuple[float, np.ndarray] | None = None
        self._saturated_since_s = np.full(C.NUM_JOINTS, np.nan)
        self._raw_target = np.zeros(C.NUM_JOINTS)
        self._walk_start_s = 0.0
        # Stand-up interpolation: start pose and time.
        self._standup_from: np.ndarray = C.NOMINAL_JOINT_POS.copy()
        self._standup_start_s = 0.0
        self._previous_step_s: float | None = None
        self._input_age_max_s: dict[str, float] = {}  # see take_input_age_max_s

    @property
    def state(self) -> State:
        return self._state

    # ----- inputs: each returns None when accepted, else the one-line reason it was rejected

    def on_joint_state(
        self, now_s: float, names: Sequence[str], position: Sequence[float], velocity: Sequence[float]
    ) -> str | None:
        try:
            perm = name_permutation(names)
            q = ordered(position, perm, len(names), "position")
            ordered(velocity, perm, len(names), "velocity")
        except (JointNameError, ValueError) as error:
            return self._reject("joint_states", str(error))
        self._q_measured = q
        self._joint_state_time_s = now_s
        self._rejected_since_accept.pop("joint_states", None)
        return None

    def on_imu(self, now_s: float, quat_xyzw: Sequence[float], gyro_rad_s: Sequence[float]) -> str | None:
        quat = np.asarray(quat_xyzw, dtype=np.float64)
        gyro = np.asarray(gyro_rad_s, dtype=np.float64)
        if quat.shape != (4,) or gyro.shape != (3,):
            return self._reject("imu", f"expected 4 + 3 values, got {quat.size} + {gyro.size}")
        if not (np.all(np.isfinite(quat)) and np.all(np.isfinite(gyro))):
            return self._reject("imu", "non-finite orientation or angular velocity")
        norm = float(np.linalg.norm(quat))
        if abs(norm - 1.0) > 0.1:
            return self._reject("imu", f"orientation is not a unit quaternion (norm {norm:.3f})")
        self._roll_pitch = roll_pitch_from_quat_xyzw(quat / norm)
        self._imu_time_s = now_s
        self._rejected_since_accept.pop("imu", None)
        return None

    def on_targets(self, now_s: float, names: Sequence[str], position: Sequence[float]) -> str | None:
        try:
            perm = name_permutation(names)
            q = ordered(position, perm, len(names), "position")
        except (JointNameError, ValueError) as error:
            return self._reject("joint_targets", str(error))
        jump = self._implausible_jump(now_s, q)
        self._previous_target = (now_s, q)  # the next one is judged against this one, kept or not
        if jump is not None:
            if self._state is State.WALKING:
                self.last_fault = jump
                self._enter(State.DAMPING, now_s, jump)
            return self._reject("joint_targets", jump)
        beyond = (q < C.JOINT_LOWER_LIMITS) | (q > C.JOINT_UPPER_LIMITS)
        first = np.isnan(self._saturated_since_s)
        self._saturated_since_s = np.where(beyond, np.where(first, now_s, self._saturated_since_s), np.nan)
        self._raw_target = q
        self._q_target = clip_to_joint_limits(q)
        self._target_time_s = now_s
        self._rejected_since_accept.pop("joint_targets", None)
        return None

    def _implausible_jump(self, now_s: float, q: np.ndarray) -> str | None:
        """Why target q moves faster than any joint may, or None (module docstring: rate)."""
        if self._previous_target is None:
            return None
        previous_s, previous_q = self._previous_target
        cfg = self.config
        window_s = max(now_s - previous_s, cfg.target_rate_window_s)
        step = np.abs(q - previous_q)
        j = int(np.argmax(step))
        if step[j] <= cfg.target_rate_limit_rad_s * window_s:
            return None
        return (
            f"implausible joint_targets: {C.JOINT_NAMES[j]} moved {step[j]:.3g} rad in "
            f"{1e3 * (now_s - previous_s):.0f} ms (limit {cfg.target_rate_limit_rad_s:g} rad/s "
            f"over at least {1e3 * cfg.target_rate_window_s:.0f} ms)"
        )

    def _reject(self, source: str, reason: str) -> str:
        self.rejected_counts[source] += 1
        self.last_rejection[source] = reason
        self._rejected_since_accept[source] = reason
        return reason

    # ----- requests

    def request(self, name: str, now_s: float) -> tuple[bool, str]:
        """Ask for a state; returns (accepted, message that says what happened or why not)."""
        state = self._state
        if name == "damp":
            if state is State.DAMPING:
                return True, "already damping"
            self._enter(State.DAMPING, now_s, "damp requested")
            return True, f"{state.value} -> damping"
        if name == "passive":
            if state is State.WALKING:
                return False, "refused: walking; request damp first"
            if state is State.PASSIVE:
                return True, "already passive"
            self._enter(State.PASSIVE, now_s, "passive requested")
            return True, f"{state.value} -> passive"
        if name == "stand_up":
            if state in (State.STANDING_UP, State.STANDING):
                return True, f"already {state.value}"
            problem = self._sensor_problem(now_s)
            if problem is not None:
                return False, f"refused: {problem}"
            self._standup_from = clip_to_joint_limits(self._q_measured)
            self._standup_start_s = now_s
            self._enter(State.STANDING_UP, now_s, "stand_up requested")
            return True, f"{state.value} -> standing_up"
        if name == "walk":
            if state is State.WALKING:
                return True, "already walking"
            if state is not State.STANDING:
                return False, f"refused: walk only from standing (state is {state.value})"
            age = self._age_s(self._target_time_s, now_s)
            if age > self.config.target_timeout_s:
                return False, f"refused: no fresh joint_targets ({_describe_age(age)}); policy running?"
            self._enter(State.WALKING, now_s, "walk requested")
            return True, "standing -> walking"
        raise ValueError(f"unknown request {name!r}; expected one of {REQUESTS}")

    def shutdown(self, now_s: float, reason: str = "shutdown") -> None:
        """The bridge is stopping: damping from any state (already damping: nothing changes).
        Not latched by a fault, so `last_fault` stays what it was."""
        if self._state is not State.DAMPING:
            self._enter(State.DAMPING, now_s, reason)

    # ----- the periodic step

    def step(self, now_s: float) -> JointCommand:
        """Run the watchdogs and return the command for the joints now."""
        # Time this step overslept: inputs that came meanwhile may still wait unread in a queue.
        previous_s, self._previous_step_s = self._previous_step_s, now_s
        late_s = 0.0 if previous_s is None else max(0.0, now_s - previous_s - self.config.step_period_s)
        if self._state in ACTIVE_STATES:
            self._note_input_ages(now_s)
            fault = self._fault(now_s, late_s)
            if fault is not None:
                self.last_fault = fault
                self._enter(State.DAMPING, now_s, fault)
        standup_elapsed_s = now_s - self._standup_start_s
        if self._state is State.STANDING_UP and standup_elapsed_s >= self.config.standup_duration_s:
            self._enter(State.STANDING, now_s, "stand-up complete")
        try:
            return self._command(now_s)
        except CommandError as error:  # cannot happen with validated inputs; never send it anyway
            self.last_fault = f"invalid command: {error}"
            self._enter(State.DAMPING, now_s, self.last_fault)
            return JointCommand.damping(self.config.safety_kd)

    def _command(self, now_s: float) -> JointCommand:
        cfg = self.config
        if self._state is State.PASSIVE:
            return JointCommand.passive()
        if self._state is State.DAMPING:
            return JointCommand.damping(cfg.safety_kd)
        if self._state is State.STANDING_UP:
            progress = min(1.0, max(0.0, (now_s - self._standup_start_s) / cfg.standup_duration_s))
            q_ref = self._standup_from + progress * (C.NOMINAL_JOINT_POS - self._standup_from)
            return JointCommand.position(q_ref, cfg.standup_kp, cfg.standup_kd)
        if self._state is State.STANDING:
            return JointCommand.position(C.NOMINAL_JOINT_POS, cfg.standup_kp, cfg.standup_kd)
        return JointCommand.position(self._q_target, cfg.walk_kp, cfg.walk_kd)

    def _fault(self, now_s: float, late_s: float) -> str | None:
        problem = self._sensor_problem(now_s, late_s)
        if problem is not None:
            return problem
        if self._state is State.WALKING:
            age = self._age_s(self._target_time_s, now_s)
            if age > self.config.target_timeout_s + late_s:
                limit_ms = 1000 * self.config.target_timeout_s
                return self._with_rejection(
                    f"joint_targets stale ({_describe_age(age)} > {limit_ms:.0f} ms)", "joint_targets"
                )
            return self._saturation_fault(now_s)
        return None

    def _saturation_fault(self, now_s: float) -> str | None:
        """A joint's target beyond its limit for too long while walking, or None."""
        # Counted from the walk's start at the earliest; nan (inside the limits) stays nan.
        held_s = now_s - np.maximum(self._saturated_since_s, self._walk_start_s)
        if not np.any(held_s > self.config.target_saturation_timeout_s):
            return None
        j = int(np.nanargmax(held_s))
        high = self._raw_target[j] > C.JOINT_UPPER_LIMITS[j]
        limit = C.JOINT_UPPER_LIMITS[j] if high else C.JOINT_LOWER_LIMITS[j]
        return (
            f"joint_targets saturated: {C.JOINT_NAMES[j]} target {self._raw_target[j]:.3g} rad beyond "
            f"its {limit:+g} rad limit for {held_s[j]:.2f} s "
            f"(limit {self.config.target_saturation_timeout_s:g} s)"
        )

    def _sensor_problem(self, now_s: float, late_s: float = 0.0) -> str | None:
        cfg = self.config
        age = self._age_s(self._joint_state_time_s, now_s)
        if age > cfg.joint_state_timeout_s + late_s:
            limit_ms = 1000 * cfg.joint_state_timeout_s
            return self._with_rejection(
                f"joint_states stale ({_describe_age(age)} > {limit_ms:.0f} ms)", "joint_states"
            )
        age = self._age_s(self._imu_time_s, now_s)
        if age > cfg.imu_timeout_s + late_s:
            return self._with_rejection(
                f"imu stale ({_describe_age(age)} > {1000 * cfg.imu_timeout_s:.0f} ms)", "imu"
            )
        roll, pitch = self._roll_pitch
        if max(abs(roll), abs(pitch)) > cfg.tilt_limit_rad:
            return f"tilt: roll {roll:+.2f} rad, pitch {pitch:+.2f} rad beyond {cfg.tilt_limit_rad:.2f} rad"
        return None

    def _note_input_ages(self, now_s: float) -> None:
        # How close the watchdogs came: the oldest each input was at a step that watched it.
        ages = {"joint_states": self._joint_state_time_s, "imu": self._imu_time_s}
        if self._state is State.WALKING:
            ages["joint_targets"] = self._target_time_s
        for source, stamp_s in ages.items():
            age = self._age_s(stamp_s, now_s)
            if math.isfinite(age):
                self._input_age_max_s[source] = max(self._input_age_max_s.get(source, 0.0), age)

    def take_input_age_max_s(self) -> dict[str, float]:
        """Per watched input, its largest age (s) at a watchdog step since the last call."""
        ages, self._input_age_max_s = self._input_age_max_s, {}
        return ages

    def _with_rejection(self, reason: str, source: str) -> str:
        last = self._rejected_since_accept.get(source)
        return f"{reason}; last rejected {source}: {last}" if last else reason

    @staticmethod
    def _age_s(stamp_s: float | None, now_s: float) -> float:
        return math.inf if stamp_s is None else max(0.0, now_s - stamp_s)

    def _enter(self, target: State, now_s: float, reason: str) -> None:
        transition = Transition(now_s, self._state, target, reason)
        self._state = target
        if target is State.WALKING:
            self._walk_start_s = now_s
        self.transitions.append(transition)
        if self._on_transition is not None:
            self._on_transition(transition)


def _describe_age(age_s: float) -> str:
    return "never received" if math.isinf(age_s) else f"{1000 * age_s:.0f} ms old"
