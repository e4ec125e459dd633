"""sim_node: the PyBullet SOLO12 (solo12_sim.world) in real time, behind the robot's topic contract.

Physics runs in a dedicated thread in chunks, paced against the wall clock at
real_time_factor (0: as fast as it can). The thread steps the world up to the
next publish event, sleeps until the wall clock reaches that sim time, then
publishes joint_states and imu (joint_state_rate_hz, default 200, see
JOINT_STATE_RATE_HZ) and ground-truth odom (odom_rate_hz, default 100: frame odom -> base_link,
twist in base_link): a sample goes out when it is due, as a sensor's would, so
the stream's jitter is the thread's wake-up, not the chunk's compute. The thread
runs at SCHED_FIFO realtime_priority (10, below the policy loop's 20) where allowed
and paced (real_time_factor > 0).
If it falls behind by more than MAX_LAG_S it re-anchors instead of
bursting to catch up, and the real-time factor on diagnostics shows it.

joint_commands (JointTrajectory), taken by the physics thread between chunks with each
sample's sequence number (solo12_node_kit.message_intake), go through
solo12_pd_bridge.command_acceptance, the
module hardware_node uses: a malformed one, or one outside the robot's bounds (q_ref beyond
the joint limits, |dq_ref| above 80 rad/s, kp above 10, kd above 0.6, |tau_ff| above the
torque limit), is refused, counted by kind on diagnostics and logged (throttled), and the
last accepted one stays. Until a first accepted command arrives the joints are passive.
A command is also refused (kind `source`) unless the graph lists exactly one publisher on
joint_commands and it is the node `command_publisher` (pd_bridge; '' accepts any):
solo12_pd_bridge.command_source, which says what that does and does not protect against.
The same module's command watchdog, the hardware's rule: when accepted commands stop for
command_timeout_s while the last one applies torque, the joints latch damping (log line,
diagnostics `actuator` = damping and its reason), so a dead or silenced bridge ends in
damping here as on the robot; a stale passive command just leaves the joints free.
sim/state (std_msgs/String, reliable, transient local) is that same actuator state, `passive`,
`active` or `damping`, published within STATE_CHECK_S of a change, as hardware_node's
hardware/state: a supervisor (the stress run, an operator) sees the latch at once rather than
on the next 1 Hz diagnostics.
sim/reset (std_srvs/Trigger) puts the robot back at the course's start pose and clears the
latch (the sim's restart): joints passive until the next command.

sim/base_contact (std_msgs/Bool, reliable, transient local) says whether the base link touches
anything that is not the robot (world.SimWorld.base_contact: ground, wall, box), checked after
every physics chunk (each joint_states or odom publication: 4 ms at the defaults) and published
when it changes, so a subscriber sees every touch, however short, and when it began.
Only the evaluation reads it (the Table IV scorer's base_contact); no node acts on it.
"""

from __future__ import annotations

import sys
import threading
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry
from rclpy.node import Node
from sensor_msgs.msg import Imu, JointState
from solo12_description import constants as C
from solo12_node_kit.executor import run_node
from solo12_node_kit.message_intake import MessageIntake
from solo12_node_kit.params import declare_param
from solo12_node_kit.qos import topic_qos
from solo12_node_kit.realtime import set_thread_fifo
from solo12_pd_bridge.command_acceptance import (
    LOOP_STALL_S,
    CommandAcceptance,
    CommandBounds,
    CommandWatchdog,
)
from solo12_pd_bridge.command_source import COMMAND_QUEUE_DEPTH, CommandSource, resolve_node_name
from solo12_pd_bridge.joint_command_codec import JointCommand
from std_msgs.msg import Bool, String
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from solo12_sim.world import PHYSICS_DT_S, RobotState, SimWorld, WorldConfig

# A multiple of the policy's 100 Hz, so its loop can lock onto the stream (policy_runtime's
# phase_error_s): at 250 Hz (4 ms) ticks alternate between 0 and 2 ms after an arrival. `make
# bench-loop` (training paused, stack alone, samples published after the chunk's compute rather
# than when due), state received -> targets published: 250 Hz median 2.76 ms, p99 7.2-9.4 ms;
# 200 Hz median 1.25, p99 7.0; 500 Hz median 1.51, p99 6.1. 200 Hz also costs its readers
# (bridge, policy) a fifth fewer messages than 250.
JOINT_STATE_RATE_HZ = 200.0
STATE_CHECK_S = 0.02  # how often the ROS thread looks for a change of the actuator state (sim/state)
MAX_LAG_S = 0.05  # behind the wall clock by more than this: re-anchor rather than burst
REJECTION_LOG_PERIOD_S = 1.0  # at most one line a second about refused commands
# The hardware's command timeout is 50 ms, its loop on a dedicated core. Here the bridge is a
# normal process on a loaded 2-core machine: walking the demo course beside a training run and
# other stacks, the bridge's commands reached 119 and 163 ms old (two 60 s runs, sim stalls not
# counted). So the sim stack's watchdog figure (stack_session: 0.25 s for the bridge's own).
DEFAULT_COMMAND_TIMEOUT_S = 0.25
PHYSICS_RT_PRIORITY = 10
# The physics thread needs the GIL back within a fraction of a 5 ms publish period while the
# executor thread runs callbacks; CPython's default switch interval is 5 ms.
GIL_SWITCH_INTERVAL_S = 0.0005


class SimNode(Node):
    def __init__(self) -> None:
        super().__init__("sim")
        course = self._param(
            "course", "flat", "course name (solo12_terrain_classifier courses/) or YAML path"
        )
        gui = self._param("gui", False, "open the PyBullet GUI")
        sensor_noise = self._param("sensor_noise", False, "Gaussian noise on joint states and imu")
        self._rtf = self._param("real_time_factor", 1.0, "sim time per wall time; 0 runs as fast as it can")
        js_rate_hz = self._param(
            "joint_state_rate_hz", JOINT_STATE_RATE_HZ, "joint_states and imu rate, in sim time (Hz)"
        )
        odom_rate_hz = self._param("odom_rate_hz", 100.0, "ground-truth odom rate, in sim time (Hz)")
        seed = self._param("seed", 0, "seed of the sensor noise")
        timeout_s = self._param(
            "command_timeout_s",
            DEFAULT_COMMAND_TIMEOUT_S,
            "no accepted joint_commands for this long (s, wall clock) while the last applies torque: "
            "damping, latched until sim/reset",
        )
        command_publisher = self._param(
            "command_publisher",
            "pd_bridge",
            "the only node whose joint_commands are executed (relative: in this node's namespace); "
            "'' accepts any publisher",
        )
        self._rt_priority = self._param(
            "realtime_priority",
            PHYSICS_RT_PRIORITY,
            "SCHED_FIFO priority of the physics thread (below the policy loop's 20); 0: normal scheduling",
        )
        if not self._rtf >= 0.0:
            raise ValueError(f"real_time_factor must be >= 0, got {self._rtf}")
        if not timeout_s > 0.0:
            raise ValueError(f"command_timeout_s must be > 0, got {timeout_s}")
        self._js_every = _steps_per_period(js_rate_hz, "joint_state_rate_hz")
        self._odom_every = _steps_per_period(odom_rate_hz, "odom_rate_hz")
        self._world = SimWorld(WorldConfig(course=course, gui=gui, sensor_noise=sensor_noise, seed=seed))
        self._world_lock = threading.Lock()
        self._acceptance = CommandAcceptance(CommandBounds.for_robot(self._world.config.torque_limit_nm))
        # The physics thread polls once per chunk; a gap of several chunks is a stall of this process
        # (slow motion below real time stretches a chunk's wall time, hence the max).
        chunk_wall_s = min(self._js_every, self._odom_every) * PHYSICS_DT_S / (self._rtf or 1.0)
        self._watchdog = CommandWatchdog(timeout_s, stall_s=max(LOOP_STALL_S, 5.0 * chunk_wall_s))
        self._damping_reason = ""  # why the watchdog latched damping, once reported
        # The last accepted command and when (monotonic s): logged on the way out, so a shutdown
        # shows what the bridge's last word was (its damping, pd_bridge_node).
        self._last_accepted: tuple[float, JointCommand] | None = None
        self._source = CommandSource(resolve_node_name(command_publisher, self.get_namespace()))

        self._js_pub = self.create_publisher(JointState, "joint_states", topic_qos("joint_states"))
        self._imu_pub = self.create_publisher(Imu, "imu", topic_qos("imu"))
        self._odom_pub = self.create_publisher(Odometry, "odom", topic_qos("odom"))
        self._diag_pub = self.create_publisher(DiagnosticArray, "diagnostics", topic_qos("diagnostics"))
        self._contact_pub = self.create_publisher(Bool, "sim/base_contact", topic_qos("sim/base_contact"))
        self._state_pub = self.create_publisher(String, "sim/state", topic_qos("sim/state"))
        self._published_state = ""
        # Taken by the physics thread at each chunk, with the sample's sequence number (the source
        # check's), rather than delivered by the executor (solo12_node_kit.message_intake).
        self._commands = MessageIntake.for_node(
            self, "commands", JointTrajectory, "joint_commands", COMMAND_QUEUE_DEPTH
        )
        self.create_service(Trigger, "sim/reset", self._on_reset)
        self.create_timer(1.0, self._publish_diagnostics)
        # From the ROS thread, as hardware_node's: the physics thread only changes the watchdog.
        self.create_timer(STATE_CHECK_S, self._publish_state)

        # Reused messages: filling fields is cheaper than building 500 messages a second.
        self._js_msg = JointState(name=list(C.JOINT_NAMES))
        self._imu_msg = Imu()
        self._imu_msg.header.frame_id = "base_link"
        self._odom_msg = Odometry()
        self._odom_msg.header.frame_id = "odom"
        self._odom_msg.child_frame_id = "base_link"

        # Counters since the last diagnostics (written by the physics thread, read under the lock).
        self._stats = _Stats()
        self._commands_received = 0
        self._last_rejection_log_s = -float("inf")
        self._fallen = False
        self._base_contact: bool | None = None  # last value published on sim/base_contact
        self._running = True
        self._physics_error: str | None = None
        self._anchor = (time.monotonic(), 0)  # (wall s, sim step) the pacing counts from; under _world_lock
        self._realtime_error = "off"
        sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)
        self._thread = threading.Thread(target=self._physics_loop, name="physics", daemon=True)
        self._thread.start()
        start_pos, _ = self._world.start_pose()
        self.get_logger().info(
            f"sim up: course {course!r}, start ({start_pos[0]:.2f}, {start_pos[1]:.2f}, "
            f"{start_pos[2]:.2f}) m, physics {1 / PHYSICS_DT_S:.0f} Hz, joint_states/imu {js_rate_hz:g} Hz, "
            f"odom {odom_rate_hz:g} Hz, real_time_factor {self._rtf:g}, sensor_noise={sensor_noise}, "
            f"command timeout {1e3 * timeout_s:.0f} ms; joints passive until a command"
        )

    def _param(self, name: str, default, description: str):
        return declare_param(self, name, default, description)

    # ----- physics thread

    def _physics_loop(self) -> None:
        # Only when paced: at real_time_factor 0 the thread never sleeps and would hold a core.
        if self._rt_priority > 0 and self._rtf > 0.0:
            self._realtime_error = set_thread_fifo(self._rt_priority)
        try:
            self._run_physics()
        except Exception as error:  # noqa: BLE001 - report any failure once and end the node
            if not self.context.ok():  # Ctrl-C shut the context down under a publish: a normal exit
                return
            self._physics_error = f"{type(error).__name__}: {error}"
            self.get_logger().fatal(f"physics thread stopped: {self._physics_error}")
            rclpy.try_shutdown(context=self.context)

    def _run_physics(self) -> None:
        world = self._world
        while self._running:
            samples = self._commands.take_waiting(COMMAND_QUEUE_DEPTH)
            if samples:  # one graph query per batch (~70 us): the publishers as they are now
                publishers = self.get_publishers_info_by_topic("joint_commands")
                for msg, sequence_number in samples:
                    self._on_command(msg, sequence_number, publishers)
            with self._world_lock:  # a reset (service) happens between chunks, never inside one
                step = world.step_count
                anchor = self._anchor
                # Step up to the next publish event (a multiple of one of the two periods).
                target = min((step // every + 1) * every for every in (self._js_every, self._odom_every))
                world.set_command(self._watchdog.poll(time.monotonic()))
                tripped = bool(self._watchdog.tripped) and not self._damping_reason
                if tripped:
                    self._damping_reason = self._acceptance.explain(self._watchdog.tripped)
                t0 = time.perf_counter()
                world.step(target - step)
                self._stats.add_steps(target - step, time.perf_counter() - t0)
                state = world.read_state()
            self._fallen = state.fallen
            if tripped:
                self.get_logger().error(f"joints damping (latched until sim/reset): {self._damping_reason}")
            # Publish when the wall clock reaches the state's sim time, as a sensor reports when it
            # measures: the stream's timing is then the thread's wake-up, not the chunk's compute.
            if self._rtf > 0.0:
                self._pace(anchor, target)
            if state.base_contact != self._base_contact:
                self._base_contact = state.base_contact
                self._contact_pub.publish(Bool(data=state.base_contact))
            stamp = self.get_clock().now().to_msg()
            if target % self._js_every == 0:
                self._publish_sensors(state, stamp)
            if target % self._odom_every == 0:
                self._publish_odom(state, stamp)

    def _pace(self, anchor: tuple[float, int], step: int) -> None:
        """Sleep until the wall clock reaches `step`; re-anchor when too far behind to catch up."""
        anchor_wall_s, anchor_step = anchor
        due_wall_s = anchor_wall_s + (step - anchor_step) * PHYSICS_DT_S / self._rtf
        lag_s = time.monotonic() - due_wall_s
        if lag_s < 0.0:
            time.sleep(-lag_s)
        elif lag_s > MAX_LAG_S:
            with self._world_lock:
                if self._anchor == anchor:  # unless a reset re-anchored meanwhile
                    self._anchor = (time.monotonic(), step)
            self._stats.lag_events += 1

    def _publish_sensors(self, state: RobotState, stamp) -> None:
        start_s = time.monotonic()
        js = self._js_msg
        js.header.stamp = stamp
        js.position = state.joint_pos_rad.tolist()
        js.velocity = state.joint_vel_rad_s.tolist()
        js.effort = state.joint_effort_nm.tolist()
        self._js_pub.publish(js)
        imu = self._imu_msg
        imu.header.stamp = stamp
        o, w, a = imu.orientation, imu.angular_velocity, imu.linear_acceleration
        o.x, o.y, o.z, o.w = state.imu_quat_xyzw.tolist()
        w.x, w.y, w.z = state.imu_gyro_rad_s.tolist()
        a.x, a.y, a.z = state.imu_accel_m_s2.tolist()
        self._imu_pub.publish(imu)
        self._stats.add_sensor_publish(start_s, time.monotonic())

    def _publish_odom(self, state: RobotState, stamp) -> None:
        odom = self._odom_msg
        odom.header.stamp = stamp
        p, o = odom.pose.pose.position, odom.pose.pose.orientation
        p.x, p.y, p.z = state.base_pos_m.tolist()
        o.x, o.y, o.z, o.w = state.base_quat_xyzw.tolist()
        v, w = odom.twist.twist.linear, odom.twist.twist.angular
        v.x, v.y, v.z = state.base_lin_vel_body_m_s.tolist()
        w.x, w.y, w.z = state.base_ang_vel_body_rad_s.tolist()
        self._odom_pub.publish(odom)
        self._stats.odom_msgs += 1

    # ----- commands (physics thread) and executor callbacks

    def _on_command(self, msg: JointTrajectory, sequence_number: int, publishers: list) -> None:
        """A joint_commands sample (physics thread, between chunks)."""
        self._commands_received += 1
        refusal = self._source.check(publishers, sequence_number)
        command = self._acceptance.accept(msg, refusal)
        if command is not None:
            self._last_accepted = (time.monotonic(), command)
            self._watchdog.put(command, time.monotonic())  # the physics thread polls it per chunk
            return
        now_s = time.monotonic()
        if now_s - self._last_rejection_log_s >= REJECTION_LOG_PERIOD_S:
            self._last_rejection_log_s = now_s
            self.get_logger().warning(
                f"refused joint_commands ({self._acceptance.rejected} so far), keeping the last "
                f"accepted one: {self._acceptance.last_rejection}"
            )

    def _on_reset(self, _request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        with self._world_lock:
            self._world.reset()
            self._watchdog.reset()  # the sim's restart: the damping latch and the command go
            self._world.set_command(None)
            latched, self._damping_reason = self._damping_reason, ""
            self._anchor = (time.monotonic(), 0)
            pos, _ = self._world.start_pose()
        response.success = True
        response.message = f"reset to the start pose ({pos[0]:.2f}, {pos[1]:.2f}, {pos[2]:.2f}) m"
        if latched:
            response.message += "; damping latch cleared, joints passive until a command"
        self.get_logger().info(response.message)
        return response

    def _actuator_state(self) -> str:
        if self._watchdog.tripped:
            return "damping"
        return "passive" if self._watchdog.command is None else "active"

    def _publish_state(self) -> None:
        state = self._actuator_state()
        if state != self._published_state:
            self._published_state = state
            self._state_pub.publish(String(data=state))

    def _publish_diagnostics(self) -> None:
        snapshot = self._stats.take()
        status = DiagnosticStatus(name="sim", hardware_id="pybullet")
        if self._physics_error:
            status.level, status.message = DiagnosticStatus.ERROR, self._physics_error
        elif self._damping_reason:
            status.level, status.message = DiagnosticStatus.WARN, f"damping: {self._damping_reason}"
        elif self._rtf > 0.0 and snapshot["real_time_factor"] < 0.9 * self._rtf:
            status.level, status.message = DiagnosticStatus.WARN, "slower than real time"
        else:
            status.level, status.message = DiagnosticStatus.OK, "running"
        values = {
            **{k: f"{v:.3f}" if isinstance(v, float) else str(v) for k, v in snapshot.items()},
            "target_real_time_factor": f"{self._rtf:g}",
            # 'true', 'off' (realtime_priority 0) or why SCHED_FIFO was refused
            "physics_realtime": self._realtime_error or "true",
            "commands_received": str(self._commands_received),
            **self._acceptance.diagnostic_values(),
            "actuator": self._actuator_state(),
            "damping_reason": self._damping_reason,
            "command_timeout_s": f"{self._watchdog.timeout_s:g}",
            "command_publisher": self._source.expected_node,
            "command_age_max_ms": f"{1e3 * self._watchdog.take_max_age_s():.1f}",
            "command_loop_stalls": str(self._watchdog.loop_stalls),
            "passive": str(self._world.command is None),
            "fallen": str(self._fallen),
            "base_contact": str(bool(self._base_contact)),
            "course": self._world.config.course,
        }
        status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(array)

    def destroy_node(self) -> None:
        if self._last_accepted is not None:
            at_s, command = self._last_accepted
            self.get_logger().info(
                f"stopping: last accepted joint_commands {command.describe()}, "
                f"{1e3 * (time.monotonic() - at_s):.0f} ms ago; actuator "
                f"{'damping' if self._watchdog.tripped else 'active'}"
            )
        self._running = False
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        self._commands.destroy()
        self._world.close()
        super().destroy_node()


class _Stats:
    """Physics-thread counters; `take()` returns rates since the last call and restarts them."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._since_wall_s = time.monotonic()
        self.steps = 0
        self.total_steps = 0  # since start, never taken: the simulated clock (it skips re-anchored lag)
        self.step_time_s = 0.0
        self.sensor_msgs = 0
        self.odom_msgs = 0
        self.lag_events = 0
        # Where a pause of the sensor stream comes from: the publish call itself (DDS) or the thread
        # not running (scheduling, GIL). Maxima over the window, ms.
        self.publish_max_s = 0.0
        self.sensor_gap_max_s = 0.0
        self._last_sensor_wall_s: float | None = None

    def add_sensor_publish(self, start_s: float, end_s: float) -> None:
        with self._lock:
            self.sensor_msgs += 1
            self.publish_max_s = max(self.publish_max_s, end_s - start_s)
            if self._last_sensor_wall_s is not None:
                self.sensor_gap_max_s = max(self.sensor_gap_max_s, start_s - self._last_sensor_wall_s)
            self._last_sensor_wall_s = start_s

    def add_steps(self, n: int, seconds: float) -> None:
        with self._lock:
            self.steps += n
            self.total_steps += n
            self.step_time_s += seconds

    def take(self) -> dict[str, float | int]:
        with self._lock:
            now_s = time.monotonic()
            wall_s = max(1e-9, now_s - self._since_wall_s)
            result = {
                "real_time_factor": self.steps * PHYSICS_DT_S / wall_s,
                "sim_time_s": self.total_steps * PHYSICS_DT_S,
                "step_time_us": 1e6 * self.step_time_s / max(1, self.steps),
                "joint_states_hz": self.sensor_msgs / wall_s,
                "imu_hz": self.sensor_msgs / wall_s,
                "odom_hz": self.odom_msgs / wall_s,
                "lag_events": self.lag_events,
                "sensor_publish_max_ms": 1e3 * self.publish_max_s,
                "sensor_gap_max_ms": 1e3 * self.sensor_gap_max_s,
            }
            self.publish_max_s = self.sensor_gap_max_s = 0.0
            self._since_wall_s = now_s
            self.steps, self.step_time_s, self.sensor_msgs, self.odom_msgs, self.lag_events = 0, 0.0, 0, 0, 0
        return result


def _steps_per_period(rate_hz: float, name: str) -> int:
    """Physics steps between two publications; the rate must divide into whole 1 ms steps."""
    if not (rate_hz > 0.0 and rate_hz <= 1.0 / PHYSICS_DT_S):
        raise ValueError(f"{name} must be in (0, {1 / PHYSICS_DT_S:g}] Hz, got {rate_hz}")
    return max(1, round(1.0 / (rate_hz * PHYSICS_DT_S)))


def main(args: list[str] | None = None) -> None:
    run_node(
        "sim_node",
        SimNode,
        (ValueError, FileNotFoundError, RuntimeError),  # bad parameter or course
        args=args,
        startup_exit_code=2,
        failed=lambda node: node._physics_error is not None,
    )


if __name__ == "__main__":
    main()
