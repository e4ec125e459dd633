"""hardware_node: drives a SOLO12 (ODRI master board, or the PyBullet stand-in) with sim_node's topics.

Start-up, in the main thread: load the robot YAML (parameter `config`), open
the adapter (parameter `adapter`: odri | pybullet), wait for the drivers,
calibrate the encoders. Any failure there prints one line, the reason and the
fix, and exits with code 1 (no robot, no interface, no permission, drivers not
ready, calibration failed). Then a dedicated thread (solo12_node_kit.rate_loop,
the policy loop's RateLoop) runs HardwareLoop.step() at 1 kHz (sleeping until
each cycle's deadline; more than 10 cycles behind, it restarts the schedule
rather than bursting) and publishes joint_states and imu
(and odom when the adapter has a ground truth: with PyBullet; on the real robot
odom comes from an estimator or motion capture, not from this node); the ROS
thread (solo12_node_kit.executor, like every node) takes joint_commands
and publishes diagnostics at 1 Hz and hardware/state within 20 ms of a change. If the
loop thread fails, the robot is put in safety mode and the node exits with 1.
joint_commands go through command_acceptance, the module sim_node uses too: a
malformed one, or one outside the robot's bounds, is refused and counted by
kind (diagnostics `commands_rejected_*`), never sent to the drivers. So is one received
while the graph lists any publisher on joint_commands other than the one node
`command_publisher` (pd_bridge; '' accepts any): solo12_pd_bridge.command_source says what
that does and does not protect against.

With adapter=pybullet the simulated drivers follow the wall clock, not the
loop's cycle count (pybullet_robot_adapter), as real drivers do; diagnostics
then carry the simulation's real-time factor and the time it dropped.
"""

from __future__ import annotations

import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from sensor_msgs.msg import Imu, JointState
from solo12_description import constants as C
from solo12_node_kit.executor import run_node
from solo12_node_kit.message_intake import MessageIntake
from solo12_node_kit.params import ParameterError, declare_param
from solo12_node_kit.qos import topic_qos
from solo12_node_kit.rate_loop import RateLoop
from solo12_node_kit.realtime import raise_ros_threads_below
from solo12_pd_bridge.command_source import COMMAND_QUEUE_DEPTH, CommandSource, resolve_node_name
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from solo12_hardware.hardware_config import ConfigError, HardwareConfig, default_config_path, load_config
from solo12_hardware.hardware_loop import AdapterError, HardwareLoop, LoopOutput, LoopState, RobotAdapter

ADAPTERS = ("odri", "pybullet")
SCHEDULE_RESET_CYCLES = 10  # this many cycles behind: restart the schedule instead of bursting
STOP_DAMPING_CYCLES = 100  # on the way out: damping this long before the zero command
STATE_CHECK_S = 0.02  # how often the ROS thread looks for a change of the loop's state
# SCHED_FIFO of the loop thread: above policy_node's 100 Hz loop (20), as the faster loop.
DEFAULT_REALTIME_PRIORITY = 30


class StartupError(RuntimeError):
    """Start-up cannot go on; str() is the one line the user sees."""


def make_adapter(name: str, config: HardwareConfig) -> RobotAdapter:
    if name == "odri":
        from solo12_hardware.odri_adapter import OdriAdapter

        return OdriAdapter(config)
    if name == "pybullet":
        from solo12_hardware.pybullet_robot_adapter import PyBulletRobotAdapter

        # The simulated drivers keep wall time whatever this loop's rate does, as real ones do.
        return PyBulletRobotAdapter(config, lock_to_wall_clock=True)
    raise StartupError(f"parameter adapter={name!r}: expected one of {ADAPTERS}")


class HardwareNode(Node):
    def __init__(self) -> None:
        super().__init__("hardware_node")
        self._config_path = declare_param(
            self, "config", "", "robot YAML; empty: the installed config/solo12_hardware.yaml"
        )
        self._adapter_name = declare_param(
            self, "adapter", "odri", "odri (the real SOLO12) or pybullet (simulated stand-in)"
        )
        self._rate_hz = declare_param(
            self, "loop_rate_hz", 1000.0, "control cycle rate (Hz); the master board runs 1 kHz"
        )
        self._publish_hz = declare_param(
            self, "publish_rate_hz", 500.0, "joint_states / imu rate (Hz), <= loop_rate_hz"
        )
        self._odom_hz = declare_param(
            self, "odom_rate_hz", 100.0, "ground-truth odom rate (Hz, pybullet only), <= publish_rate_hz"
        )
        self._rt_priority = declare_param(
            self,
            "realtime_priority",
            DEFAULT_REALTIME_PRIORITY,
            "SCHED_FIFO priority of the 1 kHz loop thread (the ROS thread one below); 0: normal scheduling",
        )
        publisher = declare_param(
            self,
            "command_publisher",
            "pd_bridge",
            "the only node whose joint_commands are executed (relative: in this node's namespace); "
            "'' accepts any publisher",
        )
        self._source = CommandSource(resolve_node_name(publisher, self.get_namespace()))
        self.adapter: RobotAdapter | None = None
        self.loop: HardwareLoop | None = None
        self._cycles: RateLoop | None = None  # the thread that steps self.loop
        self._commands: MessageIntake | None = None  # joint_commands, taken by the loop thread
        self._cycle = 0
        self._stopping = False  # shutdown() asked the loop thread to end
        self._published_state = ""
        self._loop_error = ""  # why the loop thread stopped, if it failed
        self._last_physics: tuple[float, float] | None = None  # (wall s, sim s) at the last diagnostics

    # ---- start-up (main thread, before spinning) -----------------------------------------

    def start(self) -> None:
        """Config, adapter, drivers, calibration; raises StartupError with the one-line reason."""
        path = self._config_path or str(default_config_path())
        try:
            config = load_config(path)
        except ConfigError as error:
            raise StartupError(str(error)) from None
        rate, publish, odom = self._rate_hz, self._publish_hz, self._odom_hz
        if not (0.0 < odom <= publish <= rate <= 2000.0):
            raise StartupError(
                f"need 0 < odom_rate_hz ({odom:g}) <= publish_rate_hz ({publish:g}) "
                f"<= loop_rate_hz ({rate:g}) <= 2000"
            )
        self._cycle_s = 1.0 / rate
        self._publish_every = max(1, round(rate / publish))
        # Odom goes out with a sensor publication: a whole multiple of its period.
        self._odom_every = self._publish_every * max(1, round(publish / odom))
        name = self._adapter_name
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

        self._joint_pub = self.create_publisher(JointState, "joint_states", topic_qos("joint_states"))
        self._imu_pub = self.create_publisher(Imu, "imu", topic_qos("imu"))
        # Reused messages: filling fields is cheaper than building hundreds of messages a second.
        self._joint_msg = JointState(name=list(C.JOINT_NAMES))
        self._imu_msg = Imu()
        self._imu_msg.header.frame_id = "base_link"
        self._odom_pub = None
        if self.adapter.ground_truth() is not None:
            from nav_msgs.msg import Odometry

            self._odom_msg = Odometry()
            self._odom_msg.header.frame_id = "odom"
            self._odom_msg.child_frame_id = "base_link"
            self._odom_pub = self.create_publisher(Odometry, "odom", topic_qos("odom"))
        self._state_pub = self.create_publisher(String, "hardware/state", topic_qos("hardware/state"))
        self._diag_pub = self.create_publisher(DiagnosticArray, "diagnostics", topic_qos("diagnostics"))
        # Taken by the loop thread each cycle, with the sample's sequence number (the source
        # check's), rather than delivered by the executor (solo12_node_kit.message_intake).
        self._commands = MessageIntake.for_node(
            self, "commands", JointTrajectory, "joint_commands", COMMAND_QUEUE_DEPTH
        )
        self.create_timer(1.0, self._publish_diagnostics)
        # hardware/state within STATE_CHECK_S of a change (a latch to safety above all), from the
        # ROS thread: the loop thread only sets the state.
        self.create_timer(STATE_CHECK_S, self._publish_state)
        self._publish_state()
        self._cycles = RateLoop(
            self._cycle_s,
            self._run_cycle,
            stats_capacity=max(1, round(rate)),  # about the second the 1 Hz diagnostics cover
            name="hardware_loop",
            realtime_priority=self._rt_priority,
            max_lag_periods=SCHEDULE_RESET_CYCLES,
            on_stop=self._on_loop_stopped,
        )
        self._cycles.start()  # returns once the thread has set its scheduling
        self._report_scheduling()
        odom_source = (
            f"ground truth {rate / self._odom_every:g} Hz" if self._odom_pub else "none (estimator or mocap)"
        )
        self.get_logger().info(
            f"running: adapter={name}, config={path}, {rate:g} Hz loop, "
            f"joint_states/imu {rate / self._publish_every:g} Hz, odom={odom_source}"
        )

    # ---- the 1 kHz thread --------------------------------------------------------------

    def _report_scheduling(self) -> None:
        """Say whether the loop got SCHED_FIFO; if so the ROS thread takes one below it."""
        if self._rt_priority <= 0:
            return
        if not self._cycles.realtime:
            self.get_logger().warning(
                f"hardware loop at normal priority (SCHED_FIFO {self._rt_priority} refused: "
                f"{self._cycles.realtime_error}); on the robot grant it: root, CAP_SYS_NICE or an "
                "rtprio limit"
            )
        else:
            # The executor and Fast DDS threads below the loop: the bridge's commands must not wait
            # behind ordinary load, or the command watchdog sees stale ones.
            refused = raise_ros_threads_below(self._rt_priority)
            if refused:
                self.get_logger().info(f"middleware threads at normal priority: {refused}")

    def _run_cycle(self, now_s: float) -> None:
        """One control cycle (the loop thread): take a command, step the hardware, publish the
        sensors every few."""
        if self._commands is not None:
            samples = self._commands.take_waiting(COMMAND_QUEUE_DEPTH)
            if samples:  # one graph query per batch (~70 us): the publishers as they are now
                publishers = self.get_publishers_info_by_topic("joint_commands")
                for msg, sequence_number in samples:
                    self._on_command(msg, sequence_number, publishers)
        output = self.loop.step(now_s)
        cycle, self._cycle = self._cycle, self._cycle + 1
        if cycle % self._publish_every == 0 and self.context.ok():
            try:
                self._publish_sensors(output, odom=cycle % self._odom_every == 0)
            except Exception:
                if self.context.ok():  # a real failure, not Ctrl-C tearing the context down
                    raise

    def _on_loop_stopped(self, error: BaseException | None) -> None:
        """After the last cycle, in the loop thread: damp; a failed cycle also ends the node."""
        if error is not None and self.context.ok() and not self._stopping:
            self._loop_error = f"{type(error).__name__}: {error}"
            self.get_logger().fatal(f"hardware loop stopped: {self._loop_error}")
        self._stop_gently()
        if self._loop_error:
            rclpy.try_shutdown(context=self.context)

    def _stop_gently(self) -> None:
        """Damping for a moment so the legs settle instead of dropping (the drivers then time out)."""
        try:
            self.loop.trigger_safety(self._loop_error or "hardware_node stopping")
            for _ in range(STOP_DAMPING_CYCLES):
                self.loop.step(time.monotonic())
                time.sleep(self._cycle_s)
        except Exception as error:  # noqa: BLE001 - the adapter itself failed: its drivers time out
            self.get_logger().error(f"could not damp on the way out: {error}")

    def _publish_sensors(self, output: LoopOutput, odom: bool) -> None:
        stamp = self.get_clock().now().to_msg()
        joints = self._joint_msg
        joints.header.stamp = stamp
        joints.position = output.joint_positions_rad.tolist()
        joints.velocity = output.joint_velocities_rad_s.tolist()
        joints.effort = output.joint_torques_nm.tolist()
        self._joint_pub.publish(joints)
        imu = self._imu_msg
        imu.header.stamp = stamp
        q = output.imu_quat_xyzw
        imu.orientation.x, imu.orientation.y, imu.orientation.z, imu.orientation.w = (float(v) for v in q)
        g = output.imu_gyro_rad_s
        imu.angular_velocity.x, imu.angular_velocity.y, imu.angular_velocity.z = (float(v) for v in g)
        a = output.imu_accel_m_s2
        imu.linear_acceleration.x, imu.linear_acceleration.y, imu.linear_acceleration.z = (
            float(v) for v in a
        )
        self._imu_pub.publish(imu)
        if odom and self._odom_pub is not None:
            self._publish_odom(stamp)

    def _publish_odom(self, stamp) -> None:
        truth = self.adapter.ground_truth()
        odom = self._odom_msg
        odom.header.stamp = stamp
        pose, twist = odom.pose.pose, odom.twist.twist
        pose.position.x, pose.position.y, pose.position.z = (float(v) for v in truth.position_m)
        o = pose.orientation
        o.x, o.y, o.z, o.w = (float(v) for v in truth.quat_xyzw)
        twist.linear.x, twist.linear.y, twist.linear.z = (float(v) for v in truth.linear_velocity_base_m_s)
        twist.angular.x, twist.angular.y, twist.angular.z = (
            float(v) for v in truth.angular_velocity_base_rad_s
        )
        self._odom_pub.publish(odom)

    # ---- commands (loop thread), then the ROS thread -----------------------------------

    def _on_command(self, msg: JointTrajectory, sequence_number: int, publishers: list) -> None:
        """A joint_commands sample (the loop thread, before the cycle's step)."""
        acceptance = self.loop.acceptance
        refusal = self._source.check(publishers, sequence_number)
        command = acceptance.accept(msg, refusal)  # from the bridge, decoded, in bounds; or None (counted)
        if command is None:
            self.get_logger().warning(
                f"joint_commands rejected ({acceptance.rejected} so far): {acceptance.last_rejection}",
                throttle_duration_sec=1.0,
            )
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
        loop = self.loop
        period = self._cycles.period_ms.summary()
        period_error = self._cycles.period_error_ms.summary()
        status = DiagnosticStatus(name="hardware_node: loop", hardware_id="solo12")
        status.level = {
            LoopState.SAFETY: DiagnosticStatus.ERROR,
            LoopState.TORQUE_OFF: DiagnosticStatus.WARN,
        }.get(loop.state, DiagnosticStatus.OK)
        status.message = loop.safety_reason or loop.torque_off_reason or loop.state.value
        values = {
            "state": loop.state.value,
            "safety_reason": loop.safety_reason,
            "command_publisher": self._source.expected_node,
            "torque_off_reason": loop.torque_off_reason,
            "loop_hz": f"{1e3 / period.mean:.1f}" if period.count else "0.0",
            "period_err_p99_ms": f"{period_error.p99:.3f}",
            "period_err_max_ms": f"{period_error.max:.3f}",
            "schedule_resets": str(self._cycles.schedule_resets),
            "loop_stalls": str(loop.loop_stalls),
            "passive_timeouts": str(loop.passive_timeouts),
            "realtime": str(self._cycles.realtime),
            "commands_received": str(loop.commands_received),
            "commands_ignored": str(loop.commands_ignored),
            **loop.acceptance.diagnostic_values(),
            "command_age_max_ms": f"{1e3 * loop.watchdog.take_max_age_s():.1f}",
            **self._physics_values(),
        }
        status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(msg)

    def _physics_values(self) -> dict[str, str]:
        """A simulated adapter's clock: real-time factor since the last diagnostics, dropped time."""
        stats_of = getattr(self.adapter, "physics_stats", None)  # only simulated adapters have one
        if stats_of is None:
            return {}
        stats = stats_of()
        now_s = time.monotonic()
        rtf = float("nan")
        if self._last_physics is not None:
            since_wall_s, since_sim_s = self._last_physics
            rtf = (stats.sim_time_s - since_sim_s) / max(now_s - since_wall_s, 1e-9)
        self._last_physics = (now_s, stats.sim_time_s)
        return {
            "sim_real_time_factor": f"{rtf:.3f}",
            "sim_time_s": f"{stats.sim_time_s:.3f}",
            "sim_dropped_s": f"{stats.dropped_s:.3f}",
            "sim_lag_events": str(stats.lag_events),
            "sim_lag_ms": f"{1e3 * stats.lag_s:.1f}",
        }

    @property
    def loop_error(self) -> str:
        return self._loop_error

    def shutdown(self) -> None:
        """Stop the loop thread (it damps on its way out), then close the adapter. Idempotent."""
        self._stopping = True
        if self._cycles is not None:
            self._cycles.stop(timeout_s=2.0)
            self._cycles = None
        if self._commands is not None:
            self._commands.destroy()
            self._commands = None
        if self.adapter is not None:
            try:
                self.adapter.close()
            except Exception as error:  # closing must not hide why we stopped
                self.get_logger().warning(f"closing the adapter: {error}")
            self.adapter = None

    def destroy_node(self) -> None:
        # spin_until_shutdown destroys the node before shutting rclpy down: stop the loop first.
        self.shutdown()
        super().destroy_node()


def _started_hardware_node() -> HardwareNode:
    """Build and start the node (config, drivers, calibration); one that failed is destroyed."""
    node: HardwareNode | None = None
    try:
        node = HardwareNode()
        node.start()
        return node
    except BaseException as error:  # Ctrl-C during calibration included: run_node makes it a clean stop
        if node is not None:
            node.destroy_node()
        if isinstance(error, (StartupError, ParameterError)) or not isinstance(error, Exception):
            raise  # ParameterError: run_node's one line with exit code 2, as for every node
        # A bad parameter, the driver library: still one line, never a traceback.
        first_line = (str(error).strip().splitlines() or [""])[0]
        raise StartupError(f"unexpected {type(error).__name__} during start-up: {first_line}") from error


def main(args: list[str] | None = None) -> None:
    run_node(
        "hardware_node",
        _started_hardware_node,
        (StartupError,),
        args=args,
        failed=lambda node: bool(node.loop_error),
    )


if __name__ == "__main__":
    main()
