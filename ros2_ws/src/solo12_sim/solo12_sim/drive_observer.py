"""What `make drive-check` watches of the running stack, and no more: odom, the bridge state, cmd_vel
and the sim's real-time factor.

A lighter StackClient (which also takes joint_targets, the height map and every diagnostics
message in Python's executor): on a loaded 2-core machine each extra callback is CPU that the
stack's 0.25 s watchdogs miss, and the check's first versions tripped them. So: four
subscriptions, rclpy's C++ EventsExecutor (see solo12_node_kit.executor), and every
message stored with its receive time in the callback, with no sampling loop.

It keeps only what can be a measurement: odom finite and within solo12_description.sensor_bounds,
finite cmd_vel, a real-time factor that parses as a finite number. Anything else is counted
in `ignored` (by topic), so a spoofed or broken message neither moves a figure nor ends the
check with an exception in a callback.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from solo12_description.sensor_bounds import odom_violation
from solo12_node_kit.executor import events_executor
from solo12_node_kit.qos import observer_qos, topic_qos
from std_msgs.msg import String

SPIN_SLICE_S = 0.05
# A real-time factor beyond this is no measurement (the sim runs paced at about 1).
RTF_BOUND = 100.0


class DriveObserver:
    def __init__(self, domain_id: int, name: str = "drive_check") -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = events_executor(self.context)
        self.executor.add_node(self.node)
        self.odom: list[tuple[float, float, float]] = []  # (monotonic s, x m, y m) in odom
        self.cmd_vel: list[tuple[float, float, float, float]] = []  # (s, vx, vy, yaw rate)
        self.rtf: list[tuple[float, float]] = []  # (s, sim real-time factor over the second before)
        self.bridge_state = ""
        self.ignored: dict[str, int] = {}  # topic -> messages not believed
        node = self.node
        node.create_subscription(Odometry, "odom", self._on_odom, topic_qos("odom"))
        # Every cmd_vel counts (the release's zero is timed), so a deeper queue than the topic's.
        node.create_subscription(Twist, "cmd_vel", self._on_cmd_vel, observer_qos("cmd_vel", 50))
        node.create_subscription(
            String, "pd_bridge/state", self._on_bridge_state, topic_qos("pd_bridge/state")
        )
        node.create_subscription(
            DiagnosticArray, "diagnostics", self._on_diagnostics, topic_qos("diagnostics")
        )

    # --- callbacks -------------------------------------------------------------------------------
    def _ignore(self, topic: str) -> None:
        self.ignored[topic] = self.ignored.get(topic, 0) + 1

    def _on_odom(self, msg: Odometry) -> None:
        p, v = msg.pose.pose.position, msg.twist.twist.linear
        values = (p.x, p.y, p.z, v.x, v.y, v.z)
        if not all(math.isfinite(x) for x in values) or odom_violation(values[:3], values[3:]):
            self._ignore("odom")
            return
        self.odom.append((time.monotonic(), p.x, p.y))

    def _on_cmd_vel(self, msg: Twist) -> None:
        cmd = (msg.linear.x, msg.linear.y, msg.angular.z)
        if not all(math.isfinite(x) for x in cmd):
            self._ignore("cmd_vel")
            return
        self.cmd_vel.append((time.monotonic(), *cmd))

    def _on_bridge_state(self, msg: String) -> None:
        self.bridge_state = msg.data

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name == "sim":
                values = {kv.key: kv.value for kv in status.values}
                if "real_time_factor" not in values:
                    continue
                try:
                    rtf = float(values["real_time_factor"])
                except ValueError:
                    rtf = math.nan
                if not 0.0 <= rtf <= RTF_BOUND:
                    self._ignore("diagnostics")
                    continue
                self.rtf.append((time.monotonic(), rtf))

    # --- reading ---------------------------------------------------------------------------------
    def odom_arrays(self, start_s: float = -math.inf, end_s: float = math.inf):
        """(t, x, y) arrays of the odom received in [start_s, end_s]."""
        data = np.asarray(self.odom, dtype=np.float64).reshape(-1, 3)
        keep = (data[:, 0] >= start_s) & (data[:, 0] <= end_s)
        return data[keep, 0], data[keep, 1], data[keep, 2]

    def first_zero_cmd_after(self, since_s: float) -> float:
        """Receive time of the first all-zero Twist at or after since_s; inf if none."""
        return next((t for t, *cmd in self.cmd_vel if t >= since_s and not any(cmd)), math.inf)

    def mean_rtf(self, start_s: float, end_s: float) -> float:
        """Over the diagnostics of (start_s, end_s + 1 s]: each covers the second before it."""
        inside = [rtf for t, rtf in self.rtf if start_s < t <= end_s + 1.0]
        return float(np.mean(inside)) if inside else math.nan

    # --- spinning --------------------------------------------------------------------------------
    def spin_for(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while (left := deadline - time.monotonic()) > 0.0:
            self.executor.spin_once(timeout_sec=min(left, SPIN_SLICE_S))

    def spin_until(self, predicate: Callable[[], bool], timeout_s: float) -> bool:
        """Spin until predicate() or timeout_s; predicate()'s last value."""
        deadline = time.monotonic() + timeout_s
        while not predicate() and (left := deadline - time.monotonic()) > 0.0:
            self.executor.spin_once(timeout_sec=min(left, SPIN_SLICE_S))
        return bool(predicate())

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
