"""The operator's side of the running stack over DDS: cmd_vel out, state in, bridge services.

Used by `bringup`, `bench_loop` and the sim-in-the-loop tests, so all three
drive and watch the stack the same way. It owns an rclpy context on the given
domain (never the global one, so a test process can hold several), one node
and rclpy's C++ EventsExecutor (see solo12_node_kit.executor) that the caller spins through
`spin_for` / `spin_until` between its own work. Python's SingleThreadedExecutor cost this
client ~40 % of a core at the stack's message rates (odom, targets, height maps, diagnostics)
on the 2-core machine, CPU the stack's 0.25 s watchdogs then missed.

What it shows is what an operator's summary prints, so it keeps only what can be true:
odom that is finite and within solo12_description.sensor_bounds, height maps the topic's
codec decodes (and within the bounds), terrain classes the classifier can output. Anything
else is counted in `watch.ignored` (by topic) and the previous value stays.

Stopping: with a `stop` (solo12_node_kit.stop_signals.StopSignals), every spin checks it
between spin_once calls and raises KeyboardInterrupt there, never inside rclpy's message
conversion (where a raised KeyboardInterrupt turns into pybind's RuntimeError).
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Image, JointState
from solo12_description import constants as C
from solo12_description.orientation import roll_pitch_yaw
from solo12_description.sensor_bounds import heights_violation, odom_violation
from solo12_node_kit.executor import events_executor
from solo12_node_kit.qos import observer_qos, topic_qos
from solo12_node_kit.stop_signals import StopSignals
from solo12_terrain_classifier.classes import TERRAIN_CLASSES
from solo12_terrain_classifier.height_map_msg import HeightMapMessageError, decode_height_map_image
from std_msgs.msg import Bool, String
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

BRIDGE_SERVICES = ("stand_up", "walk", "damp", "passive")
_HEIGHT_MAP_CENTRE = (C.HEIGHT_MAP_SHAPE[0] // 2) * C.HEIGHT_MAP_SHAPE[1] + C.HEIGHT_MAP_SHAPE[1] // 2


@dataclass
class BaseState:
    """Latest odom: position (m) in odom, attitude (rad), twist in base_link (m/s, rad/s)."""

    stamp_s: float = float("nan")  # monotonic receive time
    x_m: float = float("nan")
    y_m: float = float("nan")
    z_m: float = float("nan")
    roll_rad: float = float("nan")
    pitch_rad: float = float("nan")
    yaw_rad: float = float("nan")
    vx_mps: float = float("nan")
    vy_mps: float = float("nan")
    yaw_rate_radps: float = float("nan")


ARRIVALS_KEPT = 20000  # 200 s of odom at 100 Hz
# The actuator states that mean damping is latched: sim_node's sim/state, hardware_node's hardware/state.
LATCHED_STATES = ("damping", "safety")


def largest_gap_ms(times_s: Sequence[float], start_s: float, end_s: float) -> float:
    """Longest time (ms) without an arrival between start_s and end_s (NaN when none came)."""
    inside = [t for t in times_s if start_s <= t <= end_s]
    if not inside:
        return float("nan")
    edges = np.diff(np.array([start_s, *inside, end_s]))
    return float(1e3 * edges.max())


@dataclass
class Watch:
    """What the client saw since it started (or since `reset_counts`)."""

    joint_target_times_s: list[float] = field(default_factory=list)
    # Arrival times (monotonic s) of the sim's odom and of the height maps, the last ARRIVALS_KEPT:
    # the stress test reads a stream's pauses from their gaps (largest_gap_ms).
    odom_times_s: deque[float] = field(default_factory=lambda: deque(maxlen=ARRIVALS_KEPT))
    height_map_times_s: deque[float] = field(default_factory=lambda: deque(maxlen=ARRIVALS_KEPT))
    joint_commands_received: int = 0
    non_finite_joint_commands: int = 0
    non_finite_joint_targets: int = 0
    bridge_states: list[tuple[float, str]] = field(default_factory=list)
    # The actuator's state as it changes (arrival s, state): hardware_node's hardware/state or
    # sim_node's sim/state, whichever runs (a session has one actuator).
    actuator_states: list[tuple[float, str]] = field(default_factory=list)
    diagnostics: dict[str, dict[str, str]] = field(default_factory=dict)  # status name -> key/values
    # Every diagnostics status as it came, (arrival s, status name, key/values), the last
    # ARRIVALS_KEPT: per-second maxima the nodes report (the sim's sensor gaps, the bridge's input
    # ages) over a phase of a run.
    diagnostics_history: deque[tuple[float, str, dict[str, str]]] = field(
        default_factory=lambda: deque(maxlen=ARRIVALS_KEPT)
    )
    ignored: dict[str, int] = field(default_factory=dict)  # topic -> messages not believed (see module doc)


class StackClient:
    def __init__(
        self,
        domain_id: int,
        name: str = "stack_client",
        watch_commands: bool = True,
        stop: StopSignals | None = None,
    ) -> None:
        self.stop = stop
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = events_executor(self.context)
        self.executor.add_node(self.node)
        self.base = BaseState()
        self.terrain_class = ""
        self.bridge_state = ""
        self.ground_height_m = float("nan")  # terrain height under the base, from the height map
        # sim/base_contact (sim_node only): the base touches something now; touches begun so far.
        self.base_contact = False
        self.base_contact_onsets = 0
        self.watch = Watch()
        node = self.node
        self.cmd_vel_pub = node.create_publisher(Twist, "cmd_vel", topic_qos("cmd_vel"))
        node.create_subscription(Odometry, "odom", self._on_odom, topic_qos("odom"))
        node.create_subscription(String, "terrain_type", self._on_terrain, topic_qos("terrain_type"))
        node.create_subscription(
            String, "pd_bridge/state", self._on_bridge_state, topic_qos("pd_bridge/state")
        )
        for topic in ("hardware/state", "sim/state"):
            node.create_subscription(String, topic, self._on_actuator_state, topic_qos(topic))
        # Targets and commands are counted (rates, non-finite ones): a deeper queue than the topic's.
        node.create_subscription(
            JointState, "joint_targets", self._on_targets, observer_qos("joint_targets", 10)
        )
        node.create_subscription(
            DiagnosticArray, "diagnostics", self._on_diagnostics, topic_qos("diagnostics")
        )
        node.create_subscription(Image, "height_map", self._on_height_map, topic_qos("height_map"))
        node.create_subscription(
            Bool, "sim/base_contact", self._on_base_contact, topic_qos("sim/base_contact")
        )
        if watch_commands:
            node.create_subscription(
                JointTrajectory, "joint_commands", self._on_commands, observer_qos("joint_commands", 10)
            )
        self._bridge_clients = {s: node.create_client(Trigger, f"pd_bridge/{s}") for s in BRIDGE_SERVICES}
        self._reset_client = node.create_client(Trigger, "sim/reset")

    # --- callbacks -------------------------------------------------------------------------------
    def _ignore(self, topic: str) -> None:
        self.watch.ignored[topic] = self.watch.ignored.get(topic, 0) + 1

    def _on_odom(self, msg: Odometry) -> None:
        self.watch.odom_times_s.append(time.monotonic())
        p, q, t = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist
        values = (p.x, p.y, p.z, q.x, q.y, q.z, q.w, t.linear.x, t.linear.y, t.linear.z, t.angular.z)
        if not all(math.isfinite(v) for v in values) or odom_violation(
            (p.x, p.y, p.z), (t.linear.x, t.linear.y, t.linear.z)
        ):
            self._ignore("odom")
            return
        roll, pitch, yaw = (float(a) for a in roll_pitch_yaw(np.array([q.x, q.y, q.z, q.w]), "xyzw"))
        self.base = BaseState(
            time.monotonic(), p.x, p.y, p.z, roll, pitch, yaw, t.linear.x, t.linear.y, t.angular.z
        )

    def _on_base_contact(self, msg: Bool) -> None:
        if msg.data and not self.base_contact:
            self.base_contact_onsets += 1
        self.base_contact = bool(msg.data)

    def _on_terrain(self, msg: String) -> None:
        if msg.data not in TERRAIN_CLASSES:
            self._ignore("terrain_type")
            return
        self.terrain_class = msg.data

    def _on_bridge_state(self, msg: String) -> None:
        self.bridge_state = msg.data
        self.watch.bridge_states.append((time.monotonic(), msg.data))

    def _on_actuator_state(self, msg: String) -> None:
        self.watch.actuator_states.append((time.monotonic(), msg.data))

    def _on_targets(self, msg: JointState) -> None:
        self.watch.joint_target_times_s.append(time.monotonic())
        if not all(math.isfinite(v) for v in msg.position):
            self.watch.non_finite_joint_targets += 1

    def _on_commands(self, msg: JointTrajectory) -> None:
        self.watch.joint_commands_received += 1
        values = [v for p in msg.points for v in (*p.positions, *p.velocities, *p.effort)]
        if not all(math.isfinite(v) for v in values):
            self.watch.non_finite_joint_commands += 1

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            self.watch.diagnostics[status.name] = values
            self.watch.diagnostics_history.append((time.monotonic(), status.name, values))

    def _on_height_map(self, msg: Image) -> None:
        self.watch.height_map_times_s.append(time.monotonic())
        try:
            heights = decode_height_map_image(msg)
        except HeightMapMessageError:
            self._ignore("height_map")
            return
        base_z = self.base.z_m if math.isfinite(self.base.z_m) else None
        if heights_violation(heights, base_z):
            self._ignore("height_map")
            return
        self.ground_height_m = float(heights[_HEIGHT_MAP_CENTRE])

    # --- spinning --------------------------------------------------------------------------------
    def _spin_once(self, timeout_s: float) -> None:
        if self.stop is not None:
            self.stop.check()  # KeyboardInterrupt here, between spins
        self.executor.spin_once(timeout_sec=timeout_s)

    def spin_for(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while True:
            left = deadline - time.monotonic()
            if left <= 0.0:
                return
            self._spin_once(min(left, 0.01))

    def spin_until(self, predicate: Callable[[], bool], timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if predicate():
                return True
            self._spin_once(0.01)
        return predicate()

    # --- acting ----------------------------------------------------------------------------------
    def send_cmd_vel(self, vx_mps: float, vy_mps: float = 0.0, yaw_rate_radps: float = 0.0) -> None:
        msg = Twist()
        msg.linear.x, msg.linear.y, msg.angular.z = float(vx_mps), float(vy_mps), float(yaw_rate_radps)
        self.cmd_vel_pub.publish(msg)

    def call(self, service: str, timeout_s: float = 5.0) -> tuple[bool, str]:
        """Call pd_bridge/<service> or sim/reset ('reset'); (success, message), never raises."""
        client = self._reset_client if service == "reset" else self._bridge_clients[service]
        if not self.spin_until(client.service_is_ready, timeout_s):
            return False, f"service {client.srv_name} not available after {timeout_s:.1f} s"
        future = client.call_async(Trigger.Request())
        if not self.spin_until(future.done, timeout_s):
            return False, f"service {client.srv_name} did not answer within {timeout_s:.1f} s"
        response = future.result()
        return bool(response.success), str(response.message)

    # --- reading ---------------------------------------------------------------------------------
    def odom_age_s(self) -> float:
        return time.monotonic() - self.base.stamp_s if math.isfinite(self.base.stamp_s) else float("inf")

    def height_above_ground_m(self) -> float:
        ground = self.ground_height_m if math.isfinite(self.ground_height_m) else 0.0
        return self.base.z_m - ground

    def target_rate_hz(self, window_s: float = 1.0) -> float:
        """joint_targets messages per second over the last window_s."""
        now = time.monotonic()
        recent = [t for t in self.watch.joint_target_times_s[-400:] if now - t <= window_s]
        return len(recent) / window_s

    def diagnostics_max(self, status_name: str, key: str, since_s: float) -> float:
        """The largest numeric `key` of `status_name`'s diagnostics received since `since_s`
        (monotonic s); nan if none."""
        found = []
        for at_s, name, values in self.watch.diagnostics_history:
            if at_s > since_s and name == status_name:
                try:
                    found.append(float(values[key]))
                except (KeyError, ValueError):
                    continue
        finite = [v for v in found if math.isfinite(v)]
        return max(finite) if finite else math.nan

    def actuator_latched(self) -> bool:
        """The actuator's command watchdog has latched damping: sim_node's sim/state = damping or
        hardware_node's hardware/state = safety, as the latest says (published within 20 ms of a
        change); before one has arrived, the 1 Hz diagnostics (actuator=damping, state=safety)."""
        if self.watch.actuator_states:
            return self.watch.actuator_states[-1][1] in LATCHED_STATES
        return any(
            v.get("actuator") == "damping" or v.get("state") == "safety"
            for v in self.watch.diagnostics.values()
        )

    def policy_diagnostics(self) -> dict[str, str]:
        for name, values in self.watch.diagnostics.items():
            if "policy" in name:
                return values
        return {}

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
