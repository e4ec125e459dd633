"""hardware_node from the colcon install: clear error without a robot; topic contract on PyBullet."""

from __future__ import annotations

import time

import numpy as np
import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_harness import NodeProcess
from sensor_msgs.msg import Imu, JointState
from solo12_description import constants as C
from solo12_hardware.hardware_config import default_config_path
from solo12_pd_bridge import joint_command_codec as codec
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

pytestmark = pytest.mark.ros

BEST_EFFORT = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
LATCHED = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)


def write_config(tmp_path, **robot_or_watchdog) -> str:
    data = yaml.safe_load(default_config_path().read_text())
    for key, value in robot_or_watchdog.items():
        section = "watchdogs" if key.endswith("timeout_s") else "robot"
        data[section][key] = value
    path = tmp_path / "hw.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)


def exit_line(proc: NodeProcess, timeout_s: float) -> tuple[int | None, str]:
    try:
        rc = proc.proc.wait(timeout=timeout_s)
    except Exception:
        rc = None
    lines = [line for line in proc.output().splitlines() if line.strip()]
    return rc, (lines[-1] if lines else "")


def test_no_robot_fails_within_5_s_with_the_reason_and_the_fix(domain_id, tmp_path):
    config = write_config(tmp_path, interface="enxsolo12none")
    started = time.monotonic()
    with NodeProcess("solo12_hardware", "hardware_node", domain_id, params={"config": config}) as proc:
        rc, line = exit_line(proc, 5.0)
        elapsed_s = time.monotonic() - started
    assert rc == 1, f"expected exit code 1 within 5 s, got {rc} after {elapsed_s:.1f} s: {proc.output()}"
    assert line.startswith("hardware_node: interface enxsolo12none does not exist")
    assert f"set robot.interface in {config}" in line
    assert "Traceback" not in proc.output()


def test_shipped_config_on_a_machine_without_the_robot_exits_with_one_line(domain_id):
    with NodeProcess("solo12_hardware", "hardware_node", domain_id) as proc:
        rc, line = exit_line(proc, 5.0)
    assert rc == 1, proc.output()
    assert line.startswith("hardware_node: ") and "robot.interface" in line
    assert "Traceback" not in proc.output()


def test_unknown_adapter_is_refused(domain_id):
    with NodeProcess("solo12_hardware", "hardware_node", domain_id, params={"adapter": "gazebo"}) as proc:
        rc, line = exit_line(proc, 5.0)
    assert rc == 1 and "adapter='gazebo': expected one of ('odri', 'pybullet')" in line


def test_pybullet_adapter_topics_commands_and_command_timeout(domain_id, probe, tmp_path):
    # Timeout relaxed to 1 s so a busy machine cannot trip it (a 301 ms gap in this test's own
    # 10 ms publisher was seen under load); the 50 ms figure is unit-tested.
    config = write_config(tmp_path, command_timeout_s=1.0)
    node = probe.node
    got: dict[str, list] = {"joint_states": [], "imu": [], "odom": [], "state": [], "diag": []}
    node.create_subscription(JointState, "joint_states", got["joint_states"].append, BEST_EFFORT)
    node.create_subscription(Imu, "imu", got["imu"].append, BEST_EFFORT)
    node.create_subscription(Odometry, "odom", got["odom"].append, BEST_EFFORT)
    node.create_subscription(String, "hardware/state", lambda m: got["state"].append(m.data), LATCHED)
    node.create_subscription(DiagnosticArray, "diagnostics", got["diag"].append, 10)
    command_pub = node.create_publisher(JointTrajectory, "joint_commands", 1)
    hold = codec.JointCommand.position(
        C.NOMINAL_JOINT_POS, C.STANDUP_KP_NM_PER_RAD, C.STANDUP_KD_NM_S_PER_RAD
    )
    sending = {"on": False}
    node.create_timer(0.01, lambda: sending["on"] and command_pub.publish(codec.encode(hold)))

    # The probe stands in for the bridge (command_source: only its node's commands are executed).
    params = {"adapter": "pybullet", "config": config, "command_publisher": "test_probe"}
    with NodeProcess("solo12_hardware", "hardware_node", domain_id, params=params) as proc:
        assert probe.spin_until(lambda: got["odom"] and got["imu"] and got["state"], 30.0), proc.output()
        assert got["state"][-1] == "passive"  # calibrated, no command yet
        joints = got["joint_states"][-1]
        assert tuple(joints.name) == C.JOINT_NAMES and len(joints.effort) == 12
        assert got["imu"][-1].header.frame_id == "base_link"
        odom = got["odom"][-1]
        assert (odom.header.frame_id, odom.child_frame_id) == ("odom", "base_link")

        sending["on"] = True
        assert probe.spin_until(lambda: got["state"][-1] == "active", 10.0), proc.output()
        probe.spin_for(1.5)  # stand on the hold command
        assert got["state"][-1] == "active", proc.output()
        # Joint readings come back through the mapping: the held pose, to within what Kp 5 lets sag.
        # Median over the 12 joints: the robot drops passive from its spawn height first, and a leg
        # can end trapped under the body (seen once: one joint 0.88 rad off); a mapping or polarity
        # error moves most joints by radians (single-motor mapping: tests/test_hardware_loop.py).
        q = np.array(got["joint_states"][-1].position)
        assert np.median(np.abs(q - C.NOMINAL_JOINT_POS)) < 0.15
        assert got["odom"][-1].pose.pose.position.z > 0.12

        sending["on"] = False
        assert probe.spin_until(lambda: got["state"][-1] == "safety", 5.0), proc.output()
        assert probe.spin_until(
            lambda: any("no joint_commands" in s.message for d in got["diag"] for s in d.status), 3.0
        )
        assert proc.alive()


def test_pd_bridge_stands_the_robot_up_through_hardware_node(domain_id, probe, tmp_path):
    """The bridge drives hardware_node exactly as it drives sim_node: stand_up, then damp."""
    from std_srvs.srv import Trigger

    config = write_config(tmp_path, command_timeout_s=1.0)
    node = probe.node
    odom: list[Odometry] = []
    bridge: list[str] = []
    node.create_subscription(Odometry, "odom", odom.append, BEST_EFFORT)
    node.create_subscription(String, "pd_bridge/state", lambda m: bridge.append(m.data), LATCHED)
    clients = {name: node.create_client(Trigger, f"pd_bridge/{name}") for name in ("stand_up", "damp")}

    def call(name: str) -> bool:
        client = clients[name]
        assert probe.spin_until(client.service_is_ready, 20.0)
        future = client.call_async(Trigger.Request())
        assert probe.spin_until(future.done, 10.0)
        return future.result().success

    relaxed = {"joint_state_timeout_s": 0.5, "imu_timeout_s": 0.5}
    hw_params = {"adapter": "pybullet", "config": config}
    with (
        NodeProcess("solo12_hardware", "hardware_node", domain_id, params=hw_params) as hardware,
        NodeProcess("solo12_pd_bridge", "pd_bridge_node", domain_id, params=relaxed) as bridge_node,
    ):
        assert probe.spin_until(lambda: odom and bridge, 30.0), hardware.output() + bridge_node.output()
        probe.spin_for(1.0)  # passive: the robot has dropped onto the ground
        lying_m = odom[-1].pose.pose.position.z
        assert call("stand_up"), bridge_node.output()
        assert probe.spin_until(lambda: bridge[-1] == "standing", 15.0), bridge_node.output()
        probe.spin_for(1.0)
        standing_m = odom[-1].pose.pose.position.z
        assert lying_m < 0.08 and standing_m > 0.15, (lying_m, standing_m)  # nominal 0.215, Kp 5 sags
        assert call("damp")
        probe.spin_for(2.0)
        assert odom[-1].pose.pose.position.z < standing_m - 0.03  # damping lets it sink
        assert hardware.alive() and bridge_node.alive()
