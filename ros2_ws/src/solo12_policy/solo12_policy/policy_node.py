"""policy_node: the 100 Hz locomotion policy between the sensors and the PD bridge.

Subscribes joint_states, imu, odom, height_map, cmd_vel; publishes joint_targets
(JointState, position q* = action_spec.targets_from_action, header.stamp = the
stamp of the joint state used) and diagnostics at 1 Hz. The logic is in
policy_runtime (ROS-free); this file adapts messages and time.

Timing: a dedicated thread paced by absolute deadlines (rate_loop.RateLoop)
runs the policy; the executor thread only stores incoming messages. The grid locks 0.5 ms
behind the joint-state stream, and a tick whose state is older than half the stream's period
waits for the next one at most joint_wait_ms (the loop's input trigger): the state used is
the freshest, and the latency what the step costs. Targets are
published only while every input is fresh (see policy_runtime); otherwise
nothing is published and the bridge's target watchdog damps the robot.

Parameters: policy (bundle dir; empty = the shipped policies/solo12_flat, see
shipped_policy), the input timeouts, cmd_vel_timeout_s, stats_window_ticks, phase_lock,
joint_wait_ms, realtime_priority.
A missing, corrupt or mismatched bundle: one log line with the reason, exit code 1.
"""

from __future__ import annotations

import sys
import time

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.node import Node
from sensor_msgs.msg import Image, Imu, JointState
from solo12_description import constants as C
from solo12_node_kit.executor import run_node
from solo12_node_kit.loop_stats import RollingStats
from solo12_node_kit.params import declare_param
from solo12_node_kit.qos import topic_qos
from solo12_node_kit.rate_loop import RateLoop
from solo12_node_kit.realtime import raise_ros_threads_below
from solo12_terrain_classifier.height_map_msg import HeightMapMessageError, decode_height_map_image

from solo12_policy.bundle import BundleError, load_bundle
from solo12_policy.command_filter import CommandFilter
from solo12_policy.inference import limit_blas_threads
from solo12_policy.policy_runtime import InputRejected, PolicyRuntime, StepResult, Timeouts
from solo12_policy.shipped_policy import default_policy_dir

INPUTS = ("joint_states", "imu", "odom", "height_map", "cmd_vel")
LOG_THROTTLE_S = 1.0
# The loop thread needs the GIL within a fraction of a 10 ms period even while the executor
# thread runs callbacks; CPython's default switch interval is 5 ms.
GIL_SWITCH_INTERVAL_S = 0.0005


class PolicyLoadError(RuntimeError):
    """The policy bundle can't be run; str() is the one-line reason."""


class PolicyNode(Node):
    def __init__(self) -> None:
        super().__init__("policy_node")

        def p(name: str, default, description: str):
            return declare_param(self, name, default, description)

        policy = p("policy", "", "policy bundle dir; empty: the shipped policies/solo12_flat")
        timeouts = Timeouts(
            joint_state_s=p("joint_state_timeout_s", 0.05, "joint_states older: publish nothing"),
            imu_s=p("imu_timeout_s", 0.05, "imu older: publish nothing"),
            odom_s=p("odom_timeout_s", 0.1, "odom older: publish nothing"),
            height_map_s=p("height_map_timeout_s", 0.1, "height_map older: flat-ground fallback"),
        )
        cmd_timeout_s = p("cmd_vel_timeout_s", 0.5, "cmd_vel silence after which the command is 0")
        window = p("stats_window_ticks", 100, "ticks the timing statistics cover (100 = 1 s)")
        self.phase_lock = p(
            "phase_lock", True, "slide the 100 Hz grid into phase with joint_states (latency)"
        )
        joint_wait_ms = p(
            "joint_wait_ms",
            1.0,
            "a tick whose joint state is older than half its period waits this long at most for the next "
            "(latency); 0: ticks strictly on the grid",
        )
        rt_priority = p(
            "realtime_priority", 20, "SCHED_FIFO priority of the policy loop thread; 0: normal scheduling"
        )

        self.policy_dir = policy or str(default_policy_dir())
        try:
            bundle = load_bundle(self.policy_dir)
        except BundleError as exc:
            raise PolicyLoadError(f"cannot run policy bundle {self.policy_dir}: {exc}") from None
        rate_hz = float(bundle.metadata["policy_rate_hz"])
        if not 0.0 <= joint_wait_ms < 1e3 / rate_hz:
            raise PolicyLoadError(
                f"parameter joint_wait_ms={joint_wait_ms:g}: must be in [0, {1e3 / rate_hz:g}) ms "
                "(shorter than one policy period)"
            )
        # One BLAS thread: a second one fights the sim for the 2 cores and costs ms at p99.
        blas_limited = limit_blas_threads(1)
        sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)
        self.runtime = PolicyRuntime(
            bundle,
            bundle.term_names,
            timeouts,
            CommandFilter(timeout_s=cmd_timeout_s),
            action_clip=bundle.action_clip,
        )

        self.inference_ms = RollingStats(window)
        # latency = state age at the tick + the step's computation + the publish call
        self.latency_ms = RollingStats(window)  # joint state received -> targets published
        self.state_age_ms = RollingStats(window)  # joint state received -> tick start
        self.publish_ms = RollingStats(window)  # the publish call alone (DDS serialise + write)
        self.joint_gap_ms = RollingStats(2 * window)  # between joint-state callbacks (sim: 200 Hz)
        self._last_joint_callback_s: float | None = None
        self.rejected = dict.fromkeys(INPUTS, 0)
        self.last_rejection = dict.fromkeys(INPUTS, "")
        self._last_reject_log_s = dict.fromkeys(INPUTS, -float("inf"))
        self.published = 0
        self.withheld = 0
        self.last_withheld_reason = ""
        self.height_map_fallbacks = 0
        self._published_at_last_diag = 0

        self.targets_pub = self.create_publisher(JointState, "joint_targets", topic_qos("joint_targets"))
        self.diag_pub = self.create_publisher(DiagnosticArray, "diagnostics", topic_qos("diagnostics"))
        # Depth 1 for the sensors (docs/interfaces.md): the runtime keeps the newest sample only,
        # so older queued ones would cost callbacks on a loaded machine and add nothing.
        self.create_subscription(JointState, "joint_states", self._on_joint_state, topic_qos("joint_states"))
        self.create_subscription(Imu, "imu", self._on_imu, topic_qos("imu"))
        self.create_subscription(Odometry, "odom", self._on_odom, topic_qos("odom"))
        self.create_subscription(Image, "height_map", self._on_height_map, topic_qos("height_map"))
        self.create_subscription(Twist, "cmd_vel", self._on_cmd_vel, topic_qos("cmd_vel"))
        self.create_timer(1.0, self._publish_diagnostics)
        self.loop = RateLoop(
            1.0 / rate_hz,
            self._tick,
            stats_capacity=window,
            name="policy_loop",
            realtime_priority=rt_priority,
            ready=self.runtime.joint_state_fresh,
            max_wait_s=joint_wait_ms * 1e-3,
        )
        self.loop.start()
        if rt_priority > 0 and not self.loop.realtime:
            self.get_logger().info(
                f"policy loop at normal priority (SCHED_FIFO refused: {self.loop.realtime_error})"
            )
        else:
            refused = raise_ros_threads_below(rt_priority)  # executor and Fast DDS threads
            if refused:
                self.get_logger().info(f"middleware threads at normal priority: {refused}")
        self.get_logger().info(
            f"policy {self.policy_dir}: {len(bundle.term_names)} obs terms, "
            f"{bundle.obs_size} values, {rate_hz:g} Hz, action clip {bundle.action_clip:g}; "
            f"one BLAS thread: {blas_limited}"
        )

    # --- inputs (executor thread) ----------------------------------------------------------------
    def _reject(self, source: str, reason: str) -> None:
        self.rejected[source] += 1
        self.last_rejection[source] = reason
        # Throttled per input, not per call site: rclpy throttles by call site, so a flood of bad
        # joint_states would otherwise hide the first bad cmd_vel for a second.
        now_s = time.monotonic()
        if now_s - self._last_reject_log_s[source] >= LOG_THROTTLE_S:
            self._last_reject_log_s[source] = now_s
            self.get_logger().warn(f"rejected {source}: {reason}")

    def _on_joint_state(self, msg: JointState) -> None:
        now_s = time.monotonic()
        if self._last_joint_callback_s is not None:
            self.joint_gap_ms.add((now_s - self._last_joint_callback_s) * 1e3)
        self._last_joint_callback_s = now_s
        try:
            self.runtime.on_joint_state(msg.name, msg.position, msg.velocity, msg.header.stamp, now_s)
            self.loop.notify()
        except InputRejected as exc:
            self._reject("joint_states", str(exc))

    def _on_imu(self, msg: Imu) -> None:
        o, w = msg.orientation, msg.angular_velocity
        try:
            self.runtime.on_imu((o.x, o.y, o.z, o.w), (w.x, w.y, w.z), time.monotonic())
        except InputRejected as exc:
            self._reject("imu", str(exc))

    def _on_odom(self, msg: Odometry) -> None:
        p, v = msg.pose.pose.position, msg.twist.twist.linear
        try:
            self.runtime.on_odom((p.x, p.y, p.z), (v.x, v.y, v.z), time.monotonic())
        except InputRejected as exc:
            self._reject("odom", str(exc))

    def _on_height_map(self, msg: Image) -> None:
        # The topic's one codec (the classifier decodes with it too): layout, step, byte order.
        try:
            heights = decode_height_map_image(msg)
            self.runtime.on_height_map(heights, time.monotonic())
        except HeightMapMessageError as exc:
            self._reject("height_map", f"height_map: {exc}")
        except InputRejected as exc:
            self._reject("height_map", str(exc))

    def _on_cmd_vel(self, msg: Twist) -> None:
        update = self.runtime.on_cmd_vel(msg.linear.x, msg.linear.y, msg.angular.z, time.monotonic())
        if not update.accepted:
            self._reject("cmd_vel", update.reason)
        elif update.clipped_axes:
            self.get_logger().warn(update.reason, throttle_duration_sec=LOG_THROTTLE_S)

    # --- the 100 Hz tick (loop thread) -----------------------------------------------------------
    def _tick(self, now_s: float) -> float | None:
        """One policy step; returns the phase error for the loop's lock onto the joint states."""
        if not self.context.ok():  # shutting down (SIGINT): the publishers are going away
            return None
        result = self.runtime.step(now_s)
        if result.q_target_rad is None:
            self.withheld += 1
            self.last_withheld_reason = result.reason
            self.get_logger().warn(
                f"no joint_targets published: {result.reason}", throttle_duration_sec=LOG_THROTTLE_S
            )
            return None
        publish_start_s = time.monotonic()
        self._publish_targets(result)
        published_s = time.monotonic()
        self.publish_ms.add((published_s - publish_start_s) * 1e3)
        self.latency_ms.add((published_s - result.joint_received_s) * 1e3)
        self.state_age_ms.add((now_s - result.joint_received_s) * 1e3)
        self.inference_ms.add(result.inference_s * 1e3)
        if result.height_map_stale:
            self.height_map_fallbacks += 1
            self.get_logger().warn(
                f"height_map stale ({_ms(result.height_map_age_s)} ms): flat ground under the base assumed",
                throttle_duration_sec=LOG_THROTTLE_S,
            )
        return result.phase_error_s if self.phase_lock else None

    def _publish_targets(self, result: StepResult) -> None:
        msg = JointState()
        msg.header.stamp = result.joint_stamp
        msg.name = list(C.JOINT_NAMES)
        msg.position = result.q_target_rad.tolist()
        try:
            self.targets_pub.publish(msg)
        except Exception:
            if self.context.ok():
                raise
            return  # the context ended between the check in _tick and here: a clean shutdown
        self.published += 1

    # --- diagnostics (executor thread, 1 Hz) -----------------------------------------------------
    def _publish_diagnostics(self) -> None:
        values = {"policy": self.policy_dir, "published": str(self.published), "withheld": str(self.withheld)}
        values.update(self.inference_ms.summary().as_dict("inference", "ms"))
        values.update(self.latency_ms.summary().as_dict("latency", "ms"))
        values.update(self.state_age_ms.summary().as_dict("state_age", "ms"))
        values.update(self.publish_ms.summary().as_dict("publish", "ms"))
        values.update(self.joint_gap_ms.summary().as_dict("joint_gap", "ms"))
        values.update(self.loop.period_error_ms.summary().as_dict("period_err", "ms"))
        period = self.loop.period_ms.summary()
        values["loop_hz"] = f"{1e3 / period.mean:.2f}" if period.count else "0"
        values["skipped_ticks"] = str(self.loop.skipped_ticks)
        values["joint_waited_ticks"] = str(self.loop.waited_ticks)
        values["joint_wait_timeouts"] = str(self.loop.wait_timeouts)
        values.update(self.loop.wait_ms.summary().as_dict("joint_wait", "ms"))
        values["realtime"] = str(self.loop.realtime).lower()
        height_age_s = self.runtime.height_map_age_s(time.monotonic())
        values["height_map_age_ms"] = _ms(height_age_s)
        values["height_map_fallback_ticks"] = str(self.height_map_fallbacks)
        for source in INPUTS:
            values[f"rejected_{source}"] = str(self.rejected[source])
            if self.last_rejection[source]:
                values[f"last_rejected_{source}"] = self.last_rejection[source]
        status = DiagnosticStatus(name="policy_node: loop", hardware_id="solo12")
        published_since_last = self.published - self._published_at_last_diag
        self._published_at_last_diag = self.published
        if self.loop.error is not None:
            status.level, status.message = DiagnosticStatus.ERROR, f"policy loop stopped: {self.loop.error}"
        elif published_since_last == 0:
            status.level, status.message = (
                DiagnosticStatus.WARN,
                f"not publishing: {self.last_withheld_reason}",
            )
        elif self.runtime.uses_heights and height_age_s > self.runtime.timeouts.height_map_s:
            status.level, status.message = DiagnosticStatus.WARN, "height_map stale: flat-ground fallback"
        else:
            status.level, status.message = DiagnosticStatus.OK, "publishing joint_targets"
        status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self.diag_pub.publish(msg)
        if self.loop.error is not None:
            # A dead loop publishes nothing; end the node so a supervisor sees it (exit code 1).
            self.get_logger().fatal(f"policy loop stopped: {self.loop.error!r}; shutting down")
            rclpy.try_shutdown()

    def destroy_node(self) -> None:
        self.loop.stop()
        super().destroy_node()


def _ms(seconds: float) -> str:
    return f"{seconds * 1e3:.1f}" if np.isfinite(seconds) else "inf"


def main(args: list[str] | None = None) -> None:
    run_node(
        "policy_node",
        PolicyNode,
        (PolicyLoadError,),
        args=args,
        failed=lambda node: node.loop.error is not None,
    )


if __name__ == "__main__":
    main()
