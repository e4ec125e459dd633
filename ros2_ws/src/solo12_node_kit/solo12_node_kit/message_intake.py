"""A subscription no executor serves: its owner takes the newest sample, with its sequence number.

Why: an actuator tells the bridge's samples from another writer's by their publication
sequence numbers (solo12_pd_bridge.command_source), which rclpy hands only to a callback
that takes a MessageInfo, and rclpy's EventsExecutor (the one every node here spins) fails
on such a callback ("SystemError: null argument to internal routine", rclpy 7.1.5). So the
subscription lives on a small node of its own that is never added to an executor, and the
actuator's own loop takes from it when it is ready for a command (sim_node: each physics
chunk; hardware_node: each 1 kHz cycle). Taking is non-blocking.
"""

from __future__ import annotations

from typing import Generic, TypeVar

import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile

from solo12_node_kit.qos import observer_qos

MessageT = TypeVar("MessageT")


class MessageIntake(Generic[MessageT]):
    def __init__(
        self,
        context: rclpy.Context,
        node_name: str,
        namespace: str,
        msg_type: type[MessageT],
        topic: str,
        qos: QoSProfile,
    ) -> None:
        self.node = rclpy.create_node(
            node_name,
            namespace=namespace,
            context=context,
            start_parameter_services=False,
            enable_rosout=False,
        )
        self._subscription = self.node.create_subscription(msg_type, topic, _never_called, qos)

    @classmethod
    def for_node(
        cls, owner: Node, suffix: str, msg_type: type[MessageT], topic: str, depth: int
    ) -> MessageIntake[MessageT]:
        """An intake for `owner` on the contract topic `topic`, on a helper node named
        `<owner>_<suffix>` in its namespace. The reader queue is `depth` deep, on this side only
        (the writers keep the contract's): taken in batches, one writer's samples must not be
        overwritten by another's meanwhile."""
        return cls(
            owner.context,
            f"{owner.get_name()}_{suffix}",
            owner.get_namespace(),
            msg_type,
            topic,
            observer_qos(topic, depth),
        )

    def take(self) -> tuple[MessageT, int] | None:
        """The oldest waiting sample and its publication sequence number, or None."""
        subscription = self._subscription
        with subscription.handle:
            taken = subscription.handle.take_message(subscription.msg_type, subscription.raw)
        if taken is None:
            return None
        msg, info = taken
        return msg, int(info["publication_sequence_number"])

    def take_waiting(self, limit: int) -> list[tuple[MessageT, int]]:
        """Every waiting sample, oldest first, at most `limit` (the queue's depth)."""
        samples = []
        for _ in range(limit):
            taken = self.take()
            if taken is None:
                break
            samples.append(taken)
        return samples

    def destroy(self) -> None:
        self.node.destroy_node()


def _never_called(msg: object) -> None:  # no executor serves this subscription
    raise AssertionError("MessageIntake's subscription was added to an executor")
