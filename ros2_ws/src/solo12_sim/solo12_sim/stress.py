"""`make stress`: the walking stack under hostile publishers, onlookers and node kills, bounded in time.

    python -m solo12_sim.stress [--duration S] [--onlookers N] [--policy DIR] [--course NAME]
                                [--log-dir DIR] [--actuator sim|hardware] [--kill policy|bridge]
                                [--command-timeout S] [--robot-watchdogs]

Starts the sim stack headless (StackSession, the stack of `make demo`) with the shipped
adaptive policy (policies/solo12_adaptive) on --course (default flat), stands up and walks a
circle (0.3 m/s, 0.2 rad/s), then runs its phases; --duration (default 75 s) is shared out
between them (the start-up and the stand-ups are not in it):

1. hostile: a foreign node publishes malformed and out-of-range messages on the inputs that
   must reject them without leaving `walking`: /joint_targets (wrong length, NaN), /cmd_vel
   (NaN, inf; 1e6, which the policy's filter clips to Table V), /odom (NaN, x = 1e9,
   vx = 1e3), /imu (NaN), /joint_states (wrong length, NaN), /height_map (bad step,
   wrong size, NaN and 1e9 heights). Any damping here counts as a fall.
2. hostile-damping: the inputs whose designed answer is damping: a foreign /joint_commands
   publisher (out-of-range kp 1e6 / tau_ff 1e3 and in-bounds commands alternately): the
   actuator refuses every command while it exists (command_source), its command watchdog
   latches damping; then out-of-range /joint_targets (1e6): the bridge's plausibility check
   damps. Each is a damping (`hostile_dampings`), never a fall unless the base tilts; the
   stack is reset (sim/reset after the actuator's latch) and stood up again after each.
3. onlookers: --onlookers (default 20) fresh processes (solo12_sim.stress_onlooker) join,
   subscribe to the main topics for 2 s and leave, at most two at a time. A bridge damping
   here is a watchdog trip (and a fall).
4. kills: classifier_node (non-essential) is SIGKILLed: walking must go on (distance walked,
   bridge still walking); then policy_node (essential): the time from the kill to the first
   `damping` on /pd_bridge/state as received here is kill_to_damping_ms (bar: 200 ms).

--actuator hardware runs the same with hardware_node (its 1 kHz loop on the PyBullet SOLO12,
solo12_sim.hardware_actuator) in place of sim_node, except phase 2's foreign /joint_commands:
hardware_node latches safety then, as the robot must, and only a restart clears it, so that part
is skipped with its reason (hardware_loop's tests cover the latch). --kill bridge kills the
bridge last instead of the policy: kill_to_damping_ms is then the time to the actuator's latch
(hardware_node's safety on hardware/state, sim_node's damping on sim/state). --command-timeout
sets the actuator's command watchdog; --robot-watchdogs gives the bridge and the policy their
own (the robot's) watchdogs, and the actuator the shipped robot config's command timeout,
instead of the simulated stack's 0.5 s.

falls = base tilt onsets (|roll| or |pitch| > 0.5 rad) in phases 1-3, plus any damping in
phases 1 and 3. After a fall the stack is damped, reset (sim_node; also when the robot tipped
over without a latch) and stood up again; on hardware_node a robot that tipped over (or latched)
stays down, as only a person could right it: upright=no, and the later phases run damped.
Rejections per kind are read from /diagnostics at the end of phase 3: the
actuator (commands_rejected_<kind>: rej_sim_<kind>, or rej_hardware_<kind> for hardware_node),
the bridge (<input>_rejected), the policy (rejected_<input>).
nonfinite_commands counts the non-finite /joint_commands received here over the whole run
(the hostile ones are finite: out of range or malformed, so every count is the bridge's).
Stalls of a stream, as this process receives it: onlooker_odom_gap_ms, the longest time without
the sim's odom (100 Hz) during phase 3 (a discovery stall in sim_node shows here before it trips a
watchdog); kill_height_map_gap_ms, the longest time without a height map (50 Hz) in the 1.5 s
after the classifier's kill (heightmap_node writes to the dead reader: a dying-peer stall).
Where a phase-3 stall is, from the nodes' own per-second maxima on /diagnostics:
onlooker_sim_gap_ms, the sim's largest gap between two joint_states publications (a pause in
the sim itself; on hardware_node its 1 kHz loop's largest lateness, period_err_max_ms), and
onlooker_bridge_input_age_ms, the oldest joint_states, imu or joint_targets at a bridge watchdog
step (the margin those watchdogs had), and onlooker_policy_publish_ms,
the policy loop's longest joint_targets publish call (a write blocked by discovery). A gap
here larger than all of them is this process's own (it runs at normal priority beside the
onlookers' start-up).
Last line:

    falls=... watchdog_trips=... nonfinite_commands=... hostile_dampings=... upright=yes|no
    kill_to_damping_ms=...
    non_essential_kill_walk_m=... onlooker_joins=... onlooker_odom_gap_ms=...
    onlooker_sim_gap_ms=... onlooker_bridge_input_age_ms=... onlooker_policy_publish_ms=...
    kill_height_map_gap_ms=...
    rej_sim_<kind>=... rej_bridge_<input>=... rej_policy_<input>=... duration_s=...

Exit code 0 when it ran to the end (whatever the figures), 1 when the stack failed to come
up or failed in a way the phases do not expect, 2 for bad arguments.
"""

from __future__ import annotations

import argparse
import math
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import rclpy
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Image, Imu, JointState
from solo12_description import constants as C
from solo12_node_kit.qos import topic_qos
from solo12_pd_bridge.joint_command_codec import JointCommand, encode
from solo12_pd_bridge.safety import SafetyConfig
from solo12_policy.policy_runtime import Timeouts
from solo12_terrain_classifier.height_map_msg import fill_height_map_image
from trajectory_msgs.msg import JointTrajectory

from solo12_sim import hardware_actuator
from solo12_sim.sim_stack import SIM_WATCHDOG_S
from solo12_sim.stack_client import LATCHED_STATES, largest_gap_ms
from solo12_sim.stack_session import StackError, StackSession
from solo12_sim.stack_supervisor import _interrupt_when_parent_dies

WALK_CMD = (0.3, 0.0, 0.2)
CMD_PERIOD_S = 0.05
HOSTILE_PERIOD_S = 0.05  # each hostile topic at 20 Hz
TILT_FALL_RAD = 0.5
ONLOOKER_SECONDS = 2.0
ONLOOKERS_AT_ONCE = 2
DEFAULT_POLICY = "policies/solo12_adaptive"
ACTUATORS = ("sim", "hardware")
SETTLE_AFTER_RESET_S = 0.5  # as the PyBullet Table IV runner waits after its sim/reset
# --kill: the essential node killed at the end, and the damping its loss must end in.
ESSENTIAL_KILLS = {"policy": "policy_node", "bridge": "pd_bridge_node"}
# Shares of --duration: hostile, hostile-damping (two parts), onlookers, kills.
SHARES = {"hostile": 0.3, "hostile_damping": 0.2, "onlookers": 0.35, "kills": 0.15}


def actuator_status(actuator: str) -> str:
    """The status name of the actuator's /diagnostics: sim_node's, or hardware_node's loop."""
    return "sim" if actuator == "sim" else hardware_actuator.DIAGNOSTICS_NAME


# --- hostile messages ------------------------------------------------------------------------------
def _joint_state(positions: list[float], names: list[str] | None = None) -> JointState:
    msg = JointState()
    msg.name = list(C.JOINT_NAMES) if names is None else names
    msg.position = [float(v) for v in positions]
    msg.velocity = [0.0] * len(positions)
    msg.effort = [0.0] * len(positions)
    return msg


def _twist(vx: float, vy: float = 0.0, wz: float = 0.0) -> Twist:
    msg = Twist()
    msg.linear.x, msg.linear.y, msg.angular.z = vx, vy, wz
    return msg


def _odom(x: float, vx: float = 0.0, qw: float = 1.0) -> Odometry:
    msg = Odometry()
    msg.header.frame_id, msg.child_frame_id = "odom", "base_link"
    msg.pose.pose.position.x, msg.pose.pose.position.z = x, 0.2
    msg.pose.pose.orientation.w = qw
    msg.twist.twist.linear.x = vx
    return msg


def _imu(qw: float) -> Imu:
    msg = Imu()
    msg.orientation.w = qw
    return msg


def _height_map(kind: str) -> Image:
    msg = fill_height_map_image(Image(), np.zeros(C.HEIGHT_MAP_SHAPE[0] * C.HEIGHT_MAP_SHAPE[1]))
    if kind == "step":
        msg.step = 100
    elif kind == "size":
        msg.height = 3
    elif kind in ("nan", "huge"):
        value = np.float32("nan") if kind == "nan" else np.float32(1e9)
        msg.data = np.full(C.HEIGHT_MAP_SHAPE[0] * C.HEIGHT_MAP_SHAPE[1], value, dtype="<f4").tobytes()
    return msg


def _short_command() -> JointTrajectory:
    msg = _command(3.0, 0.0)
    msg.joint_names = msg.joint_names[:5]  # malformed: 5 names for 12 values
    return msg


def _command(kp: float, tau_ff: float) -> JointTrajectory:
    n = C.NUM_JOINTS
    return encode(
        JointCommand(
            q_ref=np.array(C.NOMINAL_JOINT_POS, dtype=np.float64),
            dq_ref=np.zeros(n),
            kp=np.full(n, kp),
            kd=np.full(n, 0.2),
            tau_ff=np.full(n, tau_ff),
        )
    )


NAN = float("nan")
QUIET_HOSTILE: dict[str, tuple[type, list[object]]] = {
    "joint_targets": (JointState, [_joint_state([0.1] * 5), _joint_state([NAN] * C.NUM_JOINTS)]),
    "cmd_vel": (Twist, [_twist(NAN), _twist(float("inf"), 0.0, NAN), _twist(1e6, -1e6, 1e6)]),
    "odom": (Odometry, [_odom(NAN), _odom(1e9), _odom(0.0, vx=1e3), _odom(0.0, qw=NAN)]),
    "imu": (Imu, [_imu(NAN)]),
    "joint_states": (JointState, [_joint_state([0.0] * 7), _joint_state([NAN] * C.NUM_JOINTS)]),
    "height_map": (Image, [_height_map(k) for k in ("step", "size", "nan", "huge")]),
}
FOREIGN_COMMANDS = (
    JointTrajectory,
    [_command(1e6, 0.0), _command(3.0, 1e3), _short_command(), _command(3.0, 0.0)],
)
WILD_TARGETS = (JointState, [_joint_state([1e6] * C.NUM_JOINTS)])


class Hostile:
    """A foreign node (own rclpy context) publishing bad messages, round robin per topic."""

    def __init__(self, domain_id: int) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node("stress_hostile", context=self.context)
        self.sent = 0
        self._pubs: dict[str, tuple[object, list[object]]] = {}

    def open(self, topics: dict[str, tuple[type, list[object]]]) -> None:
        for topic, (msg_type, variants) in topics.items():
            self._pubs[topic] = (self.node.create_publisher(msg_type, topic, topic_qos(topic)), variants)

    def close_all(self) -> None:
        for publisher, _ in self._pubs.values():
            self.node.destroy_publisher(publisher)
        self._pubs.clear()

    def publish(self) -> None:
        for publisher, variants in self._pubs.values():
            publisher.publish(variants[self.sent % len(variants)])
        self.sent += 1

    def shutdown(self) -> None:
        self.close_all()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


# --- the run -----------------------------------------------------------------------------------
class Stress:
    def __init__(self, session: StackSession, hostile: Hostile, actuator: str = "sim") -> None:
        self.session = session
        self.hostile = hostile
        self.actuator = actuator
        self.actuator_status = actuator_status(actuator)
        self.client = session.require_client()
        self.falls = 0
        self._tilted = False
        self.counting_falls = False
        self.fall_notes: list[str] = []
        self.phase = "start"  # named in a fall's note
        self.upright = True  # False once the robot is down for good (hardware_node, tipped over)

    def tick(self, seconds: float, hostile: bool = False, extra: Callable[[], None] | None = None) -> None:
        """Walk for `seconds`: cmd_vel and hostile messages at 20 Hz, falls counted, nodes checked."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.client.send_cmd_vel(*WALK_CMD)
            if hostile:
                self.hostile.publish()
            if extra is not None:
                extra()
            self.client.spin_for(CMD_PERIOD_S)
            self._watch_tilt()
            self.session.check_alive()

    def _watch_tilt(self) -> None:
        b = self.client.base
        tilt = max(abs(b.roll_rad), abs(b.pitch_rad))
        if not math.isfinite(tilt):
            return
        if tilt > TILT_FALL_RAD and not self._tilted:
            self._tilted = True
            if self.counting_falls:
                self.falls += 1
                self.fall_notes.append(f"tilt {tilt:.2f} rad in phase {self.phase}")
        elif tilt < 0.3:
            self._tilted = False

    def dampings_since(self, seen: int) -> int:
        return sum(1 for _, state in self.client.watch.bridge_states[seen:] if state == "damping")

    def actuator_damping(self) -> bool:
        return self.client.actuator_latched()

    def tipped_over(self) -> bool:
        """Lying beyond the bridge's tilt limit: it refuses to stand up from there."""
        b = self.client.base
        return max(abs(b.roll_rad), abs(b.pitch_rad)) > SafetyConfig().tilt_limit_rad

    def recover(self, reset: bool) -> bool:
        """Damp, (sim/reset), stand up and walk again; False where nothing here can right the robot.

        A robot that tipped over without a latch (a fall, not a refusal) is reset like a latched
        one on sim_node. On hardware_node nothing but a person can right it (as on the robot):
        the run goes on damped, so the kills are still measured, and `upright` says it stayed down.
        """
        if not self.upright:
            return False
        ok, message = self.client.call("damp", timeout_s=2.0)
        if not ok:
            raise StackError(f"pd_bridge/damp refused: {message}")
        self.client.spin_for(0.3)
        reset = reset or self.tipped_over()
        if reset and self.actuator == "hardware":
            self.upright = False
            b = self.client.base
            why = "latched safety, which only a restart clears" if self.actuator_damping() else "tipped over"
            print(
                f"hardware_node {why} (roll {b.roll_rad:+.2f} rad, pitch {b.pitch_rad:+.2f} rad): as on "
                "the robot nothing here can right it; the remaining phases run damped",
                flush=True,
            )
            return False
        if reset:
            ok, message = self.client.call("reset", timeout_s=2.0)
            if not ok:
                raise StackError(f"sim/reset refused: {message}")
            self.client.spin_until(lambda: not self.actuator_damping(), 2.5)
            # The reset drops the passive robot at the start pose: a stand-up begun while it is
            # still falling rolled it over (1 of 5 runs once the latch's end showed at once).
            self.client.spin_for(SETTLE_AFTER_RESET_S)
        self.session.stand_up_and_walk()
        return True


def run_onlookers(stress: Stress, count: int, seconds: float, log_dir: Path) -> int:
    """Start `count` onlookers (ONLOOKERS_AT_ONCE at most) while walking; returns the joins that ran."""
    env = stress.session.env
    cmd = [sys.executable, "-m", "solo12_sim.stress_onlooker", "--seconds", f"{ONLOOKER_SECONDS:g}"]
    running: list[subprocess.Popen] = []
    joins = 0
    started = 0
    gap_s = max(0.2, seconds / max(1, count))
    next_s = time.monotonic()
    log = open(log_dir / "onlookers.log", "ab")  # noqa: SIM115 - closed in finally
    try:

        def step() -> None:
            nonlocal started, joins, next_s
            for proc in [p for p in running if p.poll() is not None]:
                running.remove(proc)
                joins += proc.returncode == 0
            now = time.monotonic()
            if started < count and now >= next_s and len(running) < ONLOOKERS_AT_ONCE:
                running.append(
                    subprocess.Popen(
                        cmd, env=env, stdout=log, stderr=log, preexec_fn=_interrupt_when_parent_dies
                    )
                )
                started += 1
                next_s = now + gap_s

        deadline = time.monotonic() + seconds + 60.0  # the last ones finish; bounded
        while (started < count or running) and time.monotonic() < deadline:
            stress.tick(CMD_PERIOD_S, extra=step)
    finally:
        for proc in running:
            proc.kill()
            proc.wait()
        log.close()
    return joins


def rejections(client, actuator: str = "sim") -> dict[str, str]:
    diags = client.watch.diagnostics
    out: dict[str, str] = {}
    for key, value in sorted(diags.get(actuator_status(actuator), {}).items()):
        if key.startswith("commands_rejected_"):
            out[f"rej_{actuator}_{key.removeprefix('commands_rejected_')}"] = value
    for key, value in sorted(diags.get("pd_bridge", {}).items()):
        if key.endswith("_rejected"):
            out[f"rej_bridge_{key.removesuffix('_rejected')}"] = value
    for key, value in sorted(client.policy_diagnostics().items()):
        if key.startswith("rejected_"):
            out[f"rej_policy_{key.removeprefix('rejected_')}"] = value
    return out


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="solo12_sim.stress", description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=75.0, help="time of the phases (s)")
    parser.add_argument("--onlookers", type=int, default=20, help="onlooker joins in phase 3")
    parser.add_argument("--policy", default=DEFAULT_POLICY, help="policy bundle dir")
    parser.add_argument("--course", default="flat", help="terrain course (sim_node, heightmap_node)")
    parser.add_argument("--log-dir", type=Path, default=None, help="node logs (default: a temp dir)")
    parser.add_argument(
        "--actuator",
        choices=ACTUATORS,
        default="sim",
        help="the node that owns the actuators: sim_node, or hardware_node on the PyBullet SOLO12",
    )
    parser.add_argument(
        "--kill",
        choices=tuple(ESSENTIAL_KILLS),
        default="policy",
        help="the essential node killed last: policy (the bridge damps) or bridge (the actuator's "
        "command watchdog latches damping)",
    )
    parser.add_argument(
        "--command-timeout",
        type=float,
        default=None,
        help="the actuator's command watchdog (s); default the session's 0.5, or with "
        "--robot-watchdogs the shipped robot config's (0.05)",
    )
    parser.add_argument(
        "--robot-watchdogs",
        action="store_true",
        help="the bridge's and the policy's own watchdogs (the robot's: joint states 20 ms, IMU and "
        "targets 50 ms) instead of the simulated stack's 0.5 s",
    )
    return parser.parse_args(argv)


def robot_watchdog_params() -> dict[str, dict[str, float]]:
    """The bridge's and the policy's watchdogs as their nodes default to (the robot's figures),
    over the simulated stack's SIM_WATCHDOG_S."""
    safety, timeouts = SafetyConfig(), Timeouts()
    return {
        "pd_bridge_node": {
            "joint_state_timeout_s": safety.joint_state_timeout_s,
            "imu_timeout_s": safety.imu_timeout_s,
            "target_timeout_s": safety.target_timeout_s,
        },
        "policy_node": {
            "joint_state_timeout_s": timeouts.joint_state_s,
            "imu_timeout_s": timeouts.imu_s,
            "odom_timeout_s": timeouts.odom_s,
        },
    }


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if not (math.isfinite(args.duration) and args.duration >= 4.0) or args.onlookers < 0:
        print("--duration must be >= 4 s and --onlookers >= 0", file=sys.stderr)
        return 2
    if args.command_timeout is not None and not (
        math.isfinite(args.command_timeout) and 0.0 < args.command_timeout <= 5.0
    ):
        print("--command-timeout must be in (0, 5] s", file=sys.stderr)
        return 2
    if args.actuator == "hardware" and args.course != "flat":
        # The PyBullet adapter's world is a plane: the height maps would show a course it lacks.
        print("--actuator hardware walks on flat ground only (--course flat)", file=sys.stderr)
        return 2
    t0 = time.monotonic()
    log_dir = args.log_dir or Path(tempfile.mkdtemp(prefix="solo12_stress_"))
    log_dir.mkdir(parents=True, exist_ok=True)
    actuator = None
    command_timeout_s = args.command_timeout
    if command_timeout_s is None and not args.robot_watchdogs:
        command_timeout_s = SIM_WATCHDOG_S
    node_params: dict[str, dict[str, object]] = {"sim_node": {"gui": False}}
    if args.actuator == "hardware":
        actuator = hardware_actuator.hardware_actuator(log_dir, command_timeout_s=command_timeout_s)
    else:
        if command_timeout_s is None:  # the robot's, from the config hardware_node would read
            command_timeout_s = hardware_actuator.robot_command_timeout_s()
        node_params["sim_node"]["command_timeout_s"] = command_timeout_s
    if args.robot_watchdogs:
        node_params.update(robot_watchdog_params())
    session = StackSession(
        log_dir,
        policy_dir=args.policy,
        course=args.course,
        node_params=node_params,
        actuator=actuator,
    )
    print(f"ROS_DOMAIN_ID={session.domain_id}; actuator {args.actuator}; node logs in {log_dir}", flush=True)
    share = {k: v * args.duration for k, v in SHARES.items()}
    hostile: Hostile | None = None
    figures: dict[str, object] = {}
    try:
        session.start()
        session.stand_up_and_walk()
        hostile = Hostile(session.domain_id)
        s = Stress(session, hostile, args.actuator)
        c = s.client
        s.tick(1.0)
        s.counting_falls = True

        # 1. hostile, quiet
        s.phase = "hostile"
        seen = len(c.watch.bridge_states)
        hostile.open(QUIET_HOSTILE)
        s.tick(share["hostile"], hostile=True)
        hostile.close_all()
        quiet_dampings = s.dampings_since(seen)
        s.falls += quiet_dampings
        print(
            f"phase hostile: {hostile.sent} rounds on {len(QUIET_HOSTILE)} topics, "
            f"dampings={quiet_dampings} bridge={c.bridge_state} falls_so_far={s.falls}",
            flush=True,
        )
        if c.bridge_state != "walking":
            s.recover(reset=s.actuator_damping())

        # 2. hostile, damping expected
        hostile_dampings = 0
        cases = [
            ("joint_commands", {"joint_commands": FOREIGN_COMMANDS}, True),
            ("joint_targets", {"joint_targets": WILD_TARGETS}, False),
        ]
        if args.actuator == "hardware":
            cases = cases[1:]
            print(
                "phase hostile-damping joint_commands: skipped on hardware_node (its latched safety "
                "needs a restart; tests/test_hardware_loop.py covers the refusals and the latch)",
                flush=True,
            )
        for name, topics, reset in cases:
            s.phase = f"hostile-damping {name}"
            seen = len(c.watch.bridge_states)
            hostile.open(topics)
            start = time.monotonic()
            damped = False
            while time.monotonic() - start < max(0.5, share["hostile_damping"] / 2):
                s.tick(CMD_PERIOD_S, hostile=True)
                damped = s.dampings_since(seen) > 0 or s.actuator_damping()
                if damped:
                    break
            hostile.close_all()

            # The actuator's latch shows on sim/state (hardware/state) within 20 ms.
            def latched(seen: int = seen) -> bool:
                return s.dampings_since(seen) > 0 or s.actuator_damping()

            damped = damped or c.spin_until(latched, 2.0)
            hostile_dampings += damped
            how = "bridge" if s.dampings_since(seen) else "actuator" if damped else "none"
            print(
                f"phase hostile-damping {name}: damped={damped} by={how} "
                f"after {time.monotonic() - start:.2f} s; reason: {session.last_bridge_fault() or '-'}",
                flush=True,
            )
            s.counting_falls = False  # the sinking and the stand-up are not the hostile's falls
            s.recover(reset=reset or s.actuator_damping())
            s.phase = f"walk after hostile-damping {name}"
            s.tick(1.0)
            s.counting_falls = True

        # 3. onlookers
        s.phase = "onlookers"
        seen = len(c.watch.bridge_states)
        started_s = time.monotonic()
        joins = run_onlookers(s, args.onlookers, share["onlookers"], log_dir)
        trips = s.dampings_since(seen)
        s.falls += trips
        onlooker_odom_gap_ms = largest_gap_ms(c.watch.odom_times_s, started_s, time.monotonic())
        c.spin_for(1.1)  # the nodes' diagnostics of the phase's last second
        # The actuator's own pause: sim_node's largest gap between two joint_states; hardware_node's
        # largest lateness of a 1 kHz cycle (it publishes from that loop).
        gap_key = "sensor_gap_max_ms" if args.actuator == "sim" else "period_err_max_ms"
        sim_gap_ms = c.diagnostics_max(s.actuator_status, gap_key, started_s)
        sim_publish_ms = c.diagnostics_max(s.actuator_status, "sensor_publish_max_ms", started_s)
        bridge_ages_ms = {
            source: c.diagnostics_max("pd_bridge", f"{source}_age_max_ms", started_s)
            for source in ("joint_states", "imu", "joint_targets")
        }
        bridge_age_ms = max((v for v in bridge_ages_ms.values() if math.isfinite(v)), default=math.nan)
        policy_publish_ms = c.diagnostics_max("policy_node: loop", "publish_ms_max", started_s)
        print(
            f"phase onlookers: joins={joins}/{args.onlookers} watchdog_trips={trips} "
            f"largest odom gap here {onlooker_odom_gap_ms:.0f} ms; the sim's own joint_states gap "
            f"{sim_gap_ms:.0f} ms (publish call {sim_publish_ms:.1f} ms); "
            "oldest input at the bridge's watchdogs "
            + ", ".join(f"{k} {v:.0f} ms" for k, v in bridge_ages_ms.items())
            + f"; the policy loop's longest publish call {policy_publish_ms:.1f} ms "
            f"bridge={c.bridge_state} reason: {session.last_bridge_fault() if trips else '-'}",
            flush=True,
        )
        if c.bridge_state != "walking":
            s.recover(reset=s.actuator_damping())
        s.counting_falls = False
        c.spin_for(1.2)  # one more round of diagnostics
        rejected = rejections(c, args.actuator)

        # 4. kills
        kill_share = max(1.5, share["kills"] - 0.5)
        x0, y0 = c.base.x_m, c.base.y_m
        killed_s = time.monotonic()
        session.supervisor["classifier_node"].kill()
        s.tick(kill_share)
        walk_m = math.hypot(c.base.x_m - x0, c.base.y_m - y0)
        # heightmap_node writes to the killed classifier: does its stream pause (dying peer)?
        kill_height_map_gap_ms = largest_gap_ms(c.watch.height_map_times_s, killed_s, time.monotonic())
        print(
            f"phase kill non-essential: classifier_node killed, walked {walk_m:.2f} m in "
            f"{kill_share:.1f} s after it, largest height_map gap {kill_height_map_gap_ms:.0f} ms, "
            f"bridge={c.bridge_state} lost={session.lost}",
            flush=True,
        )
        seen = len(c.watch.bridge_states)
        seen_latches = len(c.watch.actuator_states)
        essential = ESSENTIAL_KILLS[args.kill]
        killed_s = time.monotonic()
        session.supervisor[essential].kill()
        kill_ms = float("nan")
        try:
            s.tick(3.0)
            print(f"phase kill essential: the session did not stop after {essential}'s kill", flush=True)
        except StackError as exc:
            # The policy's loss ends in the bridge's damping; the bridge's in the actuator's latch.
            if args.kill == "policy":
                damped = [t for t, state in c.watch.bridge_states[seen:] if state == "damping"]
            else:
                latches = c.watch.actuator_states[seen_latches:]
                damped = [t for t, state in latches if state in LATCHED_STATES]
            if damped:
                kill_ms = 1e3 * (damped[0] - killed_s)
            print(f"phase kill essential: {essential} killed -> {exc}"[:400], flush=True)
        figures = {
            "actuator": args.actuator,
            "falls": s.falls,
            "watchdog_trips": trips,
            "nonfinite_commands": c.watch.non_finite_joint_commands,
            "hostile_dampings": hostile_dampings,
            "upright": "yes" if s.upright else "no",
            "killed": args.kill,
            "watchdogs": "robot" if args.robot_watchdogs else "sim",
            "kill_to_damping_ms": f"{kill_ms:.0f}",
            "non_essential_kill_walk_m": f"{walk_m:.2f}",
            "onlooker_joins": joins,
            "onlooker_odom_gap_ms": f"{onlooker_odom_gap_ms:.0f}",
            "onlooker_sim_gap_ms": f"{sim_gap_ms:.0f}",
            "onlooker_bridge_input_age_ms": f"{bridge_age_ms:.0f}",
            "onlooker_policy_publish_ms": f"{policy_publish_ms:.1f}",
            "kill_height_map_gap_ms": f"{kill_height_map_gap_ms:.0f}",
            **rejected,
        }
        if s.fall_notes:
            print(f"falls: {', '.join(s.fall_notes)}", flush=True)
    except StackError as exc:
        print(f"stress failed: {exc}", file=sys.stderr)
        return 1
    finally:
        if hostile is not None:
            hostile.shutdown()
        session.stop()
    figures["duration_s"] = f"{time.monotonic() - t0:.1f}"
    print(" ".join(f"{k}={v}" for k, v in figures.items()), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
