"""Every process of the stack runs Fast DDS on loopback UDP only: no shared-memory transport."""

from __future__ import annotations

import os
from pathlib import Path

from ros_harness import NodeProcess, ProbeNode, ros_env
from sensor_msgs.msg import JointState
from solo12_node_kit.dds_environment import PROFILE_VARIABLE, loopback_profile_path, loopback_udp_environment
from solo12_node_kit.qos import topic_qos
from solo12_sim.stack_supervisor import ros_environment


def _fast_dds_shm_mappings(pid: int | str) -> list[str]:
    """The Fast DDS shared-memory segments (/dev/shm/fastrtps_*) a process has mapped."""
    maps = Path(f"/proc/{pid}/maps").read_text().splitlines()
    return [line for line in maps if "/dev/shm/fastrtps" in line]


def test_the_environment_names_the_installed_loopback_profile():
    users = {"FASTDDS_BUILTIN_TRANSPORTS": "SHM", "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    env = loopback_udp_environment(users)
    assert Path(env[PROFILE_VARIABLE]) == loopback_profile_path() and loopback_profile_path().is_file()
    assert "<address>127.0.0.1</address>" in loopback_profile_path().read_text()
    # LOCALHOST would make rmw_fastrtps put its own UDP + shared-memory transports back.
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET" and "FASTDDS_BUILTIN_TRANSPORTS" not in env
    assert env["RMW_IMPLEMENTATION"] == "rmw_fastrtps_cpp"
    assert ros_environment(5, base={})[PROFILE_VARIABLE] == str(loopback_profile_path())


def test_a_profile_of_the_users_own_is_kept():
    env = loopback_udp_environment({PROFILE_VARIABLE: "/etc/mine.xml"})
    assert env[PROFILE_VARIABLE] == "/etc/mine.xml" and env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    theirs = {PROFILE_VARIABLE: "/etc/mine.xml", "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}
    assert loopback_udp_environment(theirs)["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"


def test_a_node_talks_over_loopback_udp_and_maps_no_shared_memory(domain_id):
    # This test process runs under scripts/with_ros.sh, which sets the same profile.
    assert os.environ.get(PROFILE_VARIABLE) == ros_env(domain_id)[PROFILE_VARIABLE]
    probe = ProbeNode(domain_id)
    received: list[float] = []
    probe.node.create_subscription(
        JointState, "joint_states", lambda m: received.append(1.0), topic_qos("joint_states")
    )
    try:
        with NodeProcess("solo12_sim", "sim_node", domain_id) as sim:
            assert probe.spin_until(lambda: len(received) > 20, 60.0), sim.output()
            assert _fast_dds_shm_mappings(sim.proc.pid) == []
            assert _fast_dds_shm_mappings("self") == []
    finally:
        probe.close()
