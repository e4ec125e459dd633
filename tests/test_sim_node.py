"""sim_node over real DDS: topics, names and frames; reset; joint commands applied, bad ones and
out-of-bounds ones refused (command_acceptance), damping latched when commands stop."""

from __future__ import annotations

import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_harness import NodeProcess
from sensor_msgs.msg import Imu, JointState
from solo12_description import constants as C
from solo12_pd_bridge.joint_command_codec import JointCommand, encode
from std_msgs.msg import Bool, String
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

pytestmark = pytest.mark.ros

STAND = JointCommand.position(C.NOMINAL_JOINT_POS, C.STANDUP_KP_NM_PER_RAD, C.STANDUP_KD_NM_S_PER_RAD)
FLAT_START_XY = (2.0, 0.0)  # courses/flat.yaml start_pose
# The probe stands in for the bridge: sim_node executes only its node's joint_commands
# (command_source; tests/test_command_source.py refuses a foreign one).
# The command timeout of these tests: twice the default, so a 250 ms hiccup of this test process's
# 100 Hz stream on a busy 2-core machine (a CI run: the robot sank 2 s after sim/reset) is not
# taken for the silence the latch test means; silence and refused commands still latch within it.
TEST_COMMAND_TIMEOUT = {"command_timeout_s": 0.5}
AS_BRIDGE = {"command_publisher": "test_probe", **TEST_COMMAND_TIMEOUT}
# The bounds alone, with several hostile publishers in one node: the source check off ('' in YAML).
ANY_PUBLISHER = {"command_publisher": "''", **TEST_COMMAND_TIMEOUT}


class SimListener:
    """Keeps the latest joint_states, imu, odom and diagnostics; sends joint_commands and resets."""

    def __init__(self, probe) -> None:
        self.probe = probe
        node = probe.node
        best_effort = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
        self.joint_states: list[JointState] = []
        self.imus: list[Imu] = []
        self.odoms: list[Odometry] = []
        self.diagnostics: list[DiagnosticArray] = []
        self.base_contacts: list[bool] = []
        node.create_subscription(JointState, "joint_states", self.joint_states.append, best_effort)
        node.create_subscription(Imu, "imu", self.imus.append, best_effort)
        node.create_subscription(Odometry, "odom", self.odoms.append, best_effort)
        node.create_subscription(DiagnosticArray, "diagnostics", self.diagnostics.append, 10)
        latched = QoSProfile(
            depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
        )
        node.create_subscription(
            Bool, "sim/base_contact", lambda m: self.base_contacts.append(m.data), latched
        )
        self.states: list[str] = []  # sim/state as it changes
        node.create_subscription(String, "sim/state", lambda m: self.states.append(m.data), latched)
        self.command_pub = node.create_publisher(JointTrajectory, "joint_commands", 1)
        self.reset_client = node.create_client(Trigger, "sim/reset")

    def wait_all(self, timeout_s: float = 30.0) -> bool:
        return self.probe.spin_until(lambda: self.joint_states and self.imus and self.odoms, timeout_s)

    def base_z(self) -> float:
        return self.odoms[-1].pose.pose.position.z

    def joint_error(self, q_ref: np.ndarray) -> float:
        msg = self.joint_states[-1]
        q = np.array([msg.position[list(msg.name).index(n)] for n in C.JOINT_NAMES])
        return float(np.max(np.abs(q - q_ref)))

    def diagnostic(self, key: str) -> str | None:
        for array in reversed(self.diagnostics):
            for kv in array.status[0].values:
                if kv.key == key:
                    return kv.value
        return None

    def send_for(self, message: JointTrajectory, seconds: float, period_s: float = 0.01) -> None:
        """Publish a command at 100 Hz for `seconds`, as the bridge would; then silence."""
        timer = self.keep_sending(message, period_s)
        self.probe.spin_for(seconds)
        self.probe.node.destroy_timer(timer)

    def keep_sending(self, message: JointTrajectory, period_s: float = 0.01, publisher=None):
        """A timer publishing `message` every period_s while the probe spins; destroy it to stop."""
        publisher = publisher or self.command_pub
        return self.probe.node.create_timer(period_s, lambda: publisher.publish(message))

    def reset(self) -> Trigger.Response:
        assert self.probe.spin_until(self.reset_client.service_is_ready, 20.0)
        self.probe.spin_for(0.2)  # let the reply reader be discovered too
        future = self.reset_client.call_async(Trigger.Request())
        assert self.probe.spin_until(future.done, 20.0), "sim/reset did not answer"
        return future.result()


def test_publishes_named_joint_states_imu_and_odom_in_the_right_frames(domain_id, probe):
    sim_topics = SimListener(probe)
    with NodeProcess("solo12_sim", "sim_node", domain_id) as sim:
        assert sim_topics.wait_all(), sim.output()
        js = sim_topics.joint_states[-1]
        assert list(js.name) == list(C.JOINT_NAMES)
        assert len(js.position) == len(js.velocity) == len(js.effort) == 12
        assert all(math.isfinite(v) for v in [*js.position, *js.velocity, *js.effort])
        imu = sim_topics.imus[-1]
        assert imu.header.frame_id == "base_link"
        o = imu.orientation
        assert math.isclose(math.sqrt(o.x**2 + o.y**2 + o.z**2 + o.w**2), 1.0, rel_tol=1e-6)
        odom = sim_topics.odoms[-1]
        assert (odom.header.frame_id, odom.child_frame_id) == ("odom", "base_link")
        p = odom.pose.pose.position
        assert (p.x, p.y) == pytest.approx(FLAT_START_XY, abs=0.1)
        # No command yet: the joints are passive, the robot collapses from its 0.25 m spawn.
        assert probe.spin_until(lambda: sim_topics.base_z() < 0.1, 20.0), sim_topics.base_z()
        np.testing.assert_array_equal(sim_topics.joint_states[-1].effort, 0.0)
        assert probe.spin_until(lambda: sim_topics.diagnostic("real_time_factor") is not None, 10.0)
        assert sim_topics.diagnostic("passive") == "True"
        assert float(sim_topics.diagnostic("step_time_us")) > 0.0
        # Base contact on change: the first value, then only changes (never the same twice running).
        assert sim_topics.base_contacts, "nothing on sim/base_contact"
        changes = sim_topics.base_contacts
        assert all(a != b for a, b in zip(changes, changes[1:], strict=False))
        assert sim_topics.diagnostic("base_contact") in ("True", "False")
        assert sim.stop() == 0, sim.output()  # Ctrl-C ends physics thread and node cleanly
        assert "physics thread stopped" not in sim.output()


def test_applies_commands_ignores_bad_ones_and_resets(domain_id, probe):
    sim_topics = SimListener(probe)
    with NodeProcess("solo12_sim", "sim_node", domain_id, params=AS_BRIDGE) as sim:
        assert sim_topics.wait_all(), sim.output()
        probe.spin_for(1.0)  # passive: lying, far from the nominal pose
        assert sim_topics.base_z() < 0.1
        timer = sim_topics.keep_sending(encode(STAND))
        probe.spin_for(2.0)
        # The PD law pulled the joints to the nominal pose and the robot stands on them.
        assert sim_topics.joint_error(C.NOMINAL_JOINT_POS) < 0.2
        assert sim_topics.base_z() > 0.15
        probe.node.destroy_timer(timer)
        bad = encode(STAND)
        bad.points[0].positions = [math.nan] * 12
        sim_topics.command_pub.publish(bad)
        assert sim.wait_for_output("refused joint_commands (1 so far)", 10.0), sim.output()
        assert "points[0].positions (q_ref): non-finite value" in sim.output()
        response = sim_topics.reset()
        assert response.success and "reset to the start pose (2.00, 0.00, 0.25)" in response.message
        probe.spin_until(lambda: sim_topics.base_z() > 0.2, 5.0)
        p = sim_topics.odoms[-1].pose.pose.position
        assert (p.x, p.y) == pytest.approx(FLAT_START_XY, abs=0.02)
        assert probe.spin_until(lambda: sim_topics.diagnostic("commands_rejected") == "1", 5.0)
        assert sim_topics.diagnostic("commands_rejected_malformed") == "1"


def hostile(kp: float = C.STANDUP_KP_NM_PER_RAD, tau_ff: float = 0.0) -> JointTrajectory:
    """A foreign participant's stand command with a huge gain or feed-forward: well-formed for the
    codec (finite, gains >= 0), so only the bounds refuse it."""
    return encode(JointCommand(STAND.q_ref, STAND.dq_ref, np.full(12, kp), STAND.kd, np.full(12, tau_ff)))


def test_refuses_kp_1e6_and_tau_ff_1e3_and_damps_when_commands_stop(domain_id, probe):
    """The issue's attack (1 s of kp = 1e6 and of tau_ff = 1e3 beside the bridge's commands) changes
    nothing; then only hostile commands, and later silence: each ends in latched damping."""
    sim_topics = SimListener(probe)
    # One publisher per attack: a depth-1 writer's next sample can replace one not yet delivered.
    hostile_pubs = [probe.node.create_publisher(JointTrajectory, "joint_commands", 1) for _ in range(2)]
    with NodeProcess("solo12_sim", "sim_node", domain_id, params=ANY_PUBLISHER) as sim:
        assert sim_topics.wait_all(), sim.output()
        assert sim.wait_for_output("command timeout 500 ms", 5.0), sim.output()
        bridge = sim_topics.keep_sending(encode(STAND))
        probe.spin_for(2.0)
        assert sim_topics.base_z() > 0.15, sim.output()
        attacks = [
            sim_topics.keep_sending(m, 0.01, pub)
            for m, pub in zip((hostile(kp=1e6), hostile(tau_ff=1e3)), hostile_pubs, strict=True)
        ]
        probe.spin_for(1.0)
        for timer in attacks:
            probe.node.destroy_timer(timer)
        # Still standing on the bridge's commands (before the bounds, 1 s of tau_ff = 1e3 felled it).
        assert sim_topics.base_z() > 0.15 and sim_topics.joint_error(C.NOMINAL_JOINT_POS) < 0.2
        assert "refused joint_commands" in sim.output()
        counted = ("commands_rejected", "commands_rejected_kp", "commands_rejected_tau_ff")
        assert probe.spin_until(lambda: int(sim_topics.diagnostic("commands_rejected_tau_ff") or 0) > 0, 5.0)
        total, kp, tau_ff = (int(sim_topics.diagnostic(key)) for key in counted)
        assert kp > 0 and tau_ff > 0 and total == kp + tau_ff, (total, kp, tau_ff)
        assert sim_topics.diagnostic("actuator") == "active"
        assert sim_topics.states == ["passive", "active"], sim_topics.states

        # The bridge goes quiet, the hostile commands go on: refused, so the watchdog fires.
        probe.node.destroy_timer(bridge)
        attack = sim_topics.keep_sending(hostile(kp=1e6), 0.01, hostile_pubs[0])
        # Spinning, so the attack's timer publishes while we wait (wait_for_output does not spin).
        latch = "joints damping (latched until sim/reset): no joint_commands for"
        assert probe.spin_until(lambda: latch in sim.output(), 10.0), sim.output()
        assert "last rejected joint_commands: kp 1e+06 N m/rad on FL_HAA outside [0, 10]" in sim.output()
        probe.node.destroy_timer(attack)
        assert probe.spin_until(lambda: sim_topics.diagnostic("actuator") == "damping", 5.0)
        assert sim_topics.states == ["passive", "active", "damping"], sim_topics.states
        assert "no joint_commands for" in sim_topics.diagnostic("damping_reason")
        # Damping holds nothing up: the robot sinks, and a fresh stand command is not taken (latched).
        sim_topics.send_for(encode(STAND), 2.0)
        assert sim_topics.base_z() < 0.12, sim_topics.base_z()
        assert sim_topics.diagnostic("actuator") == "damping"

        # sim/reset clears the latch; then the bridge dies (silence): damping again, no rejection named.
        response = sim_topics.reset()
        assert response.success and "damping latch cleared" in response.message, response.message
        damping_lines = sim.output().count("joints damping (latched")
        # Stand commands are taken again: the robot stands up. 2 s of them, then up to 8 s more until
        # it stands (2 s alone were not always enough beside a training run: 0.134 m once). The
        # reset pose already stands above 0.15 m, so the 2 s come first.
        stand = sim_topics.keep_sending(encode(STAND))
        probe.spin_for(2.0)
        stood = probe.spin_until(lambda: sim_topics.base_z() > 0.15, 8.0)
        probe.node.destroy_timer(stand)
        assert stood, (sim_topics.base_z(), sim_topics.diagnostic("actuator"), sim.output())
        assert probe.spin_until(lambda: sim.output().count("joints damping (latched") > damping_lines, 10.0)
        last = sim.output().split("joints damping (latched until sim/reset): ")[-1].splitlines()[0]
        assert last.startswith("no joint_commands for") and "last rejected" not in last, last
        assert probe.spin_until(lambda: sim_topics.base_z() < 0.12, 10.0), sim_topics.base_z()
        # After the reset: passive (unless the first stand command came within one state check),
        # active, then the second latch.
        assert probe.spin_until(lambda: sim_topics.states[-1] == "damping", 2.0), sim_topics.states
        after_reset = [s for s in sim_topics.states[3:] if s != "passive"]
        assert after_reset == ["active", "damping"], sim_topics.states
        assert sim.stop() == 0, sim.output()
