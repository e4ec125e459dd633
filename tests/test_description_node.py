"""description_node latches the URDF with the real limits on robot_description."""

import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_harness import NodeProcess
from solo12_description import constants as C
from std_msgs.msg import String

pytestmark = pytest.mark.ros

LATCHED = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)


def test_late_subscriber_gets_the_urdf_with_real_limits(domain_id, probe):
    received = []
    with NodeProcess("solo12_description", "description_node", domain_id) as node:
        assert node.wait_for_output("published SOLO12 URDF", timeout_s=30.0), node.output()
        # Subscribing after the single publish: transient local must still deliver it.
        probe.node.create_subscription(String, "robot_description", received.append, LATCHED)
        assert probe.spin_until(lambda: received, timeout_s=10.0), "no URDF on robot_description"
        assert node.stop() == 0
    robot = ET.fromstring(received[0].data)
    limit = next(j for j in robot.findall("joint") if j.get("name") == "FL_KFE").find("limit")
    assert float(limit.get("upper")) == C.JOINT_UPPER_LIMITS[C.joint_index("FL_KFE")] == 3.1
    assert float(limit.get("effort")) == C.TORQUE_LIMIT_NM
    assert len(received) == 1  # published once


def test_missing_model_exits_1_with_the_fix():
    # A Python where example-robot-data is gone: both lookups patched to fail, then the node's main().
    code = (
        "import importlib.metadata as m\n"
        "from solo12_description import urdf_source\n"
        "def gone(name): raise m.PackageNotFoundError(name)\n"
        "urdf_source.importlib.metadata.distribution = gone\n"
        "urdf_source._share_from_ament_index = lambda: None\n"
        "from solo12_description.description_node import main\n"
        "main()\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert result.returncode == 1
    assert "Traceback" not in result.stderr
    lines = [line for line in (result.stdout + result.stderr).splitlines() if line.strip()]
    assert len(lines) == 1 and "pip install example-robot-data==6.0.0" in lines[0]
