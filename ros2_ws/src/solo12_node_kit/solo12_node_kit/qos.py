"""The QoS of every topic of the contract (docs/interfaces.md, "Topics"), defined once.

Publishers and subscribers of a topic take `topic_qos(name)`, so the two ends always
match and a test (tests/test_node_kit_qos.py) holds this table to the docs' QoS column.

Why these: the sensor streams are best effort, depth 1, because only the newest sample
counts (every consumer keeps the latest and a 4 ms old joint state is worth nothing once
the next arrives), and a deeper queue would hand a consumer that fell behind a burst of
stale samples to work through first; commands and targets are reliable, depth 1 (the
newest, but never lost to a dropped packet); states are latched (transient local), so a
node that starts late still learns the current one; the operator streams (cmd_vel,
diagnostics) keep 10 so a short stall of the reader drops nothing.

An observer that counts every message (the stack client measuring a rate) subscribes
with `observer_qos(name, depth)`: deeper, with the same reliability and durability, so it
still matches the publisher.
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

SENSOR_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
COMMAND_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
STREAM_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
LATCHED_QOS = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
# Every change kept for a late subscriber (sim/base_contact: touches are events, not a state).
LATCHED_EVENTS_QOS = QoSProfile(
    depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)

TOPIC_QOS: dict[str, QoSProfile] = {
    "cmd_vel": STREAM_QOS,
    "joint_states": SENSOR_QOS,
    "imu": SENSOR_QOS,
    "odom": SENSOR_QOS,
    "height_map": SENSOR_QOS,
    "terrain_type": COMMAND_QOS,
    "joint_targets": COMMAND_QOS,
    "joint_commands": COMMAND_QOS,
    "pd_bridge/state": LATCHED_QOS,
    "hardware/state": LATCHED_QOS,
    "sim/state": LATCHED_QOS,
    "diagnostics": STREAM_QOS,
    "sim/base_contact": LATCHED_EVENTS_QOS,
    "robot_description": LATCHED_QOS,
}


def topic_qos(topic: str) -> QoSProfile:
    """The contract's QoS for `topic` (relative name, as in the docs); KeyError names the known ones."""
    try:
        return TOPIC_QOS[topic]
    except KeyError:
        raise KeyError(f"{topic!r} is not a topic of docs/interfaces.md: {sorted(TOPIC_QOS)}") from None


def observer_qos(topic: str, depth: int) -> QoSProfile:
    """`topic`'s QoS with a `depth` queue: for an observer that must see every message, not the newest."""
    contract = topic_qos(topic)
    return QoSProfile(depth=depth, reliability=contract.reliability, durability=contract.durability)
