"""Who may publish /joint_commands: the actuator's check of the ROS graph. ROS-free.

DDS Security (authenticated participants, signed permissions per enclave) would make the
DDS layer refuse a foreign writer. The Fast DDS of the ROS wheels is built without it:
a node started with ROS_SECURITY_ENABLE=true fails with "This Fast DDS version doesn't
have the security libraries. Please compile Fast DDS using the -DSECURITY=ON CMake option"
(docs/real_robot.md, "Trusted topics and actuator bounds"). And rclpy's MessageInfo carries
no publisher GID in Jazzy, so a message cannot be traced to its writer either.

What is left is the graph: every publisher on joint_commands, with the node it belongs to,
is known to each participant through discovery. CommandSource.check(publishers) is run by
the actuator (sim_node, hardware_node) on every command it receives, with the publishers
the graph lists at that moment (rclpy's get_publishers_info_by_topic, ~70 us), and refuses
the command unless exactly one publisher exists and it belongs to the expected node
(`command_publisher`, the bridge: /pd_bridge). So while a foreign publisher exists, the
bridge's commands are refused too: the actuator keeps its last accepted command and its
command watchdog latches damping (the robot sinks, safely) instead of executing a mix of
two senders. A publisher whose node is not yet known (discovery still under way: the
endpoint is seen before its node's announcement, ~0.1 s at the bridge's start) is refused too.

What it protects against: a second process publishing joint_commands by mistake or on
purpose under any other node name (a test tool, `ros2 topic pub`, a stray stack on the same
domain), and a second node calling itself pd_bridge beside the real one. What it does not:
node names are not authenticated, so a process that names its node pd_bridge while the real
bridge is not running is accepted; one that publishes before its endpoint reaches the
actuator's graph may get its first messages through; a participant that writes raw DDS
without announcing a node is refused (no node) but nothing stops it from announcing one.
Against a hostile process on the robot's network only DDS Security (a Fast DDS built with
-DSECURITY=ON) or keeping it off the network (own ROS_DOMAIN_ID, localhost discovery)
helps.
"""

from __future__ import annotations

from collections.abc import Iterable

# What the graph (rmw_dds_common) names a publisher's node before that node's announcement
# (ros_discovery_info) arrived: the bridge's own first ~0.1 s of commands, or a newcomer's.
UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"


def qualified_name(namespace: str, name: str) -> str:
    """'/ns/name' from a node's namespace and name ('/', 'pd_bridge' -> '/pd_bridge')."""
    return f"{namespace.rstrip('/')}/{name}"


def resolve_node_name(expected: str, own_namespace: str) -> str:
    """The fully qualified node name a `command_publisher` parameter means: a relative name
    is in the actuator's own namespace, as topic names are; '' stays '' (check off)."""
    if not expected or expected.startswith("/"):
        return expected
    return qualified_name(own_namespace, expected)


class CommandSource:
    """`check(publishers)`: '' if the command may come from the graph's publishers, else why not."""

    def __init__(self, expected_node: str) -> None:
        self.expected_node = expected_node  # fully qualified ('/pd_bridge'); '' accepts any publisher

    def check(self, publishers: Iterable) -> str:
        """`publishers`: the graph's publishers on joint_commands (objects with node_namespace and
        node_name, as rclpy's TopicEndpointInfo)."""
        if not self.expected_node:
            return ""
        publishers = list(publishers)
        if not publishers:
            return "no publisher on joint_commands in the graph yet (discovery under way)"
        if any(p.node_name == UNKNOWN_NODE for p in publishers):
            return "a publisher on joint_commands of a node not yet known (discovery under way)"
        names = [qualified_name(p.node_namespace, p.node_name) for p in publishers]
        foreign = sorted({n for n in names if n != self.expected_node})
        if foreign:
            return (
                f"foreign publisher on joint_commands: {', '.join(foreign)} "
                f"(only {self.expected_node} may publish it)"
            )
        if len(names) > 1:
            return f"{len(names)} publishers on joint_commands named {self.expected_node} (expected one)"
        return ""
