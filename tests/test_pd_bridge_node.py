"""pd_bridge_node over real DDS: services, stand-up interpolation, stale-target watchdog, bad input.

The probe plays the sim (joint_states + imu) and the policy (joint_targets). Sensor timeouts
are relaxed to 0.5 s so that a busy 2-core machine cannot fault the bridge by accident; the
watchdog timings themselves are unit-tested on a fake clock in test_pd_bridge_safety.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_harness import NodeProcess
from sensor_msgs.msg import Imu, JointState
from solo12_description import constants as C
from solo12_pd_bridge.joint_command_codec import decode
from solo12_pd_bridge.safety import REQUESTS
from std_msgs.msg import String
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

pytestmark = pytest.mark.ros

LYING = np.array([0.0, 1.5, -3.0] * 4)
RELAXED = {"joint_state_timeout_s": 0.5, "imu_timeout_s": 0.5}


class FakeRobotAndPolicy:
    """Publishes joint_states/imu (and targets while `target` is set); records what the bridge sends."""

    def __init__(self, probe) -> None:
        self.probe = probe
        node = probe.node
        best_effort = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
        latched = QoSProfile(
            depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
        )
        self.joint_pub = node.create_publisher(JointState, "joint_states", best_effort)
        self.imu_pub = node.create_publisher(Imu, "imu", best_effort)
        self.target_pub = node.create_publisher(JointState, "joint_targets", 1)
        self.raw_commands: list[JointTrajectory] = []
        self.states: list[str] = []
        node.create_subscription(JointTrajectory, "joint_commands", self.raw_commands.append, 50)
        node.create_subscription(String, "pd_bridge/state", lambda m: self.states.append(m.data), latched)
        self.diagnostics: list[DiagnosticStatus] = []
        node.create_subscription(
            DiagnosticArray, "diagnostics", lambda m: self.diagnostics.extend(m.status), 10
        )
        self.q = LYING.copy()
        self.target: np.ndarray | None = None
        self.sensors_on = True
        # Clients made up front: a client made just before its call can miss the reply while
        # discovery of its reply reader is still under way.
        self.clients = {name: node.create_client(Trigger, f"pd_bridge/{name}") for name in REQUESTS}
        node.create_timer(0.01, self._publish)

    def _publish(self) -> None:
        if not self.sensors_on:
            return
        self.joint_pub.publish(
            JointState(name=list(C.JOINT_NAMES), position=self.q.tolist(), velocity=[0.0] * 12)
        )
        imu = Imu()
        imu.orientation.w = 1.0
        self.imu_pub.publish(imu)
        if self.target is not None:
            self.send_target(list(C.JOINT_NAMES), self.target.tolist())

    def send_target(self, names: list[str], position: list[float]) -> None:
        self.target_pub.publish(JointState(name=names, position=position))

    def commands(self):
        return [decode(m) for m in self.raw_commands]  # decode raises on any non-finite value

    def call(self, service: str) -> Trigger.Response:
        client = self.clients[service]
        assert self.probe.spin_until(client.service_is_ready, 20.0), f"pd_bridge/{service} not offered"
        self.probe.spin_for(0.2)
        future = client.call_async(Trigger.Request())
        assert self.probe.spin_until(future.done, 20.0), f"pd_bridge/{service} did not answer"
        return future.result()

    def wait_state(self, state: str, timeout_s: float = 20.0) -> bool:
        return self.probe.spin_until(lambda: bool(self.states) and self.states[-1] == state, timeout_s)


def _start(domain_id, **params) -> NodeProcess:
    return NodeProcess("solo12_pd_bridge", "pd_bridge_node", domain_id, params={**RELAXED, **params})


def test_stand_up_service_interpolates_to_nominal_with_standup_gains(domain_id, probe):
    fake = FakeRobotAndPolicy(probe)
    with _start(domain_id) as bridge:
        assert fake.wait_state("passive"), bridge.output()
        assert probe.spin_until(lambda: len(fake.raw_commands) >= 5, 20.0), bridge.output()
        assert all(c.is_passive() for c in fake.commands())  # passive: zero gains, zero torque
        response = fake.call("stand_up")
        assert response.success and response.message == "passive -> standing_up"
        fake.raw_commands.clear()
        assert fake.wait_state("standing"), bridge.output()
        probe.spin_for(0.1)
        commands = fake.commands()
        assert all(np.all(c.kp == C.STANDUP_KP_NM_PER_RAD) for c in commands)
        assert all(np.all(c.kd == C.STANDUP_KD_NM_S_PER_RAD) for c in commands)
        # Linear interpolation LYING -> NOMINAL: each q_ref = LYING + s (NOMINAL - LYING), s in [0, 1],
        # with s never decreasing, and the last commands hold NOMINAL.
        delta = C.NOMINAL_JOINT_POS - LYING
        progress = [float(np.dot(c.q_ref - LYING, delta) / np.dot(delta, delta)) for c in commands]
        for c, s in zip(commands, progress, strict=True):
            np.testing.assert_allclose(c.q_ref, LYING + s * delta, atol=1e-9)
        assert all(-1e-9 <= s <= 1 + 1e-9 for s in progress)
        assert all(b >= a - 1e-9 for a, b in zip(progress, progress[1:], strict=False))
        assert any(0.2 < s < 0.8 for s in progress)  # it did pass through the middle
        np.testing.assert_allclose(commands[-1].q_ref, C.NOMINAL_JOINT_POS)
        assert "passive -> standing_up: stand_up requested" in bridge.output()
        assert "standing_up -> standing: stand-up complete" in bridge.output()
        assert bridge.stop() == 0, bridge.output()


def test_stale_targets_while_walking_latch_damping(domain_id, probe):
    fake = FakeRobotAndPolicy(probe)
    with _start(domain_id, standup_duration_s=0.3, target_timeout_s=0.2) as bridge:
        assert fake.wait_state("passive"), bridge.output()
        assert fake.call("stand_up").success
        assert fake.wait_state("standing"), bridge.output()
        refused = fake.call("walk")
        assert not refused.success and "no fresh joint_targets" in refused.message
        target = C.NOMINAL_JOINT_POS + 0.1
        fake.target = target
        probe.spin_for(0.1)
        assert fake.call("walk").success
        assert fake.wait_state("walking"), bridge.output()
        # Commands sent before the switch may still be queued on a loaded machine: from the first
        # one that carries the target on (one writer, in order), every command must.
        assert probe.spin_until(
            lambda: any(np.allclose(c.q_ref, target) for c in fake.commands()), timeout_s=5.0
        ), bridge.output()
        fake.raw_commands.clear()
        probe.spin_for(0.2)
        walking = fake.commands()
        assert walking and all(
            np.allclose(c.q_ref, target) and np.all(c.kp == C.KP_NM_PER_RAD) for c in walking
        )
        fake.target = None  # the policy dies
        assert fake.wait_state("damping"), bridge.output()
        assert "walking -> damping: joint_targets stale" in bridge.output()
        fake.raw_commands.clear()
        probe.spin_for(0.1)
        damping = fake.commands()
        assert damping and all(
            np.all(c.kp == 0) and np.all(c.kd == C.SAFETY_KD_NM_S_PER_RAD) for c in damping
        )
        # Latched: targets back does not restart walking; the operator resets with stand_up.
        fake.target = target
        probe.spin_for(0.3)
        assert fake.states[-1] == "damping"
        assert not fake.call("walk").success
        assert fake.call("stand_up").message == "damping -> standing_up"

        # Diagnostics (1 Hz) name the state, the fault and the input rates.
        def latest() -> dict[str, str]:
            return {kv.key: kv.value for kv in fake.diagnostics[-1].values} if fake.diagnostics else {}

        assert probe.spin_until(lambda: latest().get("state") in ("standing_up", "standing"), 10.0)
        values = latest()
        assert values["last_fault"].startswith("joint_targets stale")
        assert float(values["joint_states_hz"]) > 0 and float(values["joint_commands_hz"]) > 0


def test_1e6_targets_while_walking_latch_damping_with_the_reason(domain_id, probe):
    """The issue's spoof: 1e6 targets were clipped to the limits and accepted, the bridge kept
    reporting walking. Now the first one is implausible (faster than any joint may move)."""
    fake = FakeRobotAndPolicy(probe)
    with _start(domain_id, standup_duration_s=0.3, target_timeout_s=0.5) as bridge:
        assert fake.wait_state("passive"), bridge.output()
        assert fake.call("stand_up").success
        assert fake.wait_state("standing"), bridge.output()
        fake.target = C.NOMINAL_JOINT_POS.copy()
        probe.spin_for(0.1)
        assert fake.call("walk").success
        assert fake.wait_state("walking"), bridge.output()
        probe.spin_for(0.2)
        fake.target = np.full(12, 1e6)
        assert fake.wait_state("damping", 5.0), bridge.output()
        assert "walking -> damping: implausible joint_targets: FL_KFE moved 1e+06 rad in" in bridge.output()
        # The state (its own topic) can arrive before walking commands the bridge sent just before
        # the transition and that still wait unread on a loaded machine: from the first damping
        # command on (one writer, in order), every command must be damping.
        assert probe.spin_until(lambda: any(c.is_damping() for c in fake.commands()), 5.0), bridge.output()
        probe.spin_for(0.2)
        commands = fake.commands()
        damping = commands[next(i for i, c in enumerate(commands) if c.is_damping()) :]
        assert len(damping) > 1 and all(np.all(c.kp == 0) and not np.any(c.q_ref) for c in damping)
        assert all(np.all(c.kd == C.SAFETY_KD_NM_S_PER_RAD) for c in damping)
        assert bridge.stop() == 0, bridge.output()


def test_bad_targets_and_joint_states_are_rejected_logged_and_never_forwarded(domain_id, probe):
    fake = FakeRobotAndPolicy(probe)
    with _start(domain_id, standup_duration_s=0.3, target_timeout_s=2.0) as bridge:
        assert fake.wait_state("passive"), bridge.output()
        assert fake.call("stand_up").success
        assert fake.wait_state("standing"), bridge.output()
        good = C.NOMINAL_JOINT_POS + 0.1
        fake.target = good
        probe.spin_for(0.1)
        assert fake.call("walk").success
        assert fake.wait_state("walking"), bridge.output()
        bad = (C.NOMINAL_JOINT_POS - 0.2).tolist()
        nan_target = list(bad)
        nan_target[4] = math.nan
        names = list(C.JOINT_NAMES)
        # joint_targets has depth 1 (only the latest target matters), so a good target right after
        # a bad one could replace it unread: pause the good ones and space the bad ones out.
        fake.target = None
        bad_targets = [
            (names, nan_target),
            ([*names, "EXTRA_HAA"], [*bad, 0.0]),
            ([*names[:11], "FL_HIP"], bad),
        ]
        for bad_names, bad_position in bad_targets:
            fake.send_target(bad_names, bad_position)
            probe.spin_for(0.1)
        fake.target = good
        # Same for joint_states (best effort, depth 1): pause the good ones around the NaN ones.
        fake.sensors_on = False
        nan_state = JointState(name=names, position=[math.nan] * 12, velocity=[0.0] * 12)
        for _ in range(3):
            fake.joint_pub.publish(nan_state)
            probe.spin_for(0.05)
        fake.sensors_on = True
        expected = [
            "rejected joint_targets (1 so far): position: non-finite value for ['FR_HFE']",
            "rejected joint_targets (2 so far): expected 12 joint names, got 13",
            "rejected joint_targets (3 so far): unknown joint name(s) ['FL_HIP']",
            "rejected joint_states",
        ]
        assert probe.spin_until(lambda: all(line in bridge.output() for line in expected), 20.0), (
            bridge.output()
        )
        probe.spin_for(0.2)
        assert fake.states[-1] == "walking"  # good targets kept coming: one bad message is no fault
        commands = fake.commands()  # every one decodes, so every value is finite
        assert commands
        assert not any(np.allclose(c.q_ref[:4], bad[:4]) for c in commands)
        assert all(np.allclose(c.q_ref, good) for c in commands if np.all(c.kp == C.KP_NM_PER_RAD))


def test_bad_parameter_exits_once_with_a_reason(domain_id):
    with _start(domain_id, tilt_limit_rad=-1.0) as bridge:
        bridge.proc.wait(timeout=30)
        assert bridge.proc.returncode == 2
        assert "SafetyConfig.tilt_limit_rad must be finite and > 0" in bridge.output()
