"""pd_bridge_node: policy joint_targets -> joint_commands, through the safety state machine.

Thin adapter around safety.SafetyStateMachine (ROS-free, see there for the states, request
rules and faults). Subscribes joint_targets (reliable), joint_states and imu (best effort);
serves pd_bridge/{stand_up, walk, damp, passive} (std_srvs/Trigger); publishes joint_commands
(JointTrajectory through joint_command_codec) from a rate_hz timer and at once on each new
target while walking, pd_bridge/state (transient local, on change) and diagnostics at 1 Hz.
Every rejected message is logged with its reason (throttled per reason), every transition too.

Shutdown (SIGINT/SIGTERM, through solo12_node_kit's run_node on_stop): whatever the state, the
bridge goes to damping (reason `shutdown`), publishes that state and then damping
commands at rate_hz for shutdown_damping_s (0.1 s: 10 commands) before it exits, so the last
command the actuator receives from it is damping (kp 0, kd safety_kd) and the actuator's
command watchdog then latches damping once they stop. A SIGKILL leaves only that watchdog.
"""

from __future__ import annotations

import math
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from sensor_msgs.msg import Imu, JointState
from solo12_node_kit.executor import run_node
from solo12_node_kit.params import declare_param
from solo12_node_kit.qos import topic_qos
from solo12_node_kit.realtime import raise_other_threads_fifo, set_thread_fifo
from std_msgs.msg import String
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from solo12_pd_bridge.joint_command_codec import JointCommand, encode
from solo12_pd_bridge.safety import REQUESTS, SafetyConfig, SafetyStateMachine, State, Transition

REJECTION_LOG_PERIOD_S = 1.0  # the same reason from the same input is logged at most this often
COUNTED = ("joint_states", "imu", "joint_targets", "joint_commands")
# SafetyConfig fields exposed as parameters (defaults from SafetyConfig), with their descriptions.
SAFETY_PARAMETERS = {
    "target_timeout_s": "joint_targets older than this while walking -> damping (s)",
    "joint_state_timeout_s": "joint_states older than this in an active state -> damping (s)",
    "imu_timeout_s": "imu older than this in an active state -> damping (s)",
    "tilt_limit_rad": "|roll| or |pitch| beyond this -> damping (rad)",
    "standup_duration_s": "interpolation time from the measured pose to the nominal pose (s)",
    "target_rate_limit_rad_s": "targets moving faster than this: rejected, damping while walking (rad/s)",
    "target_rate_window_s": "the target rate is taken over at least this time (s)",
    "target_saturation_timeout_s": "a target beyond its joint limit this long while walking -> damping (s)",
}


# Below the policy loop (20) and its executor (19): the bridge's 100 Hz step is short.
BRIDGE_RT_PRIORITY = 15


class PdBridgeNode(Node):
    def __init__(self) -> None:
        super().__init__("pd_bridge")
        defaults = SafetyConfig()
        rate_hz = self._param("rate_hz", 100.0, "joint_commands publish rate of the timer (Hz)")
        if not rate_hz > 0.0:
            raise ValueError(f"rate_hz must be > 0, got {rate_hz}")
        config = SafetyConfig(
            step_period_s=1.0 / rate_hz,
            **{
                field: self._param(field, getattr(defaults, field), description)
                for field, description in SAFETY_PARAMETERS.items()
            },
        )
        self._shutdown_damping_s = self._param(
            "shutdown_damping_s", 0.1, "on SIGINT/SIGTERM: damping commands this long before exiting (s)"
        )
        if not (math.isfinite(self._shutdown_damping_s) and 0.0 <= self._shutdown_damping_s <= 2.0):
            raise ValueError(f"shutdown_damping_s must be in [0, 2] s, got {self._shutdown_damping_s}")
        self._rate_hz = rate_hz
        self._auto_stand_up = self._param("auto_stand_up", False, "stand up once joint states and imu arrive")
        self._auto_walk = self._param("auto_walk", False, "walk whenever standing and fresh targets arrive")
        self._safety = SafetyStateMachine(config, on_transition=self._on_transition)
        self._last_log_s: dict[tuple[str, str], float] = {}
        self._counts = dict.fromkeys(COUNTED, 0)
        self._counts_since_s = time.monotonic()

        self._command_pub = self.create_publisher(
            JointTrajectory, "joint_commands", topic_qos("joint_commands")
        )
        self._state_pub = self.create_publisher(String, "pd_bridge/state", topic_qos("pd_bridge/state"))
        self._diag_pub = self.create_publisher(DiagnosticArray, "diagnostics", topic_qos("diagnostics"))
        self.create_subscription(JointState, "joint_states", self._on_joint_state, topic_qos("joint_states"))
        self.create_subscription(Imu, "imu", self._on_imu, topic_qos("imu"))
        self.create_subscription(JointState, "joint_targets", self._on_targets, topic_qos("joint_targets"))
        for request in REQUESTS:
            self.create_service(Trigger, f"pd_bridge/{request}", self._service(request))
        self.create_timer(1.0 / rate_hz, self._on_timer)
        self.create_timer(1.0, self._publish_diagnostics)
        self._publish_state()
        scheduling = self._take_realtime_priority(
            self._param(
                "realtime_priority",
                BRIDGE_RT_PRIORITY,
                "SCHED_FIFO priority of the executor thread (its Fast DDS threads one below); 0: normal",
            )
        )
        self.get_logger().info(
            f"pd_bridge up: {rate_hz:.0f} Hz, {scheduling}, targets {config.target_timeout_s * 1e3:.0f} ms, "
            "joint states "
            f"{config.joint_state_timeout_s * 1e3:.0f} ms, imu {config.imu_timeout_s * 1e3:.0f} ms, "
            f"tilt {config.tilt_limit_rad:.2f} rad, auto_stand_up={self._auto_stand_up}, "
            f"auto_walk={self._auto_walk}"
        )

    def _param(self, name: str, default, description: str):
        return declare_param(self, name, default, description)

    @staticmethod
    def _take_realtime_priority(priority: int) -> str:
        """The watchdogs run in the executor (this thread, which spins it): at normal priority on a
        loaded machine it waits behind ordinary load, and its inputs look stale for as long
        (`make stress`: 65-82 ms while onlookers started). Returns what it got, for the log."""
        if priority <= 0:
            return "normal scheduling"
        refused = set_thread_fifo(priority)
        if refused:
            return f"normal scheduling (SCHED_FIFO refused: {refused})"
        if priority > 1:
            raise_other_threads_fifo(priority - 1)
        return f"SCHED_FIFO {priority}"

    # ----- inputs

    def _on_joint_state(self, msg: JointState) -> None:
        self._counts["joint_states"] += 1
        reason = self._safety.on_joint_state(time.monotonic(), msg.name, msg.position, msg.velocity)
        self._log_rejection("joint_states", reason)

    def _on_imu(self, msg: Imu) -> None:
        self._counts["imu"] += 1
        q, w = msg.orientation, msg.angular_velocity
        reason = self._safety.on_imu(time.monotonic(), (q.x, q.y, q.z, q.w), (w.x, w.y, w.z))
        self._log_rejection("imu", reason)

    def _on_targets(self, msg: JointState) -> None:
        self._counts["joint_targets"] += 1
        was_walking = self._safety.state is State.WALKING
        reason = self._safety.on_targets(time.monotonic(), msg.name, msg.position)
        self._log_rejection("joint_targets", reason)
        # No timer delay on fresh targets, nor on the damping an implausible one latched.
        if was_walking and (reason is None or self._safety.state is not State.WALKING):
            self._publish_command(self._safety.step(time.monotonic()))

    def _log_rejection(self, source: str, reason: str | None) -> None:
        if reason is None:
            return
        now_s = time.monotonic()
        key = (source, reason)
        if now_s - self._last_log_s.get(key, -float("inf")) >= REJECTION_LOG_PERIOD_S:
            self._last_log_s[key] = now_s
            count = self._safety.rejected_counts[source]
            self.get_logger().warning(f"rejected {source} ({count} so far): {reason}")

    # ----- requests and transitions

    def _service(self, request: str):
        def handle(_req: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
            response.success, response.message = self._safety.request(request, time.monotonic())
            # Two call sites: an rclpy logger call site keeps one severity.
            if response.success:
                self.get_logger().info(f"request {request}: {response.message}")
            else:
                self.get_logger().warning(f"request {request}: {response.message}")
            return response

        return handle

    def _on_transition(self, transition: Transition) -> None:
        text = f"{transition.source.value} -> {transition.target.value}: {transition.reason}"
        if transition.target is State.DAMPING and transition.reason != "damp requested":
            self.get_logger().error(text)
        else:
            self.get_logger().info(text)
        self._publish_state()

    def _publish_state(self) -> None:
        self._state_pub.publish(String(data=self._safety.state.value))

    # ----- outputs

    def _on_timer(self) -> None:
        now_s = time.monotonic()
        state = self._safety.state
        if self._auto_stand_up and state is State.PASSIVE:
            accepted, _ = self._safety.request("stand_up", now_s)
            self._auto_stand_up = not accepted  # once: after a fault the operator decides
        elif self._auto_walk and state is State.STANDING:
            self._safety.request("walk", now_s)  # refused quietly until targets are fresh
        self._publish_command(self._safety.step(now_s))

    def _publish_command(self, command: JointCommand) -> None:
        self._command_pub.publish(encode(command, stamp=self.get_clock().now().to_msg()))
        self._counts["joint_commands"] += 1

    def damp_before_exit(self) -> int:
        """The shutdown's damping (module docstring); returns the damping commands published."""
        now_s = time.monotonic()
        self._safety.shutdown(now_s)
        period_s = 1.0 / self._rate_hz
        count = max(1, math.ceil(self._shutdown_damping_s * self._rate_hz - 1e-9))
        for i in range(count):
            self._publish_command(self._safety.step(time.monotonic()))
            if i + 1 < count:
                time.sleep(period_s)
        self.get_logger().info(
            f"shutdown: {count} damping commands in {1e3 * (time.monotonic() - now_s):.0f} ms, exiting"
        )
        return count

    def _publish_diagnostics(self) -> None:
        now_s = time.monotonic()
        elapsed_s = max(1e-9, now_s - self._counts_since_s)
        rates = {f"{name}_hz": f"{count / elapsed_s:.1f}" for name, count in self._counts.items()}
        self._counts = dict.fromkeys(COUNTED, 0)
        self._counts_since_s = now_s
        state = self._safety.state
        status = DiagnosticStatus(name="pd_bridge", hardware_id="solo12")
        status.level = DiagnosticStatus.WARN if state is State.DAMPING else DiagnosticStatus.OK
        status.message = state.value
        values = {"state": state.value, "last_fault": self._safety.last_fault or "", **rates}
        for source, age_s in self._safety.take_input_age_max_s().items():
            values[f"{source}_age_max_ms"] = f"{1e3 * age_s:.1f}"  # the watchdogs' margin
        for source, count in self._safety.rejected_counts.items():
            values[f"{source}_rejected"] = str(count)
            values[f"{source}_last_rejection"] = self._safety.last_rejection.get(source, "")
        status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(array)


def main(args: list[str] | None = None) -> None:
    run_node(
        "pd_bridge",
        PdBridgeNode,
        (ValueError,),
        args=args,
        startup_exit_code=2,
        on_stop=lambda node: node.damp_before_exit(),
    )


if __name__ == "__main__":
    main()
