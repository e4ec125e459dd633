"""classifier_node: height_map in, terrain_type out.

Subscribes `height_map` (sensor_msgs/Image 32FC1 33 x 21, best effort;
docs/interfaces.md) and publishes, for every valid map, the class name on
`terrain_type` (std_msgs/String, reliable, depth 1). Parameter `kind` picks
the classifier (`rule` or `learned`, classifier.make_classifier);
`weights_path` overrides the shipped learned weights.

A malformed map (wrong encoding, size or step, non-finite heights) or a stale
one (stamp older than `max_age_s` on this node's clock) is dropped with an
error naming the reason (throttled per kind of reason) and no classification; the node keeps
running and answers the next good map. Diagnostics at 1 Hz on `diagnostics`:
counts, the last rejection, the last class and the inference time.
A bad `kind` or weights file ends the node at start with the reason (exit 1).
"""

from __future__ import annotations

import math
import re
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rclpy.time import Time
from sensor_msgs.msg import Image
from solo12_node_kit.executor import run_node
from solo12_node_kit.params import declare_param
from solo12_node_kit.qos import topic_qos
from std_msgs.msg import String

from solo12_terrain_classifier.classes import TERRAIN_CLASSES
from solo12_terrain_classifier.classifier import make_classifier
from solo12_terrain_classifier.height_map_msg import HeightMapMessageError, decode_height_map_image

THROTTLE_S = 1.0


class ClassifierNode(Node):
    """Classifies each valid height map and publishes the class name."""

    def __init__(self) -> None:
        super().__init__("classifier_node")
        kind = declare_param(self, "kind", "rule", "terrain classifier: rule | learned")
        weights = declare_param(
            self, "weights_path", "", "learned classifier weights (.npz); empty: the shipped weights"
        )
        self._max_age_s = declare_param(
            self, "max_age_s", 0.5, "drop height maps whose stamp is older than this (s); 0 disables"
        )
        if not (math.isfinite(self._max_age_s) and self._max_age_s >= 0.0):
            raise ValueError(f"max_age_s must be >= 0, got {self._max_age_s}")
        # ValueError / FileNotFoundError with the reason on a bad kind or weights file.
        self._classifier = make_classifier(kind, weights or None)
        self._kind = kind

        self._received = 0
        self._classified = 0
        self._rejected = 0
        self._last_rejection = ""
        self._last_logged_s: dict[str, float] = {}
        self._last_class = ""
        self._inference_us_sum = 0.0
        self._inference_us_max = 0.0
        self._inferences_in_period = 0

        self._publisher = self.create_publisher(String, "terrain_type", topic_qos("terrain_type"))
        self._diagnostics = self.create_publisher(DiagnosticArray, "diagnostics", topic_qos("diagnostics"))
        self.create_subscription(Image, "height_map", self._on_height_map, topic_qos("height_map"))
        self.create_timer(1.0, self._publish_diagnostics)
        self.get_logger().info(
            f"{kind} classifier: {self.resolve_topic_name('height_map')} -> {self._publisher.topic_name}"
        )

    def _reject(self, reason: str) -> None:
        self._rejected += 1
        self._last_rejection = reason
        # Throttled per kind of reason (numbers stripped), so a flood of one fault does not
        # hide the first report of another.
        reason_kind = re.sub(r"[-+0-9.e]+", "#", reason)
        now = time.monotonic()
        if now - self._last_logged_s.get(reason_kind, -math.inf) >= THROTTLE_S:
            self._last_logged_s[reason_kind] = now
            self.get_logger().error(f"height map rejected: {reason}")

    def _on_height_map(self, msg: Image) -> None:
        self._received += 1
        try:
            heights = decode_height_map_image(msg)
        except HeightMapMessageError as error:
            self._reject(str(error))
            return
        if self._max_age_s > 0.0:
            age_s = (self.get_clock().now() - Time.from_msg(msg.header.stamp)).nanoseconds * 1e-9
            if age_s > self._max_age_s:
                self._reject(f"stale: stamp is {age_s:.3f} s old (> {self._max_age_s:g} s)")
                return
        started = time.perf_counter()
        class_id = int(self._classifier.classify(heights[None, :])[0])
        elapsed_us = (time.perf_counter() - started) * 1e6
        self._inference_us_sum += elapsed_us
        self._inference_us_max = max(self._inference_us_max, elapsed_us)
        self._inferences_in_period += 1
        self._last_class = TERRAIN_CLASSES[class_id]
        self._publisher.publish(String(data=self._last_class))
        self._classified += 1

    def _publish_diagnostics(self) -> None:
        status = DiagnosticStatus()
        status.name = f"{self.get_name()}: terrain classifier"
        status.hardware_id = self._kind
        if self._inferences_in_period:
            status.level, status.message = DiagnosticStatus.OK, f"classifying ({self._last_class})"
        elif self._last_rejection:
            status.level, status.message = (
                DiagnosticStatus.ERROR,
                f"no valid height map: {self._last_rejection}",
            )
        else:
            status.level, status.message = DiagnosticStatus.WARN, "no height map received"
        mean_us = self._inference_us_sum / self._inferences_in_period if self._inferences_in_period else 0.0
        status.values = [
            KeyValue(key="kind", value=self._kind),
            KeyValue(key="maps_received", value=str(self._received)),
            KeyValue(key="maps_classified", value=str(self._classified)),
            KeyValue(key="maps_rejected", value=str(self._rejected)),
            KeyValue(key="last_rejection", value=self._last_rejection),
            KeyValue(key="last_class", value=self._last_class),
            KeyValue(key="classified_per_s", value=str(self._inferences_in_period)),
            KeyValue(key="inference_us_mean", value=f"{mean_us:.0f}"),
            KeyValue(key="inference_us_max", value=f"{self._inference_us_max:.0f}"),
        ]
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg()
        array.status = [status]
        self._diagnostics.publish(array)
        self._inference_us_sum = self._inference_us_max = 0.0
        self._inferences_in_period = 0


def main(args: list[str] | None = None) -> None:
    run_node("classifier_node", ClassifierNode, (ValueError, FileNotFoundError), args=args)


if __name__ == "__main__":
    main()
