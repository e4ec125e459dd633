"""Who may publish /joint_commands: the actuator's check of the ROS graph. ROS-free.

DDS Security (authenticated participants, signed permissions per enclave) would make the
DDS layer refuse a foreign writer. The Fast DDS of the ROS wheels is built without it:
a node started with ROS_SECURITY_ENABLE=true fails with "This Fast DDS version doesn't
have the security libraries. Please compile Fast DDS using the -DSECURITY=ON CMake option"
(docs/real_robot.md, "Trusted topics and actuator bounds"). And rclpy's MessageInfo carries
no publisher GID in Jazzy, so a message cannot be traced to its writer by name.

It does carry the sample's publication sequence number, which every DDS writer counts from 1
on its own. So the actuator binds to the one expected writer the graph shows (its endpoint
GID) and refuses a sample numbered no higher than the last one it accepted: that sample is
from another writer, typically one whose data arrived before its endpoint reached the graph
(measured: 1 of 4 `make stress` runs executed a hostile writer's first ~0.6 s that way before
this check). A new GID for the expected writer (the bridge restarted) starts the count over.
A writer that first publishes more samples than the bridge has is not caught by this; the
graph check refuses it once its endpoint is known.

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

# joint_commands samples an actuator's intake keeps between two takes (sim: a 4-5 ms physics
# chunk; hardware: a 1 ms cycle); the bridge sends 100-200 a second.
COMMAND_QUEUE_DEPTH = 10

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
        self._writer_gid: tuple = ()  # the expected publisher's endpoint GID, as the graph last showed it
        self._last_sequence: int | None = None  # the last accepted sample's number from that writer

    def check(self, publishers: Iterable, sequence_number: int | None = None) -> str:
        """`publishers`: the graph's publishers on joint_commands (objects with node_namespace,
        node_name and endpoint_gid, as rclpy's TopicEndpointInfo); `sequence_number`: the sample's
        publication sequence number (None: not known, only the graph is checked)."""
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
        return self._check_sequence(tuple(getattr(publishers[0], "endpoint_gid", ()) or ()), sequence_number)

    def _check_sequence(self, writer_gid: tuple, sequence_number: int | None) -> str:
        if writer_gid != self._writer_gid:
            self._writer_gid, self._last_sequence = writer_gid, None  # a new writer counts from 1
        if sequence_number is None:
            return ""
        if self._last_sequence is not None and sequence_number <= self._last_sequence:
            return (
                f"sample {sequence_number} after {self._last_sequence} of {self.expected_node}'s writer: "
                "from another writer on joint_commands, not yet in the graph"
            )
        self._last_sequence = sequence_number
        return ""
