"""What an actuator (sim_node, hardware_node) executes of /joint_commands, and for how long. ROS-free.

/joint_commands drives the motors directly, and any DDS participant on the domain can publish
it (docs/real_robot.md, "Trusted topics"). Both actuators therefore run every message through
the same two checks.

CommandAcceptance: the envelope (CommandBounds.for_robot, from the robot's safety
configuration). A command is executed only if every field of every joint lies inside it:

    q_ref   within the joint limits (constants: HAA +-1.2, HFE +-2.0, KFE +-3.1 rad)
    dq_ref  |dq_ref| <= the joint velocity limit (80 rad/s: faster trips the hardware's safety)
    kp      <= 2 x the bridge's stiffest gain (stand-up, 5 N m/rad) = 10 N m/rad
    kd      <= 2 x the bridge's stiffest damping (stand-up, 0.3 N m s/rad) = 0.6 N m s/rad
    tau_ff  |tau_ff| <= the torque limit (sim 1.9 N m, hardware max_current_a x 0.225 N m/A)

The gain bounds leave room to retune the bridge without touching the actuators; above them
nothing legitimate asks: at kp 10 the 1.9 N m limit is reached 0.19 rad off the reference,
and explicit damping at the sim's 1 kHz goes unstable near kd 1 on a shank's 4.9e-4 kg m^2 of
reflected rotor inertia (kd dt / I > 2). A feed-forward beyond the torque limit means nothing:
the drivers saturate there.

Reject, not clamp: the bridge never sends a command outside the envelope (it clips targets to
the joint limits and uses fixed gains), so one outside it is foreign or a bug, and a clamped
copy (kp 1e6 cut to 10 under a q_ref meant for something else) is a command nobody sent. A
rejected command is counted by kind (malformed, or the field out of bounds), its reason kept,
and not executed: the actuator keeps the last accepted one, and if only rejected ones arrive
the CommandWatchdog below ages that out into damping within command_timeout_s, naming the
last rejection. So a rejection ends in the same safe state as a dead bridge.
`accept(msg, source_refusal)` also refuses (kind "source") a command whose sender the actuator's
graph check refused (command_source: only the bridge's node may publish joint_commands).

CommandWatchdog: the one command timeout rule of both actuators. It holds the latest accepted
command; `poll(now_s)` once per actuator cycle says what to execute:

- nothing yet (None: joints free) until the first command;
- a command that applies torque (kp, kd or tau_ff) older than timeout_s latches damping
  (`tripped` says why, `poll` returns the damping command from then on, `put` is refused)
  until `reset()`: a restart of hardware_node, sim/reset in the sim;
- a stale passive command (zero gains and torque: free joints) holds nothing: it is dropped
  (`passive_timeouts`) and the actuator is passive again, not latched, so a bridge restarted
  before stand-up needs no actuator restart;
- age counts only time the actuator loop ran: a gap between two polls longer than stall_s
  (the process descheduled, so nobody could have taken a command in) is left out and counted
  in `loop_stalls`. A dead bridge is still caught after timeout_s of running loop.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np
from solo12_description import constants as C

from solo12_pd_bridge.joint_command_codec import CommandError, JointCommand, decode

# The bridge's stiffest gains times this is what the actuator accepts (see the module docstring).
GAIN_HEADROOM = 2.0
# Rejection counters, by cause; "source": not from the one allowed publisher (command_source).
KINDS = ("source", "malformed", "q_ref", "dq_ref", "kp", "kd", "tau_ff")
# A gap between two polls above this (20 cycles at 1 kHz) is a stall of the loop itself.
LOOP_STALL_S = 0.02


@dataclass(frozen=True)
class CommandBounds:
    """The envelope a command must lie in, per joint (JOINT_NAMES order) or per field."""

    q_min_rad: np.ndarray
    q_max_rad: np.ndarray
    max_abs_dq_ref_rad_s: float
    max_kp_nm_per_rad: float
    max_kd_nm_s_per_rad: float
    max_abs_tau_ff_nm: float

    @classmethod
    def for_robot(
        cls,
        torque_limit_nm: float = C.TORQUE_LIMIT_NM,
        max_joint_velocity_rad_s: float = C.MAX_JOINT_VELOCITY_RAD_S,
    ) -> CommandBounds:
        """SOLO12's envelope; the sim passes its torque limit, the hardware its config's."""
        return cls(
            q_min_rad=C.JOINT_LOWER_LIMITS.copy(),
            q_max_rad=C.JOINT_UPPER_LIMITS.copy(),
            max_abs_dq_ref_rad_s=float(max_joint_velocity_rad_s),
            max_kp_nm_per_rad=GAIN_HEADROOM * max(C.KP_NM_PER_RAD, C.STANDUP_KP_NM_PER_RAD),
            max_kd_nm_s_per_rad=GAIN_HEADROOM
            * max(C.KD_NM_S_PER_RAD, C.STANDUP_KD_NM_S_PER_RAD, C.SAFETY_KD_NM_S_PER_RAD),
            max_abs_tau_ff_nm=float(torque_limit_nm),
        )

    def violations(self, command: JointCommand) -> list[tuple[str, str]]:
        """(kind, one-line reason) for each field outside the envelope; empty when inside."""
        ones = np.ones(C.NUM_JOINTS)
        dq, kp, kd, tau = (
            self.max_abs_dq_ref_rad_s,
            self.max_kp_nm_per_rad,
            self.max_kd_nm_s_per_rad,
            self.max_abs_tau_ff_nm,
        )
        ranges = {  # field: lowest and highest allowed (per joint), unit
            "q_ref": (self.q_min_rad, self.q_max_rad, "rad"),
            "dq_ref": (-dq * ones, dq * ones, "rad/s"),
            "kp": (0.0 * ones, kp * ones, "N m/rad"),
            "kd": (0.0 * ones, kd * ones, "N m s/rad"),
            "tau_ff": (-tau * ones, tau * ones, "N m"),
        }
        found = []
        for kind, (low, high, unit) in ranges.items():
            value = getattr(command, kind)
            excess = np.maximum(low - value, value - high)
            if np.any(excess > 0.0):
                j = int(np.argmax(excess))  # the worst joint names the reason
                where = f"on {C.JOINT_NAMES[j]} outside [{low[j]:g}, {high[j]:g}]"
                found.append((kind, f"{kind} {value[j]:.3g} {unit} {where}"))
        return found


class CommandAcceptance:
    """Decode and bound /joint_commands; count and explain what is refused. Thread-safe."""

    def __init__(self, bounds: CommandBounds) -> None:
        self.bounds = bounds
        self._lock = threading.Lock()
        self.rejected = 0  # commands refused, whatever the cause
        self.rejected_by_kind = dict.fromkeys(KINDS, 0)  # a command out in two fields counts in both
        self.last_rejection = ""
        self._rejected_since_accept = ""  # explains a command timeout that follows

    def accept(self, msg, source_refusal: str = "") -> JointCommand | None:
        """The command a JointTrajectory carries if it may be executed, else None (counted).
        `source_refusal`: why its sender may not drive the motors (command_source), '' if it may."""
        if source_refusal:
            self._reject([("source", source_refusal)])
            return None
        try:
            command = decode(msg)
        except CommandError as error:
            self._reject([("malformed", str(error))])
            return None
        return self.check(command)

    def check(self, command: JointCommand) -> JointCommand | None:
        """`command` if it lies inside the bounds, else None (counted, reason kept)."""
        violations = self.bounds.violations(command)
        if violations:
            self._reject(violations)
            return None
        with self._lock:
            self._rejected_since_accept = ""
        return command

    def explain(self, reason: str) -> str:
        """`reason` (a command timeout), plus the last rejection since the last accepted command."""
        with self._lock:
            last = self._rejected_since_accept
        return f"{reason}; last rejected joint_commands: {last}" if last else reason

    def diagnostic_values(self) -> dict[str, str]:
        with self._lock:
            return {
                "commands_rejected": str(self.rejected),
                **{f"commands_rejected_{kind}": str(n) for kind, n in self.rejected_by_kind.items()},
                "last_rejection": self.last_rejection,
            }

    def _reject(self, violations: list[tuple[str, str]]) -> None:
        reason = "; ".join(text for _, text in violations)
        with self._lock:
            self.rejected += 1
            for kind, _ in violations:
                self.rejected_by_kind[kind] += 1
            self.last_rejection = self._rejected_since_accept = reason


class CommandWatchdog:
    """The latest accepted command and the timeout rule (module docstring). Thread-safe."""

    def __init__(
        self,
        timeout_s: float,
        damping_kd: float = C.SAFETY_KD_NM_S_PER_RAD,
        stall_s: float = LOOP_STALL_S,
    ) -> None:
        if not (timeout_s > 0.0 and stall_s > 0.0):
            raise ValueError(f"timeout_s and stall_s must be > 0, got {timeout_s}, {stall_s}")
        self.timeout_s = float(timeout_s)
        self.stall_s = float(stall_s)
        self.damping = JointCommand.damping(damping_kd)
        self._lock = threading.Lock()  # put() comes from the ROS thread, poll() from the loop
        self.tripped = ""  # why damping is latched; '' while not
        self.loop_stalls = 0
        self.passive_timeouts = 0
        self._max_age_s = 0.0  # largest age a poll saw since take_max_age_s: the margin left
        self.reset()

    def reset(self) -> None:
        """Forget the command and the latch: as after a restart (joints free until a command)."""
        with self._lock:
            self._command: JointCommand | None = None
            self._command_time_s: float | None = None
            self._stalled_since_command_s = 0.0  # loop-stall time since the command (not its age)
            self._last_poll_s: float | None = None
            self.tripped = ""

    def put(self, command: JointCommand, now_s: float) -> bool:
        """An accepted command arrived; False (dropped) while damping is latched."""
        with self._lock:
            if self.tripped:
                return False
            self._command, self._command_time_s = command, now_s
            self._stalled_since_command_s = 0.0
            return True

    @property
    def command(self) -> JointCommand | None:
        """The command held now (None: none, or a passive one went stale)."""
        return self._command

    def poll(self, now_s: float) -> JointCommand | None:
        """Once per actuator cycle: the command to execute now (None: free joints)."""
        with self._lock:
            last_poll_s, self._last_poll_s = self._last_poll_s, now_s
            if last_poll_s is not None and now_s - last_poll_s > self.stall_s:
                self.loop_stalls += 1
                if self._command_time_s is not None:  # only the part after the command's arrival
                    self._stalled_since_command_s += now_s - max(last_poll_s, self._command_time_s)
            if self.tripped:
                return self.damping
            if self._command_time_s is None:
                return None
            age_s = now_s - self._command_time_s - self._stalled_since_command_s
            self._max_age_s = max(self._max_age_s, age_s)
            if age_s <= self.timeout_s:
                return self._command
            if self._command.is_passive():  # free joints either way: wait for the next command
                self._command = self._command_time_s = None
                self.passive_timeouts += 1
                return None
            stalled_s = self._stalled_since_command_s
            stalls = f", {1e3 * stalled_s:.0f} ms of loop stalls not counted" if stalled_s else ""
            self.tripped = (
                f"no joint_commands for {1e3 * age_s:.0f} ms (timeout {1e3 * self.timeout_s:.0f} ms{stalls})"
            )
            return self.damping

    def take_max_age_s(self) -> float:
        """The oldest the held command got at a poll since the last call (for diagnostics)."""
        with self._lock:
            value, self._max_age_s = self._max_age_s, 0.0
        return value
