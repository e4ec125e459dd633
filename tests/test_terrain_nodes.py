"""Contract tests over real DDS: heightmap_node and classifier_node started from the colcon install.

Needs `make setup` (the install holds the nodes). Each test has its own ROS_DOMAIN_ID.
"""

import math
import time

import numpy as np
import pytest

pytest.importorskip("rclpy")

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from ros_harness import NodeProcess  # noqa: E402
from sensor_msgs.msg import Image  # noqa: E402
from solo12_description.constants import HEIGHT_MAP_SIZE, HEIGHT_MAP_Y_M  # noqa: E402
from solo12_terrain_classifier.height_map_msg import (  # noqa: E402
    decode_height_map_image,
    fill_height_map_image,
)
from std_msgs.msg import String  # noqa: E402

pytestmark = pytest.mark.ros

BEST_EFFORT = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
PACKAGE = "solo12_terrain_classifier"

# Level ground, then one 0.1 m riser at x = 2.0 m (the stairs segment's first tread starts at
# its start), on a 0.05 m grid: vertex x = 1.95 m is at 0, x = 2.0 m at 0.1 m.
STEP_COURSE = """\
name: step_test
description: flat, then one 0.1 m step up at x = 2 m
width_m: 3.0
cell_size_m: 0.05
start_pose: {x_m: 1.0, y_m: 0.0, yaw_rad: 0.0}
goal: {x_m: 3.5, y_m: 0.0, radius_m: 0.3}
time_limit_s: 10.0
command: {vx_mps: 0.3, vy_mps: 0.0, yaw_rate_radps: 0.0}
segments:
  - {type: flat, length_m: 2.0}
  - {type: stairs, length_m: 2.0, step_height_m: 0.1, step_width_m: 1.0}
"""


def odometry(probe, x_m: float, y_m: float, yaw_rad: float) -> Odometry:
    msg = Odometry()
    msg.header.stamp = probe.node.get_clock().now().to_msg()
    msg.header.frame_id = "odom"
    msg.child_frame_id = "base_link"
    msg.pose.pose.position.x, msg.pose.pose.position.y = x_m, y_m
    msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = math.sin(yaw_rad / 2), math.cos(yaw_rad / 2)
    return msg


def drive_odom_until_map(probe, odom_pub, maps: list, pose: tuple[float, float, float], timeout_s: float):
    """Publish odom at ~50 Hz until a height map computed from *this* pose's stamp arrives."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        msg = odometry(probe, *pose)
        odom_pub.publish(msg)
        probe.spin_for(0.02)
        for image in maps:
            if image.header.stamp == msg.header.stamp:
                return image
    return None


def test_heightmap_node_puts_the_step_edge_in_the_right_cells(probe, domain_id, tmp_path):
    course = tmp_path / "step_test.yaml"
    course.write_text(STEP_COURSE)
    maps: list[Image] = []
    probe.node.create_subscription(Image, "height_map", maps.append, BEST_EFFORT)
    odom_pub = probe.node.create_publisher(Odometry, "odom", BEST_EFFORT)
    with NodeProcess(PACKAGE, "heightmap_node", domain_id, params={"course": str(course)}) as node:
        assert probe.spin_until(lambda: odom_pub.get_subscription_count() > 0, 20.0), node.output()

        # Base at x = 1.625 m, facing +x: row ix samples x = 1.625 - 0.8 + 0.05 ix, so rows
        # 0..22 (x <= 1.925) are level, row 23 (x = 1.975) is halfway up the riser (0.05 m),
        # rows 24..32 (x >= 2.025) are on the step (0.1 m); every column alike.
        image = drive_odom_until_map(probe, odom_pub, maps, (1.625, 0.0, 0.0), 10.0)
        assert image is not None, node.output()
        assert (image.header.frame_id, image.encoding, image.height, image.width) == (
            "base_yaw",
            "32FC1",
            33,
            21,
        )
        grid = decode_height_map_image(image).reshape(33, 21)
        expected_rows = np.array([0.0] * 23 + [0.05] + [0.1] * 9)
        np.testing.assert_allclose(grid, np.repeat(expected_rows[:, None], 21, axis=1), atol=1e-4)

        # Base at x = 2.025 m, yaw +90 deg (facing +y): column iy (y offset Y, left of the base)
        # lies at world x = 2.025 - Y, so columns with Y <= 0 (0..10) are on the step, column 11
        # (Y = 0.05, x = 1.975) halfway, columns 12..20 level; every row alike.
        image = drive_odom_until_map(probe, odom_pub, maps, (2.025, 0.0, math.pi / 2), 10.0)
        assert image is not None, node.output()
        grid = decode_height_map_image(image).reshape(33, 21)
        expected_cols = np.where(HEIGHT_MAP_Y_M <= 0.0, 0.1, 0.0)
        expected_cols[11] = 0.05
        np.testing.assert_allclose(grid, np.repeat(expected_cols[None, :], 33, axis=0), atol=1e-4)

        # Odom stops: after odom_timeout_s (0.2 s) no more maps, and a warning says why.
        probe.spin_for(0.5)
        maps.clear()
        probe.spin_for(1.0)
        assert maps == []
        assert node.wait_for_output("not publishing height maps", 5.0), node.output()
        # Odom returns: maps return.
        assert drive_odom_until_map(probe, odom_pub, maps, (1.625, 0.0, 0.0), 10.0) is not None
        assert node.alive()


def test_heightmap_node_refuses_an_unknown_course(domain_id):
    with NodeProcess(PACKAGE, "heightmap_node", domain_id, params={"course": "no_such_course"}) as node:
        assert node.proc.wait(timeout=20.0) == 1
        assert "unknown course 'no_such_course'" in node.output()


def height_map_image(probe, grid: np.ndarray, age_s: float = 0.0) -> Image:
    msg = fill_height_map_image(Image(), grid.reshape(HEIGHT_MAP_SIZE))
    stamp_ns = probe.node.get_clock().now().nanoseconds - int(age_s * 1e9)
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    msg.header.frame_id = "base_yaw"
    return msg


def trench_grid() -> np.ndarray:
    # 0.36 m corridor between 0.8 m walls, 1 m above the odom origin.
    return np.repeat(np.where(np.abs(HEIGHT_MAP_Y_M) < 0.18, 1.0, 1.8)[None, :], 33, axis=0)


def publish_until_answer(probe, pub, make_msg, answers: list, timeout_s: float) -> float | None:
    """Publish a fresh map every 50 ms until an answer arrives; seconds from the last publish."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        answers.clear()
        pub.publish(make_msg())
        sent = time.perf_counter()
        if probe.spin_until(lambda: bool(answers), 0.05):
            return time.perf_counter() - sent
    return None


@pytest.mark.parametrize("kind", ["rule", "learned"])
def test_classifier_node_labels_a_trench(probe, domain_id, kind):
    answers: list[str] = []
    probe.node.create_subscription(String, "terrain_type", lambda m: answers.append(m.data), RELIABLE)
    pub = probe.node.create_publisher(Image, "height_map", BEST_EFFORT)
    with NodeProcess(PACKAGE, "classifier_node", domain_id, params={"kind": kind}) as node:
        assert probe.spin_until(lambda: pub.get_subscription_count() > 0, 20.0), node.output()
        latency_s = publish_until_answer(
            probe, pub, lambda: height_map_image(probe, trench_grid()), answers, 10.0
        )
        assert latency_s is not None, node.output()
        assert answers[0] == "trench"
        print(f"{kind} classifier_node: height_map -> terrain_type latency {latency_s * 1e3:.1f} ms")


def test_classifier_node_rejects_bad_maps_and_recovers(probe, domain_id):
    answers: list[str] = []
    diagnostics: list[DiagnosticArray] = []
    probe.node.create_subscription(String, "terrain_type", lambda m: answers.append(m.data), RELIABLE)
    probe.node.create_subscription(DiagnosticArray, "diagnostics", diagnostics.append, RELIABLE)
    pub = probe.node.create_publisher(Image, "height_map", BEST_EFFORT)

    def wrong_encoding() -> Image:
        msg = height_map_image(probe, trench_grid())
        msg.encoding = "mono8"
        return msg

    def wrong_size() -> Image:
        msg = height_map_image(probe, trench_grid())
        msg.height, msg.width = 21, 33
        return msg

    def short_data() -> Image:
        msg = height_map_image(probe, trench_grid())
        msg.data = msg.data[:-4]
        return msg

    def with_nan() -> Image:
        grid = trench_grid()
        grid[3, 4] = np.nan
        return height_map_image(probe, grid)

    def stale() -> Image:
        return height_map_image(probe, trench_grid(), age_s=2.0)

    bad_inputs = [
        (wrong_encoding, "encoding 'mono8'"),
        (wrong_size, "size 21 rows x 33 columns"),
        (short_data, "2768 data bytes"),
        (with_nan, "1 non-finite heights"),
        (stale, "stale: stamp is 2."),
    ]
    with NodeProcess(PACKAGE, "classifier_node", domain_id, params={"kind": "rule"}) as node:
        assert probe.spin_until(lambda: pub.get_subscription_count() > 0, 20.0), node.output()
        for make_bad, reason in bad_inputs:
            for _ in range(10):
                pub.publish(make_bad())
                probe.spin_for(0.05)
            probe.spin_for(0.2)
            assert answers == [], f"{reason}: got {answers}"
            assert node.wait_for_output(reason, 5.0), node.output()
            assert node.alive()
        # Good input again: answered again.
        latency_s = publish_until_answer(
            probe, pub, lambda: height_map_image(probe, trench_grid()), answers, 10.0
        )
        assert latency_s is not None and answers[0] == "trench", node.output()

        # Diagnostics (1 Hz) count the rejections.
        def rejected_count() -> int:
            for array in reversed(diagnostics):
                for status in array.status:
                    values = {kv.key: kv.value for kv in status.values}
                    if status.name.startswith("classifier_node") and "maps_rejected" in values:
                        return int(values["maps_rejected"])
            return -1

        assert probe.spin_until(lambda: rejected_count() >= len(bad_inputs), 5.0), rejected_count()


def test_classifier_node_refuses_a_bad_kind_or_weights(domain_id, tmp_path):
    with NodeProcess(PACKAGE, "classifier_node", domain_id, params={"kind": "cnn"}) as node:
        assert node.proc.wait(timeout=20.0) == 1
        assert "unknown terrain classifier kind 'cnn'" in node.output()
    missing = tmp_path / "missing.npz"
    with NodeProcess(
        PACKAGE, "classifier_node", domain_id, params={"kind": "learned", "weights_path": str(missing)}
    ) as node:
        assert node.proc.wait(timeout=20.0) == 1
        assert "weights not found" in node.output()
