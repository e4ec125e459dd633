"""hardware_node: drives a SOLO12 (ODRI master board, or the PyBullet stand-in) with sim_node's topics.

Start-up, in the main thread: load the robot YAML (parameter `config`), open
the adapter (parameter `adapter`: odri | pybullet), wait for the drivers,
calibrate the encoders. Any failure there prints one line, the reason and the
fix, and exits with code 1 (no robot, no interface, no permission, drivers not
ready, calibration failed). Then a dedicated thread runs HardwareLoop.step()
at 1 kHz and publishes joint_states and imu (and odom when the adapter has a
ground truth: with PyBullet; on the real robot odom comes from an estimator
or motion capture, not from this node); the ROS thread takes joint_commands
and publishes diagnostics at 1 Hz and hardware/state when it changes.
"""

from __future__ import annotations

import sys
import threading
import time

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu, JointState
from solo12_description import constants as C
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from solo12_pd_bridge import joint_command_codec as codec
from solo12_pd_bridge.hardware_config import ConfigError, HardwareConfig, default_config_path, load_config
from solo12_pd_bridge.hardware_loop import AdapterError, HardwareLoop, LoopOutput, LoopState, RobotAdapter

ADAPTERS = ("odri", "pybullet")
SENSOR_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
COMMAND_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
LATCHED_QOS = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)


class StartupError(RuntimeError):
    """Start-up cannot go on; str() is the one line the user sees."""


def make_adapter(name: str, config: HardwareConfig) -> RobotAdapter:
    if name == "odri":
        from solo12_pd_bridge.odri_adapter import OdriAdapter

        return OdriAdapter(config)
    if name == "pybullet":
        from solo12_sim.pybullet_robot_adapter import PyBulletRobotAdapter

        return PyBulletRobotAdapter(config)
    raise StartupError(f"parameter adapter={name!r}: expected one of {ADAPTERS}")


class HardwareNode(Node):
    def __init__(self) -> None:
        super().__init__("hardware_node")
        self.declare_parameter(
            "config", "", _desc("robot YAML; empty: the installed config/solo12_hardware.yaml")
        )
        self.declare_parameter(
            "adapter", "odri", _desc("odri (the real SOLO12) or pybullet (simulated stand-in)")
        )
        self.declare_parameter(
            "loop_rate_hz", 1000.0, _desc("control cycle rate (Hz); the master board runs 1 kHz")
        )
        self.declare_parameter(
            "publish_rate_hz", 500.0, _desc("joint_states / imu / odom rate (Hz), <= loop rate")
        )
        self.adapter: RobotAdapter | None = None
        self.loop: HardwareLoop | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._rejected = 0
        self._last_reject = ""
        self._stats_lock = threading.Lock()
        self._periods_s: list[float] = []
        self._overruns = 0
        self._published_state = ""

    # ---- start-up (main thread, before spinning) -----------------------------------------

    def start(self) -> None:
        """Config, adapter, drivers, calibration; raises StartupError with the one-line reason."""
        path = self.get_parameter("config").value or str(default_config_path())
        try:
            config = load_config(path)
        except ConfigError as error:
            raise StartupError(str(error)) from None
        rate = float(self.get_parameter("loop_rate_hz").value)
        publish = float(self.get_parameter("publish_rate_hz").value)
        if not (0.0 < publish <= rate <= 2000.0):
            raise StartupError(f"need 0 < publish_rate_hz ({publish:g}) <= loop_rate_hz ({rate:g}) <= 2000")
        self._cycle_s = 1.0 / rate
        self._publish_every = max(1, round(rate / publish))
        name = self.get_parameter("adapter").value
        self.adapter = make_adapter(name, config)
        try:
            self.adapter.initialise()
        except AdapterError as error:
            raise StartupError(str(error)) from None
        if not self.adapter.wait_until_ready(config.ready_timeout_s):
            raise StartupError(
                f"drivers not ready: {self.adapter.error_reason()}; check power and the e-stop"
            )
        self.get_logger().info("drivers ready; calibrating encoders (the joints move)")
        if not self.adapter.calibrate():
            raise StartupError(f"calibration failed: {self.adapter.error_reason()}")
        self.loop = HardwareLoop(self.adapter, config, require_measured_offsets=not self.adapter.is_simulated)
        self.loop.mark_calibrated()
        if not self.loop.torque_enabled:
            self.get_logger().warning(f"torque stays off: {self.loop.torque_off_reason}")

        self._joint_pub = self.create_publisher(JointState, "joint_states", SENSOR_QOS)
        self._imu_pub = self.create_publisher(Imu, "imu", SENSOR_QOS)
        self._odom_pub = None
        if self.adapter.ground_truth() is not None:
            from nav_msgs.msg import Odometry

            self._odom_msg_type = Odometry
            self._odom_pub = self.create_publisher(Odometry, "odom", SENSOR_QOS)
        self._state_pub = self.create_publisher(String, "hardware/state", LATCHED_QOS)
        self._diag_pub = self.create_publisher(DiagnosticArray, "diagnostics", 10)
        self.create_subscription(JointTrajectory, "joint_commands", self._on_command, COMMAND_QOS)
        self.create_timer(1.0, self._publish_diagnostics)
        self._publish_state()
        self._thread = threading.Thread(target=self._run, name="hardware_loop", daemon=True)
        self._thread.start()
        self.get_logger().info(
            f"running: adapter={name}, config={path}, {rate:g} Hz loop, "
            f"odom={'ground truth' if self._odom_pub else 'none (estimator or mocap publishes it)'}"
        )

    # ---- the 1 kHz thread --------------------------------------------------------------

    def _run(self) -> None:
        deadline = time.monotonic()
        last = deadline
        cycle = 0
        while not self._stop.is_set():
            now = time.monotonic()
            output = self.loop.step(now)
            if cycle % self._publish_every == 0 and self.context.ok():
                try:
                    self._publish_sensors(output)
                except Exception:
                    if self.context.ok():  # a real failure, not Ctrl-C tearing the context down
                        raise
            cycle += 1
            with self._stats_lock:
                self._periods_s.append(now - last)
            last = now
            deadline += self._cycle_s
            remaining = deadline - time.monotonic()
            if remaining > 0.0:
                time.sleep(remaining)
            elif remaining < -10 * self._cycle_s:  # far behind (machine busy): restart the schedule
                with self._stats_lock:
                    self._overruns += 1
                deadline = time.monotonic()
        # Leaving: damping for a moment so the legs settle instead of dropping, then zero command.
        self.loop.trigger_safety("hardware_node stopping")
        for _ in range(100):
            self.loop.step(time.monotonic())
            time.sleep(self._cycle_s)

    def _publish_sensors(self, output: LoopOutput) -> None:
        stamp = self.get_clock().now().to_msg()
        joints = JointState()
        joints.header.stamp = stamp
        joints.name = list(C.JOINT_NAMES)
        joints.position = output.joint_positions_rad.tolist()
        joints.velocity = output.joint_velocities_rad_s.tolist()
        joints.effort = output.joint_torques_nm.tolist()
        self._joint_pub.publish(joints)
        imu = Imu()
        imu.header.stamp = stamp
        imu.header.frame_id = "base_link"
        q = output.imu_quat_xyzw
        imu.orientation.x, imu.orientation.y, imu.orientation.z, imu.orientation.w = (float(v) for v in q)
        g = output.imu_gyro_rad_s
        imu.angular_velocity.x, imu.angular_velocity.y, imu.angular_velocity.z = (float(v) for v in g)
        a = output.imu_accel_m_s2
        imu.linear_acceleration.x, imu.linear_acceleration.y, imu.linear_acceleration.z = (
            float(v) for v in a
        )
        self._imu_pub.publish(imu)
        if self._odom_pub is not None:
            self._publish_odom(stamp)

    def _publish_odom(self, stamp) -> None:
        truth = self.adapter.ground_truth()
        odom = self._odom_msg_type()
        odom.header.stamp = stamp
        odom.header.frame_id = "odom"
        odom.child_frame_id = "base_link"
        pose, twist = odom.pose.pose, odom.twist.twist
        pose.position.x, pose.position.y, pose.position.z = (float(v) for v in truth.position_m)
        o = pose.orientation
        o.x, o.y, o.z, o.w = (float(v) for v in truth.quat_xyzw)
        twist.linear.x, twist.linear.y, twist.linear.z = (float(v) for v in truth.linear_velocity_base_m_s)
        twist.angular.x, twist.angular.y, twist.angular.z = (
            float(v) for v in truth.angular_velocity_base_rad_s
        )
        self._odom_pub.publish(odom)

    # ---- ROS thread --------------------------------------------------------------------

    def _on_command(self, msg: JointTrajectory) -> None:
        try:
            command = codec.decode(msg)
        except codec.CommandError as error:
            self._rejected += 1
            self._last_reject = str(error)
            self.get_logger().warning(f"joint_commands rejected: {error}", throttle_duration_sec=1.0)
            return
        if not self.loop.set_command(command, time.monotonic()):
            why = self.loop.safety_reason or self.loop.torque_off_reason
            self.get_logger().warning(f"joint_commands ignored: {why}", throttle_duration_sec=1.0)

    def _publish_state(self) -> None:
        state = self.loop.state.value
        if state != self._published_state:
            self._published_state = state
            self._state_pub.publish(String(data=state))
            if state == LoopState.SAFETY.value:
                self.get_logger().error(f"safety mode (damping, latched): {self.loop.safety_reason}")

    def _publish_diagnostics(self) -> None:
        self._publish_state()
        with self._stats_lock:
            periods = np.array(self._periods_s[1:] or [0.0])
            self._periods_s = self._periods_s[-1:]
            overruns = self._overruns
        loop = self.loop
        error_ms = np.abs(periods - self._cycle_s) * 1e3
        status = DiagnosticStatus(name="hardware_node: loop", hardware_id="solo12")
        status.level = {
            LoopState.SAFETY: DiagnosticStatus.ERROR,
            LoopState.TORQUE_OFF: DiagnosticStatus.WARN,
        }.get(loop.state, DiagnosticStatus.OK)
        status.message = loop.safety_reason or loop.torque_off_reason or loop.state.value
        values = {
            "state": loop.state.value,
            "safety_reason": loop.safety_reason,
            "torque_off_reason": loop.torque_off_reason,
            "loop_hz": f"{len(periods) / max(periods.sum(), 1e-9):.1f}",
            "period_err_p99_ms": f"{np.percentile(error_ms, 99):.3f}",
            "period_err_max_ms": f"{error_ms.max():.3f}",
            "schedule_resets": str(overruns),
            "commands_received": str(loop.commands_received),
            "commands_ignored": str(loop.commands_ignored),
            "commands_rejected": str(self._rejected),
            "last_rejection": self._last_reject,
        }
        status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(msg)

    def shutdown(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        if self.adapter is not None:
            try:
                self.adapter.close()
            except Exception as error:  # closing must not hide why we stopped
                self.get_logger().warning(f"closing the adapter: {error}")


def _desc(text: str):
    from rcl_interfaces.msg import ParameterDescriptor

    return ParameterDescriptor(description=text)


def main(args=None) -> None:
    rclpy.init(args=args)
    node = HardwareNode()
    failure = ""
    try:
        node.start()
        rclpy.spin(node)
    except StartupError as error:
        failure = str(error)
    except Exception as error:  # e.g. from the driver library: still one line, never a traceback
        failure = f"unexpected {type(error).__name__} during start-up: {str(error).strip().splitlines()[0]}"
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    if failure:
        print(f"hardware_node: {failure}", file=sys.stderr, flush=True)
        sys.exit(1)


if __name__ == "__main__":
    main()
