"""What the policy node does at 100 Hz, without ROS: inputs in, checked, observation, action, targets.

The node's callbacks hand every message to one `on_*` method; each either
stores the input (with the monotonic time it arrived) or raises InputRejected
with a one-line reason and leaves the previous good input in place. Rejected:
non-finite values, and odom and height maps beyond the physical bounds of
solo12_description.sensor_bounds (odom x = 1e9 is finite, but no robot is there);
a rejected input then ages like a missing one. `step(now_s)`
then builds the observation the bundle names (solo12_policy.obs_spec), runs the
policy and returns joint targets from solo12_policy.action_spec.targets_from_action
with the bundle's action clip (as the training env computes them), or None with the
reason why nothing may be published:

- joint states, IMU older than 50 ms, odom older than 100 ms (or never received):
  publish nothing. The bridge's target watchdog (50 ms) then puts the robot in
  damping, which is the safe answer to a dead sensor.
- height map older than 0.1 s (or never received) while the bundle needs heights:
  *fallback*, not a stop: flat ground at the nominal base height under the robot,
  h = base_z - NOMINAL_BASE_HEIGHT_M for every grid point (so the height term is
  0, what the policy sees standing on flat ground). The step reports it
  (`height_map_stale`) so the node warns and the diagnostics say so.
- non-finite action from the policy: nothing published, the previous action is reset
  to zero so one bad output does not feed back.

Thread use: the node's executor thread calls on_*, its loop thread calls step; a
lock guards the stored inputs (copied out under the lock, computed outside it).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from solo12_description import constants as C
from solo12_description.sensor_bounds import heights_violation, odom_violation
from solo12_pd_bridge.joint_order import JointNameError, name_permutation, ordered

from solo12_policy import obs_spec
from solo12_policy.action_spec import check_action_clip, targets_from_action
from solo12_policy.command_filter import CommandFilter, CommandUpdate

JOINT_STATE_TIMEOUT_S = 0.05
IMU_TIMEOUT_S = 0.05
ODOM_TIMEOUT_S = 0.1
HEIGHT_MAP_TIMEOUT_S = 0.1
# Wanted delay between a joint state's arrival and the tick that uses it (s): enough for the
# executor to have stored it, and margin for the stream's jitter so that few ticks need the loop's
# input trigger (policy_node joint_wait_ms). `make bench-loop`, training paused: 0.2 ms -> a
# quarter of the ticks waited, period error p99 1.55 ms; 0.5 ms -> 17 of ~4000, p99 0.60 ms.
JOINT_PHASE_TARGET_S = 5e-4


class InputRejected(ValueError):
    """A message the policy must not use; str() is a one-line reason."""


@dataclass(frozen=True)
class Timeouts:
    joint_state_s: float = JOINT_STATE_TIMEOUT_S
    imu_s: float = IMU_TIMEOUT_S
    odom_s: float = ODOM_TIMEOUT_S
    height_map_s: float = HEIGHT_MAP_TIMEOUT_S


@dataclass(frozen=True)
class StepResult:
    q_target_rad: np.ndarray | None  # (12,) in JOINT_NAMES order; None: publish nothing
    reason: str  # why nothing is published ('' when targets are given)
    joint_stamp: object = None  # the stamp of the joint-state message used (opaque to the runtime)
    joint_received_s: float = float("nan")  # when that joint state arrived (monotonic s)
    inference_s: float = float("nan")
    height_map_stale: bool = False
    height_map_age_s: float = float("inf")
    # How much later than wanted this tick came relative to the joint-state stream (s), for the
    # loop's phase lock: the tick should come JOINT_PHASE_TARGET_S after a joint state arrives.
    phase_error_s: float | None = None


def _finite(name: str, values: Sequence[float], size: int) -> np.ndarray:
    array = np.asarray(values, dtype=np.float64)
    if array.shape != (size,):
        raise InputRejected(f"{name}: expected {size} values, got {array.size}")
    if not np.all(np.isfinite(array)):
        raise InputRejected(f"{name}: non-finite value {array.tolist()}")
    return array


class PolicyRuntime:
    """Latest inputs + the policy; `step` gives the targets for one 10 ms tick."""

    def __init__(
        self,
        policy,  # object with .act(obs) -> (12,) action
        term_names: Sequence[str],
        timeouts: Timeouts = Timeouts(),  # noqa: B008 (frozen dataclass: immutable default)
        command_filter: CommandFilter | None = None,
        clock=time.monotonic,
        *,
        action_clip: float,
    ) -> None:
        """action_clip: the bundle's action clip (PolicyBundle.action_clip), the training env's bound
        on the raw action; required, so the node cannot run a policy unclipped by omission."""
        self.policy = policy
        obs_spec.spec_terms(term_names)  # unknown or reordered names fail here, not at the first tick
        self.term_names = tuple(term_names)
        self.uses_heights = "heights" in self.term_names
        self.timeouts = timeouts
        self.commands = command_filter or CommandFilter()
        self.action_clip = check_action_clip(action_clip)
        self.clock = clock
        self.last_action = np.zeros(C.NUM_JOINTS)
        self._lock = threading.Lock()
        self._joint: tuple[np.ndarray, np.ndarray, object, float] | None = None  # q, dq, stamp, t
        self._imu: tuple[np.ndarray, np.ndarray, float] | None = None  # quat xyzw, gyro, t
        self._odom: tuple[np.ndarray, np.ndarray, float] | None = None  # pos, lin vel body, t
        self._heights: tuple[np.ndarray, float] | None = None  # (693,), t
        self._perm_cache: tuple[tuple[str, ...], np.ndarray] | None = None
        self.joint_period_s: float | None = None  # running estimate of the joint-state period

    # --- inputs (executor thread) ----------------------------------------------------------------
    def on_joint_state(
        self,
        names: Sequence[str],
        position: Sequence[float],
        velocity: Sequence[float],
        stamp: object,
        now_s: float,
    ) -> None:
        names = tuple(names)
        if self._perm_cache is not None and self._perm_cache[0] == names:
            perm = self._perm_cache[1]
        else:
            try:
                perm = name_permutation(names)
            except JointNameError as exc:
                raise InputRejected(f"joint_states: {exc}") from None
            self._perm_cache = (names, perm)
        try:
            q = ordered(position, perm, len(names), "joint_states.position")
            dq = ordered(velocity, perm, len(names), "joint_states.velocity")
        except ValueError as exc:
            raise InputRejected(str(exc)) from None
        with self._lock:
            if self._joint is not None:
                self._track_joint_period(now_s - self._joint[3])
            self._joint = (q, dq, stamp, now_s)

    def _track_joint_period(self, interval_s: float) -> None:
        # Median-like robustness is not needed: gaps (> 20 ms) and bursts (< 0.1 ms) are skipped.
        if 1e-4 < interval_s < 0.02:
            if self.joint_period_s is None:
                self.joint_period_s = interval_s
            else:
                self.joint_period_s += 0.01 * (interval_s - self.joint_period_s)

    def on_imu(self, quat_xyzw: Sequence[float], gyro_radps: Sequence[float], now_s: float) -> None:
        quat = _finite("imu.orientation", quat_xyzw, 4)
        if not 0.5 < float(np.linalg.norm(quat)) < 1.5:
            raise InputRejected(f"imu.orientation: not a unit quaternion (norm {np.linalg.norm(quat):.3f})")
        gyro = _finite("imu.angular_velocity", gyro_radps, 3)
        with self._lock:
            self._imu = (quat, gyro, now_s)

    def on_odom(self, position_m: Sequence[float], lin_vel_body_mps: Sequence[float], now_s: float) -> None:
        pos = _finite("odom.pose.position", position_m, 3)
        vel = _finite("odom.twist.linear", lin_vel_body_mps, 3)
        violation = odom_violation(pos, vel)
        if violation:
            raise InputRejected(f"odom: {violation}")
        with self._lock:
            self._odom = (pos, vel, now_s)

    def on_height_map(self, heights_m: np.ndarray, now_s: float) -> None:
        heights = np.asarray(heights_m, dtype=np.float64).reshape(-1)
        if heights.size != C.HEIGHT_MAP_SIZE:
            raise InputRejected(f"height_map: expected {C.HEIGHT_MAP_SIZE} heights, got {heights.size}")
        if not np.all(np.isfinite(heights)):
            raise InputRejected(f"height_map: {int(np.sum(~np.isfinite(heights)))} non-finite heights")
        odom = self._odom  # the latest base height, however old: a map is near the robot or wrong
        violation = heights_violation(heights, None if odom is None else float(odom[0][2]))
        if violation:
            raise InputRejected(f"height_map: {violation}")
        with self._lock:
            self._heights = (heights, now_s)

    def on_cmd_vel(self, vx_mps: float, vy_mps: float, yaw_rate_radps: float, now_s: float) -> CommandUpdate:
        with self._lock:
            return self.commands.update(vx_mps, vy_mps, yaw_rate_radps, now_s)

    # --- the tick (loop thread) ------------------------------------------------------------------
    def height_map_age_s(self, now_s: float) -> float:
        heights = self._heights
        return float("inf") if heights is None else now_s - heights[1]

    def step(self, now_s: float) -> StepResult:
        with self._lock:
            joint, imu, odom, heights = self._joint, self._imu, self._odom, self._heights
            command = self.commands.command(now_s)
        t = self.timeouts
        stale = []
        for name, entry, timeout in (
            ("joint_states", joint, t.joint_state_s),
            ("imu", imu, t.imu_s),
            ("odom", odom, t.odom_s),
        ):
            if entry is None:
                stale.append(f"{name} never received")
            elif now_s - entry[-1] > timeout:
                stale.append(f"{name} {1e3 * (now_s - entry[-1]):.0f} ms old (> {1e3 * timeout:.0f} ms)")
        if stale:
            return StepResult(None, "stale input: " + "; ".join(stale))
        q, dq, stamp, joint_t = joint
        quat, gyro, _ = imu
        pos, lin_vel, _ = odom
        height_age = float("inf") if heights is None else now_s - heights[1]
        height_stale = self.uses_heights and height_age > t.height_map_s
        terrain = None
        if self.uses_heights:
            if height_stale:
                terrain = np.full(C.HEIGHT_MAP_SIZE, pos[2] - C.NOMINAL_BASE_HEIGHT_M)
            else:
                terrain = heights[0]
        state = obs_spec.RobotState(
            base_pos_m=pos,
            base_quat_xyzw=quat,
            base_lin_vel_body_mps=lin_vel,
            base_ang_vel_body_radps=gyro,
            joint_pos_rad=q,
            joint_vel_radps=dq,
        )
        try:
            obs = obs_spec.build_observation(state, command, self.last_action, terrain, self.term_names)
            start = self.clock()
            action = np.array(self.policy.act(obs), dtype=np.float64).reshape(-1)
            inference_s = self.clock() - start
        except ValueError as exc:  # the bundle refuses a non-finite output with ValueError
            self.last_action = np.zeros(C.NUM_JOINTS)
            return StepResult(None, f"policy step failed: {exc}")
        if action.shape != (C.NUM_JOINTS,) or not np.all(np.isfinite(action)):
            self.last_action = np.zeros(C.NUM_JOINTS)
            return StepResult(None, f"policy output not 12 finite values: {action[:12].tolist()}")
        self.last_action, q_target = targets_from_action(action, self.action_clip)
        return StepResult(
            q_target_rad=q_target,
            reason="",
            joint_stamp=stamp,
            joint_received_s=joint_t,
            inference_s=inference_s,
            height_map_stale=height_stale,
            height_map_age_s=height_age,
            phase_error_s=self.phase_error_s(now_s - joint_t),
        )

    def joint_state_fresh(self, now_s: float) -> bool:
        """Whether the newest joint state is the one a tick at `now_s` should use: younger than half
        the stream's period. False: the next one is due sooner than this one is old, so a tick that
        can wait briefly for it (the loop's input trigger) gets a fresher state."""
        joint, period = self._joint, self.joint_period_s
        if joint is None or period is None:
            return True  # nothing to wait for: step() reports a missing input
        return now_s - joint[3] < 0.5 * period

    def phase_error_s(self, joint_age_s: float) -> float | None:
        """Signed distance of this tick from the wanted phase, wrapped into (-P/2, P/2].

        joint_age_s = 0.5 ms with P = 2 ms: 0.3 ms late (tick earlier next time); 1.9 ms: the next
        joint state is 0.1 ms away, so -0.3 ms (tick later).
        """
        period = self.joint_period_s
        if period is None or not joint_age_s < 2.0 * period:
            return None
        error = joint_age_s - JOINT_PHASE_TARGET_S
        return float(error - period * np.round(error / period))
