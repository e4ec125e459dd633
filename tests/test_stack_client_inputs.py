"""What the operator's side believes of the topics: StackClient (demo, tests) and DriveObserver
(drive-check) keep only what can be a measurement and count the rest (issue 14, item 8)."""

import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Image
from solo12_description import constants as C
from solo12_sim.drive_observer import DriveObserver
from solo12_sim.stack_client import StackClient, largest_gap_ms
from solo12_terrain_classifier.height_map_msg import fill_height_map_image
from std_msgs.msg import String

pytestmark = pytest.mark.ros


def _odom(x: float, vx: float = 0.0, z: float = 0.24) -> Odometry:
    msg = Odometry()
    msg.pose.pose.position.x, msg.pose.pose.position.z = x, z
    msg.pose.pose.orientation.w = 1.0
    msg.twist.twist.linear.x = vx
    return msg


def _publish_until(probe, spin, pub, msg, done, timeout_s: float = 10.0) -> bool:
    """Publish msg every 50 ms, spinning the probe and the observer, until done() holds."""
    for _ in range(int(timeout_s / 0.05)):
        pub.publish(msg)
        probe.spin_for(0.01)
        spin(0.04)
        if done():
            return True
    return False


def test_stack_client_keeps_the_last_believable_value(domain_id, probe):
    node = probe.node
    odom_pub = node.create_publisher(Odometry, "odom", qos_profile_sensor_data)
    terrain_pub = node.create_publisher(String, "terrain_type", 1)
    map_pub = node.create_publisher(Image, "height_map", qos_profile_sensor_data)
    client = StackClient(domain_id, name="client_under_test", watch_commands=False)
    try:
        ignored = client.watch.ignored
        assert _publish_until(probe, client.spin_for, odom_pub, _odom(2.0), lambda: client.base.x_m == 2.0)
        for bad in (_odom(1e9), _odom(float("nan")), _odom(2.5, vx=float("nan")), _odom(2.5, vx=50.0)):
            seen = ignored.get("odom", 0)
            assert _publish_until(
                probe, client.spin_for, odom_pub, bad, lambda s=seen: ignored.get("odom", 0) > s
            )
        assert client.base.x_m == 2.0 and math.isfinite(client.base.vx_mps)

        assert _publish_until(
            probe,
            client.spin_for,
            terrain_pub,
            String(data="stairs"),
            lambda: client.terrain_class == "stairs",
        )
        spoof = String(data="flat+lava+" + "x" * 10_000)
        assert _publish_until(
            probe, client.spin_for, terrain_pub, spoof, lambda: ignored.get("terrain_type", 0) > 0
        )
        assert client.terrain_class == "stairs"

        good = fill_height_map_image(Image(), np.full(C.HEIGHT_MAP_SIZE, 0.05))
        assert _publish_until(
            probe, client.spin_for, map_pub, good, lambda: client.ground_height_m == pytest.approx(0.05)
        )
        padded = fill_height_map_image(Image(), np.zeros(C.HEIGHT_MAP_SIZE))
        padded.step = 100  # the classifier's decoder refuses it, so the client does as well
        spoofed = fill_height_map_image(Image(), np.full(C.HEIGHT_MAP_SIZE, 1e9))
        for bad in (padded, spoofed):
            seen = ignored.get("height_map", 0)
            assert _publish_until(
                probe, client.spin_for, map_pub, bad, lambda s=seen: ignored.get("height_map", 0) > s
            )
        assert client.ground_height_m == pytest.approx(0.05)
    finally:
        client.close()


def test_drive_observer_counts_what_it_does_not_believe(domain_id, probe):
    node = probe.node
    odom_pub = node.create_publisher(Odometry, "odom", qos_profile_sensor_data)
    cmd_pub = node.create_publisher(Twist, "cmd_vel", 10)
    diag_pub = node.create_publisher(DiagnosticArray, "diagnostics", 10)
    observer = DriveObserver(domain_id, name="observer_under_test")
    try:
        ignored = observer.ignored
        assert _publish_until(probe, observer.spin_for, odom_pub, _odom(1.0), lambda: len(observer.odom) > 0)
        assert _publish_until(
            probe, observer.spin_for, odom_pub, _odom(1e9), lambda: ignored.get("odom", 0) > 0
        )
        assert all(abs(x) < 10.0 for _, x, _ in observer.odom)
        nan_cmd = Twist()
        nan_cmd.linear.x = float("nan")
        assert _publish_until(
            probe, observer.spin_for, cmd_pub, nan_cmd, lambda: ignored.get("cmd_vel", 0) > 0
        )
        assert observer.cmd_vel == []
        for text in ("fast", "nan", "1e300"):
            status = DiagnosticStatus(name="sim", values=[KeyValue(key="real_time_factor", value=text)])
            seen = ignored.get("diagnostics", 0)
            assert _publish_until(
                probe,
                observer.spin_for,
                diag_pub,
                DiagnosticArray(status=[status]),
                lambda s=seen: ignored.get("diagnostics", 0) > s,
            )
        assert observer.rtf == []
    finally:
        observer.close()


def test_largest_gap_counts_the_edges_of_the_window():
    arrivals = [10.00, 10.01, 10.02, 10.40, 10.41]
    assert largest_gap_ms(arrivals, 10.0, 10.5) == pytest.approx(380.0)  # 10.02 -> 10.40
    assert largest_gap_ms(arrivals, 10.0, 11.5) == pytest.approx(1090.0)  # silent after 10.41
    assert np.isnan(largest_gap_ms(arrivals, 12.0, 13.0))
