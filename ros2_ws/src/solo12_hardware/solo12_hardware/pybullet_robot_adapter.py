"""A RobotAdapter backed by the PyBullet SOLO12: hardware_node's loop without the hardware.

It behaves like the ODRI stack from the loop's side: readings and commands
are in MOTOR order with the config's motor numbers, polarities and index
offsets applied in reverse, so hardware_loop.MotorJointMap really has to undo
them; before `calibrate()` the encoders count from their power-on angle (as a
real incremental encoder does), after it from the index. `send()` plays the
motor drivers: it evaluates the PD law (solo12_description.pd_law) from the sent
references and gains at every 1 kHz physics step, saturated at the config's
current limit, and `enter_safety()` switches to the drivers' safety
controller (zero references, damping only), whatever is sent afterwards.

How far the physics advances per `send()`:
- `lock_to_wall_clock=False` (default, for deterministic unit tests): exactly
  one 1 ms step per send, so simulated time is the number of cycles.
- `lock_to_wall_clock=True` (hardware_node): the drivers run on their own
  clock, as on the robot, where they keep executing the last references
  whatever the master's cycle does. Each send advances the physics by the
  whole 1 ms steps the clock says have elapsed since the last one, at most
  `max_steps_per_send` per call (a late cycle catches up over the next few
  instead of blocking one), and never lets the debt exceed `max_lag_s`: time
  beyond that (a host stall) is dropped and counted, as sim_node re-anchors.
  Without this a master loop running below 1 kHz (a loaded 2-core machine)
  would run the robot in slow motion while the 100 Hz policy keeps wall time.
  `physics_stats()` reports steps, dropped time and the current lag.

Differences from the real robot, on purpose: calibration does not move the
joints (the simulated encoder knows its index), and `ground_truth()` returns
the exact base state so hardware_node can publish odom the way sim_node does.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pybullet as pb
from solo12_description import constants as C
from solo12_description.pd_law import pd_torque
from solo12_description.pybullet_model import GROUND_LATERAL_FRICTION, Solo12PyBullet, load_solo12

from solo12_hardware.hardware_config import HardwareConfig
from solo12_hardware.hardware_loop import BaseGroundTruth, MotorJointMap, RobotReading

PHYSICS_DT_S = 0.001  # the drivers' PD law and the physics, 1 kHz (the master board's cycle rate)
# Wall-clock mode: at most this many physics steps per send() (10 ms of robot time, about 1 ms of
# CPU here), so one late cycle is caught up over the next cycles without blocking the loop.
MAX_STEPS_PER_SEND = 10
# Wall-clock mode: owed physics time beyond this is dropped (a host stall), as sim_node's MAX_LAG_S.
MAX_LAG_S = 0.05


@dataclass(frozen=True)
class PhysicsStats:
    """How the simulated drivers kept up with the wall clock (counters since initialise)."""

    steps: int  # physics steps run
    sim_time_s: float  # simulated time they make
    dropped_s: float  # time owed to the wall clock but skipped (lag above max_lag_s)
    lag_events: int  # sends at which owed time was dropped
    lag_s: float  # physics time still owed to the wall clock after the last send


class PyBulletRobotAdapter:
    """The SOLO12 on flat ground in a headless PyBullet client, seen through motor-order encoders."""

    is_simulated = True

    def __init__(
        self,
        config: HardwareConfig,
        spawn_height_m: float = C.SPAWN_HEIGHT_M,
        initial_joint_pos_rad: np.ndarray | None = None,
        lock_to_wall_clock: bool = False,
        clock: Callable[[], float] = time.monotonic,
        max_steps_per_send: int = MAX_STEPS_PER_SEND,
        max_lag_s: float = MAX_LAG_S,
    ) -> None:
        """lock_to_wall_clock: physics follows `clock` (s) instead of one step per send (module doc)."""
        if max_steps_per_send < 1 or not max_lag_s >= max_steps_per_send * PHYSICS_DT_S:
            raise ValueError(
                f"need max_steps_per_send >= 1 and max_lag_s >= max_steps_per_send * {PHYSICS_DT_S} s, "
                f"got {max_steps_per_send} and {max_lag_s}"
            )
        self.config = config
        self._map = MotorJointMap.from_config(config)
        self._spawn_height_m = spawn_height_m
        self._initial_q = C.NOMINAL_JOINT_POS if initial_joint_pos_rad is None else initial_joint_pos_rad
        self._client: int | None = None
        self._robot: Solo12PyBullet | None = None
        self._power_on_q: np.ndarray | None = None  # joint angles when the encoders started counting
        self._calibrated = False
        self._safety = False
        self._fault = ""
        self._tau_joint = np.zeros(C.NUM_JOINTS)
        self._refs_joint = (np.zeros(C.NUM_JOINTS),) * 2  # q_ref, dq_ref
        self._gains = (np.zeros(C.NUM_JOINTS),) * 2  # kp, kd
        self._tau_ff_joint = np.zeros(C.NUM_JOINTS)
        self._last_lin_vel_world = np.zeros(3)
        self._accel_world = np.zeros(3)
        self.steps = 0
        self._lock_to_wall_clock = lock_to_wall_clock
        self._clock = clock
        self._max_steps_per_send = max_steps_per_send
        self._max_lag_steps = round(max_lag_s / PHYSICS_DT_S)
        self._clock_anchor: tuple[float, int] | None = None  # (clock s, steps) wall time counts from
        self._owed_steps = 0
        self.dropped_steps = 0
        self.lag_events = 0

    # ---- bring-up ----------------------------------------------------------------------

    def initialise(self) -> None:
        self._client = pb.connect(pb.DIRECT)
        cid = self._client
        pb.setGravity(0.0, 0.0, -C.GRAVITY_M_S2, physicsClientId=cid)
        pb.setTimeStep(PHYSICS_DT_S, physicsClientId=cid)
        plane = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=cid)
        ground = pb.createMultiBody(0.0, plane, physicsClientId=cid)
        pb.changeDynamics(ground, -1, lateralFriction=GROUND_LATERAL_FRICTION, physicsClientId=cid)
        self._robot = load_solo12(cid, base_pos=(0.0, 0.0, self._spawn_height_m))
        self._robot.reset_state((0.0, 0.0, self._spawn_height_m), joint_pos=self._initial_q)
        self._robot.disable_default_motors()
        self._power_on_q = self._robot.joint_positions()

    def wait_until_ready(self, timeout_s: float) -> bool:
        return self._robot is not None

    def calibrate(self) -> bool:
        self._calibrated = True
        return True

    # ---- the cycle ---------------------------------------------------------------------

    def read(self) -> RobotReading:
        q, dq = self._robot.joint_state()
        # What a motor's encoder reports: joint angle through the polarity, from power-on or the index.
        zero = self._map.offsets_rad if self._calibrated else self._power_on_q
        motor_q = np.empty(C.NUM_JOINTS)
        motor_q[self._map.motor_of_joint] = self._map.polarity * (q - zero)
        _, quat = self._robot.base_pose()
        rot = np.array(pb.getMatrixFromQuaternion(quat)).reshape(3, 3)  # world <- base
        _, ang_local = self._robot.base_twist_local()
        gravity_reaction = np.array([0.0, 0.0, C.GRAVITY_M_S2])  # an accelerometer at rest reads +g up
        return RobotReading(
            motor_positions_rad=motor_q,
            motor_velocities_rad_s=self._map.motor_rates(dq),
            motor_torques_nm=self._map.motor_rates(self._tau_joint),
            imu_quat_xyzw=quat,
            imu_gyro_rad_s=ang_local,
            imu_accel_m_s2=rot.T @ (self._accel_world + gravity_reaction),
        )

    def send(self, q_ref, dq_ref, kp, kd, tau_ff) -> None:
        """Store one cycle's motor-order command, then advance the physics under the drivers' PD law.

        One step, or (lock_to_wall_clock) the steps the clock says are due; see the module doc.
        """
        if not self._safety:
            motor = self._map.motor_of_joint
            sign = self._map.polarity
            # Encoders count from the index only after calibration; the drivers' references too.
            zero = self._map.offsets_rad if self._calibrated else self._power_on_q
            self._refs_joint = (sign * np.asarray(q_ref)[motor] + zero, sign * np.asarray(dq_ref)[motor])
            self._gains = (np.asarray(kp)[motor], np.asarray(kd)[motor])
            self._tau_ff_joint = sign * np.asarray(tau_ff)[motor]
        for _ in range(self._steps_due() if self._lock_to_wall_clock else 1):
            self._step_physics()

    def _steps_due(self) -> int:
        """Physics steps to run now so simulated time follows the clock (bounded per call and in lag)."""
        now_s = self._clock()
        if self._clock_anchor is None:  # first send: the drivers start now, with one step
            self._clock_anchor = (now_s - PHYSICS_DT_S, self.steps)
        anchor_s, anchor_steps = self._clock_anchor
        # 1e-6 of a step absorbs float error in the division (0.003 / 0.001 = 2.9999999999999996).
        due = math.floor((now_s - anchor_s) / PHYSICS_DT_S + 1e-6) - (self.steps - anchor_steps)
        if due > self._max_lag_steps:  # a host stall: drop what is beyond the lag bound
            dropped = due - self._max_lag_steps
            self.dropped_steps += dropped
            self.lag_events += 1
            self._clock_anchor = (anchor_s + dropped * PHYSICS_DT_S, anchor_steps)
            due = self._max_lag_steps
        run = max(0, min(due, self._max_steps_per_send))
        self._owed_steps = max(0, due - run)
        return run

    def physics_stats(self) -> PhysicsStats:
        """Counters of the simulated drivers' clock (hardware_node puts them on diagnostics)."""
        return PhysicsStats(
            steps=self.steps,
            sim_time_s=self.steps * PHYSICS_DT_S,
            dropped_s=self.dropped_steps * PHYSICS_DT_S,
            lag_events=self.lag_events,
            lag_s=self._owed_steps * PHYSICS_DT_S,
        )

    def _step_physics(self) -> None:
        q, dq = self._robot.joint_state()
        limit = self.config.torque_limit_nm
        if self._safety:  # the drivers' safety controller: zero references, damping only
            tau = pd_torque(q, dq, q, 0.0, 0.0, self.config.safety_damping_nm_s_per_rad, 0.0, limit)
        else:
            (q_ref, dq_ref), (kp, kd) = self._refs_joint, self._gains
            tau = pd_torque(q, dq, q_ref, dq_ref, kp, kd, self._tau_ff_joint, limit)
        if not np.all(np.isfinite(tau)):
            self._fault = "simulated drivers computed a non-finite torque"
            tau = np.zeros(C.NUM_JOINTS)
        self._tau_joint = tau
        self._robot.apply_torques(tau)
        pb.stepSimulation(physicsClientId=self._client)
        self.steps += 1
        lin, _ = self._robot.base_twist_world()
        self._accel_world = (lin - self._last_lin_vel_world) / PHYSICS_DT_S
        self._last_lin_vel_world = lin

    def enter_safety(self) -> None:
        self._safety = True

    def has_error(self) -> bool:
        return bool(self._fault)

    def error_reason(self) -> str:
        return self._fault

    def inject_fault(self, reason: str) -> None:
        """Make the next has_error() true, as a driver error would (for tests)."""
        self._fault = reason

    def ground_truth(self) -> BaseGroundTruth:
        pos, quat = self._robot.base_pose()
        lin, ang = self._robot.base_twist_local()
        return BaseGroundTruth(
            position_m=pos, quat_xyzw=quat, linear_velocity_base_m_s=lin, angular_velocity_base_rad_s=ang
        )

    def true_joint_positions(self) -> np.ndarray:
        """The simulator's joint angles (rad, joint order): what the mapping must reproduce."""
        return self._robot.joint_positions()

    def close(self) -> None:
        if self._client is not None:
            pb.disconnect(physicsClientId=self._client)
            self._client = None
