"""heightmap_node: the synthetic height map the paper used on the real robot.

Loads a course (parameter `course`: a name from the package's courses/ folder
or a path to a course YAML file, default `flat`), takes the robot pose from
`odom` (nav_msgs/Odometry, best effort) and publishes `height_map`
(sensor_msgs/Image 32FC1, 33 rows x 21 columns, frame `base_yaw`, stamped with
the pose's stamp; docs/interfaces.md) at `rate_hz`. The sampling is
HeightMapSampler.sample_around on the odom quaternion (x y z w), the sampler and
yaw the training env uses.

Odometry older than `odom_timeout_s` (by arrival time), or none yet: no map is
published (a map for a pose we no longer know would be a lie) and a throttled
warning says why; publishing resumes with the next odometry. A non-finite pose
is dropped with a throttled error. Diagnostics at 1 Hz on `diagnostics`.
A course that does not load ends the node at start with the reason (exit 1).
"""

from __future__ import annotations

import math
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry
from rclpy.node import Node
from sensor_msgs.msg import Image
from solo12_node_kit.executor import run_node
from solo12_node_kit.params import declare_param
from solo12_node_kit.qos import topic_qos

from solo12_terrain_classifier.courses import load_course
from solo12_terrain_classifier.height_map_msg import HEIGHT_MAP_FRAME_ID, fill_height_map_image
from solo12_terrain_classifier.heightmap import HeightMapSampler

THROTTLE_S = 2.0


class HeightMapNode(Node):
    """Samples the course around the latest odometry pose and publishes it as an Image."""

    def __init__(self) -> None:
        super().__init__("heightmap_node")
        course_name = declare_param(
            self, "course", "flat", "course name (package courses/ folder) or path to a course YAML"
        )
        rate_hz = declare_param(self, "rate_hz", 50.0, "height map publish rate (Hz)")
        self._odom_timeout_s = declare_param(
            self, "odom_timeout_s", 0.2, "stop publishing when the last odom arrived longer ago than this (s)"
        )
        if not (math.isfinite(rate_hz) and rate_hz > 0.0):
            raise ValueError(f"rate_hz must be a positive number, got {rate_hz}")
        if not (math.isfinite(self._odom_timeout_s) and self._odom_timeout_s > 0.0):
            raise ValueError(f"odom_timeout_s must be a positive number, got {self._odom_timeout_s}")
        course = load_course(course_name)  # ValueError with the file and key on a bad course
        self._course_name = course.name
        self._sampler = HeightMapSampler(course.field)

        self._pose: tuple[np.ndarray, np.ndarray] | None = None  # base (1, 2) x y (m), (1, 4) quat xyzw
        self._pose_stamp = None
        self._pose_arrival_s = -math.inf  # time.monotonic() of the last usable odom
        self._published = 0
        self._skipped_stale = 0
        self._odom_rejected = 0
        self._sample_us_max = 0.0
        self._state = "waiting for odom"

        self._publisher = self.create_publisher(Image, "height_map", topic_qos("height_map"))
        self._diagnostics = self.create_publisher(DiagnosticArray, "diagnostics", topic_qos("diagnostics"))
        self.create_subscription(Odometry, "odom", self._on_odom, topic_qos("odom"))
        self.create_timer(1.0 / rate_hz, self._on_tick)
        self.create_timer(1.0, self._publish_diagnostics)
        self._image = Image()
        self._image.header.frame_id = HEIGHT_MAP_FRAME_ID
        size_x_m, size_y_m = course.field.size_m
        self.get_logger().info(
            f"course {course.name!r} ({size_x_m:.1f} m x {size_y_m:.1f} m), publishing "
            f"{self._publisher.topic_name} at {rate_hz:g} Hz from {self.resolve_topic_name('odom')}"
        )

    def _on_odom(self, msg: Odometry) -> None:
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        values = (p.x, p.y, q.x, q.y, q.z, q.w)
        if (
            not all(math.isfinite(v) for v in values)
            or (q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w) < 1e-12
        ):
            self._odom_rejected += 1
            self.get_logger().error(
                f"odom pose is not finite or has a zero quaternion: {values}; ignored",
                throttle_duration_sec=THROTTLE_S,
            )
            return
        self._pose = (np.array([[p.x, p.y]]), np.array([[q.x, q.y, q.z, q.w]]))
        self._pose_stamp = msg.header.stamp
        self._pose_arrival_s = time.monotonic()

    def _on_tick(self) -> None:
        if self._pose is None:
            self._state = "waiting for odom"
            self.get_logger().warning(
                "no odom received yet; not publishing height maps", throttle_duration_sec=THROTTLE_S
            )
            return
        age_s = time.monotonic() - self._pose_arrival_s
        if age_s > self._odom_timeout_s:
            self._skipped_stale += 1
            self._state = "odom stale"
            self.get_logger().warning(
                f"odom is {age_s:.2f} s old (> {self._odom_timeout_s:g} s); not publishing height maps",
                throttle_duration_sec=THROTTLE_S,
            )
            return
        base_xy, base_quat_xyzw = self._pose
        started = time.perf_counter()
        heights = self._sampler.sample_around(base_xy, base_quat_xyzw, quat_order="xyzw")[0]
        self._sample_us_max = max(self._sample_us_max, (time.perf_counter() - started) * 1e6)
        self._image.header.stamp = self._pose_stamp
        fill_height_map_image(self._image, heights)
        self._publisher.publish(self._image)
        self._published += 1
        self._state = "publishing"

    def _publish_diagnostics(self) -> None:
        status = DiagnosticStatus()
        status.name = f"{self.get_name()}: height map"
        status.hardware_id = "synthetic"
        status.level = DiagnosticStatus.OK if self._state == "publishing" else DiagnosticStatus.WARN
        status.message = self._state
        status.values = [
            KeyValue(key="course", value=self._course_name),
            KeyValue(key="maps_published", value=str(self._published)),
            KeyValue(key="ticks_skipped_stale_odom", value=str(self._skipped_stale)),
            KeyValue(key="odom_rejected", value=str(self._odom_rejected)),
            KeyValue(key="sample_us_max", value=f"{self._sample_us_max:.0f}"),
        ]
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg()
        array.status = [status]
        self._diagnostics.publish(array)
        self._sample_us_max = 0.0


def main(args: list[str] | None = None) -> None:
    run_node("heightmap_node", HeightMapNode, (ValueError,), args=args)


if __name__ == "__main__":
    main()
