"""The 1 kHz hardware loop, ROS-free: motor <-> joint mapping, limits, watchdogs, safety mode.

One `HardwareLoop.step(now_s)` per cycle: read the robot through a
RobotAdapter (motor order), map to joint order, check, and send either the
latest /joint_commands (mapped back to motor order) or the safety command.
The motor drivers run the PD law themselves from q_ref, dq_ref, kp, kd and
tau_ff, so nothing here closes a loop over DDS. Commands go through the
actuators' shared command_acceptance module: `set_command` refuses (and
counts) one outside the bounds of the robot's safety configuration, and its
CommandWatchdog is the command timeout below, the same rule as sim_node's.

Safety mode (zero references and gains plus damping kd, the ODRI safety
controller's behaviour) is latched until the node restarts. It is entered on:
- any adapter error (driver error, comms timeout, ODRI's own limit checks);
- a joint more than JOINT_LIMIT_TOLERANCE_RAD outside its limits: references
  are clipped to the limits themselves, and a joint tracking one there
  overshoots by the PD error (the shipped flat policy saturates the HAA
  references at +-1.2 rad in normal walking; the joints then read 1.202);
- a joint velocity above the limit, or a non-finite reading;
- no command for longer than command_timeout_s once commands have flowed, if
  the last one applies torque (kp, kd or tau_ff). A stale passive command
  (zero gains and torque: the joints are free) holds nothing: the loop drops
  it and is passive again (`passive_timeouts`), so a bridge that pauses or
  restarts before the robot stands does not latch safety.
The command's age counts only time the loop itself ran: a gap between two
cycles longer than LOOP_STALL_S (20 ms; the process descheduled, so nobody could
have taken a command in) is left out and counted in `loop_stalls`. On the
robot such a stall starves the drivers too, whose own timeout (ODRI) trips;
a dead bridge is still caught after command_timeout_s of running loop. If
only refused commands arrive, the timeout fires and its reason names the last
refusal.

Torque stays off until calibration has succeeded (and, on real hardware, the
offsets are marked measured): commands are then ignored and counted, and a
zero command keeps the drivers' watchdog fed.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from solo12_description import constants as C
from solo12_pd_bridge.command_acceptance import (
    LOOP_STALL_S,
    CommandAcceptance,
    CommandBounds,
    CommandWatchdog,
)
from solo12_pd_bridge.joint_command_codec import JointCommand

from solo12_hardware.hardware_config import HardwareConfig

# How far past its limit a joint may be before that is a breach (rad): PD overshoot of a reference
# clipped to the limit is a few mrad; a wrong calibration is a multiple of 2 pi / 9 = 0.70 rad.
JOINT_LIMIT_TOLERANCE_RAD = 0.05


@dataclass(frozen=True)
class RobotReading:
    """One cycle of sensor data in MOTOR order (index = master-board motor number)."""

    motor_positions_rad: np.ndarray  # (12,) joint-side angle, from the encoder index once calibrated
    motor_velocities_rad_s: np.ndarray  # (12,)
    motor_torques_nm: np.ndarray  # (12,) joint-side torque from the measured current
    imu_quat_xyzw: np.ndarray  # (4,) world <- base
    imu_gyro_rad_s: np.ndarray  # (3,) base frame
    imu_accel_m_s2: np.ndarray  # (3,) base frame, gravity included (what an accelerometer reads)


@dataclass(frozen=True)
class BaseGroundTruth:
    """Base pose and twist a simulated robot knows exactly (real hardware has none)."""

    position_m: np.ndarray  # (3,) world
    quat_xyzw: np.ndarray  # (4,) world <- base
    linear_velocity_base_m_s: np.ndarray  # (3,) base frame
    angular_velocity_base_rad_s: np.ndarray  # (3,) base frame


class RobotAdapter(Protocol):
    """What the loop needs from a robot: ODRI hardware or the PyBullet SOLO12."""

    is_simulated: bool

    def initialise(self) -> None:
        """Open the link; raise AdapterError with a one-line reason and its fix."""

    def wait_until_ready(self, timeout_s: float) -> bool:
        """Block until every driver is enabled and ready; False on timeout."""

    def calibrate(self) -> bool:
        """Find the encoder indices; True once positions are absolute."""

    def read(self) -> RobotReading: ...

    def send(
        self, q_ref: np.ndarray, dq_ref: np.ndarray, kp: np.ndarray, kd: np.ndarray, tau_ff: np.ndarray
    ) -> None:
        """Hand one cycle's references and gains (motor order) to the drivers."""

    def enter_safety(self) -> None:
        """Switch the drivers' own safety controller on (damping)."""

    def has_error(self) -> bool: ...

    def error_reason(self) -> str: ...

    def ground_truth(self) -> BaseGroundTruth | None:
        """Exact base state where one exists (simulation), else None."""

    def close(self) -> None: ...


class AdapterError(RuntimeError):
    """The robot cannot be driven; str() is one line: the reason and the fix."""


class MotorJointMap:
    """q_joint[j] = polarity[j] * q_motor[motor_numbers[j]] + offset[j]; velocities, torques: no offset."""

    def __init__(self, motor_numbers, polarity: np.ndarray, offsets_rad: np.ndarray) -> None:
        self.motor_of_joint = np.asarray(motor_numbers, dtype=np.intp)
        if sorted(self.motor_of_joint.tolist()) != list(range(C.NUM_JOINTS)):
            raise ValueError(f"motor_numbers must be a permutation of 0..{C.NUM_JOINTS - 1}")
        self.polarity = np.asarray(polarity, dtype=np.float64)
        self.offsets_rad = np.asarray(offsets_rad, dtype=np.float64)

    @classmethod
    def from_config(cls, config: HardwareConfig) -> MotorJointMap:
        return cls(config.motor_numbers, config.polarity, config.position_offsets_rad)

    def joint_positions(self, motor_positions: np.ndarray) -> np.ndarray:
        return self.polarity * np.asarray(motor_positions)[self.motor_of_joint] + self.offsets_rad

    def joint_rates(self, motor_values: np.ndarray) -> np.ndarray:
        """Velocities or torques: permuted and signed, no offset."""
        return self.polarity * np.asarray(motor_values)[self.motor_of_joint]

    def motor_positions(self, joint_positions: np.ndarray) -> np.ndarray:
        motor = np.empty(C.NUM_JOINTS)
        motor[self.motor_of_joint] = self.polarity * (np.asarray(joint_positions) - self.offsets_rad)
        return motor

    def motor_rates(self, joint_values: np.ndarray) -> np.ndarray:
        motor = np.empty(C.NUM_JOINTS)
        motor[self.motor_of_joint] = self.polarity * np.asarray(joint_values)
        return motor

    def motor_gains(self, joint_gains: np.ndarray) -> np.ndarray:
        """Gains are per joint and sign-free: only permuted."""
        motor = np.empty(C.NUM_JOINTS)
        motor[self.motor_of_joint] = np.asarray(joint_gains)
        return motor


class LoopState(enum.Enum):
    TORQUE_OFF = "torque_off"  # not calibrated (or offsets not measured): commands ignored
    PASSIVE = "passive"  # torque allowed, no command (none yet, or a passive one went stale): zero command
    ACTIVE = "active"  # executing /joint_commands
    SAFETY = "safety"  # latched damping


@dataclass(frozen=True)
class LoopOutput:
    """What one cycle measured and did, in JOINT order, for the node to publish."""

    joint_positions_rad: np.ndarray
    joint_velocities_rad_s: np.ndarray
    joint_torques_nm: np.ndarray
    imu_quat_xyzw: np.ndarray
    imu_gyro_rad_s: np.ndarray
    imu_accel_m_s2: np.ndarray
    state: LoopState
    sent: JointCommand  # what went to the drivers this cycle (joint order)
    safety_reason: str


class HardwareLoop:
    """Mapping plus safety glue around one RobotAdapter; `step()` once per 1 ms cycle."""

    def __init__(self, adapter: RobotAdapter, config: HardwareConfig, require_measured_offsets: bool = True):
        self.adapter = adapter
        self.config = config
        self.map = MotorJointMap.from_config(config)
        self._require_measured_offsets = require_measured_offsets
        self.acceptance = CommandAcceptance(
            CommandBounds.for_robot(config.torque_limit_nm, config.max_joint_velocity_rad_s)
        )
        # The latest accepted command and its timeout (thread-safe: commands come on the ROS thread).
        self.watchdog = CommandWatchdog(
            config.command_timeout_s, config.safety_damping_nm_s_per_rad, stall_s=LOOP_STALL_S
        )
        self._calibrated = False
        self._safety_reason = ""
        self.torque_off_reason = "not calibrated"
        self.commands_received = 0
        self.commands_ignored = 0
        self.cycles = 0
        self._damping = JointCommand.damping(config.safety_damping_nm_s_per_rad)
        self._passive = JointCommand.passive()

    # ---- state changes -------------------------------------------------------------------

    def mark_calibrated(self) -> None:
        """Calibration succeeded: positions are absolute. Torque allowed unless offsets are placeholders."""
        self._calibrated = True
        if self._require_measured_offsets and not self.config.offsets_measured:
            self.torque_off_reason = (
                f"calibration offsets are placeholders (offsets_measured: false in {self.config.source})"
            )
        else:
            self.torque_off_reason = ""

    @property
    def torque_enabled(self) -> bool:
        return self._calibrated and not self.torque_off_reason

    @property
    def state(self) -> LoopState:
        if self._safety_reason:
            return LoopState.SAFETY
        if not self.torque_enabled:
            return LoopState.TORQUE_OFF
        return LoopState.ACTIVE if self.watchdog.command is not None else LoopState.PASSIVE

    @property
    def safety_reason(self) -> str:
        return self._safety_reason

    @property
    def loop_stalls(self) -> int:
        return self.watchdog.loop_stalls

    @property
    def passive_timeouts(self) -> int:
        return self.watchdog.passive_timeouts

    def trigger_safety(self, reason: str) -> None:
        """Latch safety mode (the first reason is kept) and tell the drivers."""
        if not self._safety_reason:
            self._safety_reason = reason
            self.adapter.enter_safety()

    def set_command(self, command: JointCommand, now_s: float) -> bool:
        """A decoded /joint_commands; False when outside the bounds (counted in `acceptance`,
        reason in acceptance.last_rejection) or when torque is off or in safety (`commands_ignored`)."""
        self.commands_received += 1
        if self.acceptance.check(command) is None:
            return False
        if not self.torque_enabled or self._safety_reason or not self.watchdog.put(command, now_s):
            self.commands_ignored += 1
            return False
        return True

    # ---- the cycle ---------------------------------------------------------------------

    def step(self, now_s: float) -> LoopOutput:
        """Read, check, send: one 1 kHz cycle. Never raises on bad data; goes to safety instead."""
        self.cycles += 1
        reading = self.adapter.read()
        q = self.map.joint_positions(reading.motor_positions_rad)
        dq = self.map.joint_rates(reading.motor_velocities_rad_s)
        tau = self.map.joint_rates(reading.motor_torques_nm)
        self._check(reading, q, dq)
        command = self.watchdog.poll(now_s)  # every cycle: it also tells loop stalls apart
        if self.watchdog.tripped:
            self.trigger_safety(self.acceptance.explain(self.watchdog.tripped))

        if self._safety_reason:
            sent = self._damping
        elif not self.torque_enabled:
            sent = self._passive
        else:
            sent = self._passive if command is None else command
        self.adapter.send(
            self.map.motor_positions(sent.q_ref),
            self.map.motor_rates(sent.dq_ref),
            self.map.motor_gains(sent.kp),
            self.map.motor_gains(sent.kd),
            self.map.motor_rates(sent.tau_ff),
        )
        return LoopOutput(
            joint_positions_rad=q,
            joint_velocities_rad_s=dq,
            joint_torques_nm=tau,
            imu_quat_xyzw=np.asarray(reading.imu_quat_xyzw, dtype=np.float64),
            imu_gyro_rad_s=np.asarray(reading.imu_gyro_rad_s, dtype=np.float64),
            imu_accel_m_s2=np.asarray(reading.imu_accel_m_s2, dtype=np.float64),
            state=self.state,
            sent=sent,
            safety_reason=self._safety_reason,
        )

    def _check(self, reading: RobotReading, q: np.ndarray, dq: np.ndarray) -> None:
        if self._safety_reason:
            return
        if self.adapter.has_error():
            self.trigger_safety(f"robot error: {self.adapter.error_reason()}")
            return
        values = (q, dq, reading.motor_torques_nm, reading.imu_quat_xyzw, reading.imu_gyro_rad_s)
        if not all(np.all(np.isfinite(v)) for v in values):
            self.trigger_safety("non-finite sensor reading")
            return
        if not self._calibrated:
            return  # positions are relative to power-on: limits mean nothing yet
        low, high = self.config.lower_joint_limits_rad, self.config.upper_joint_limits_rad
        tolerance = JOINT_LIMIT_TOLERANCE_RAD
        outside = np.flatnonzero((q < low - tolerance) | (q > high + tolerance))
        if outside.size:
            j = outside[0]
            self.trigger_safety(
                f"joint {C.JOINT_NAMES[j]} at {q[j]:.3f} rad outside [{low[j]:.2f}, {high[j]:.2f}] "
                f"by more than {tolerance:g}"
            )
            return
        fast = np.flatnonzero(np.abs(dq) > self.config.max_joint_velocity_rad_s)
        if fast.size:
            j = fast[0]
            self.trigger_safety(
                f"joint {C.JOINT_NAMES[j]} velocity {dq[j]:.1f} rad/s above "
                f"{self.config.max_joint_velocity_rad_s:g}"
            )
            return
