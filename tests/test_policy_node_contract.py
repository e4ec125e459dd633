"""policy_node alone over real DDS, fed by the test: targets, stamps, rejections, refusals.

Uses a bundle of random weights of the right shape (save_bundle in a tmp dir), so it does not
need the trained policy. The test publishes joint_states, imu, odom and height_map at 200 Hz.
"""

import json
import math
import subprocess

import numpy as np
import pytest
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from ros_harness import NodeProcess, executable_path, ros_env
from sensor_msgs.msg import Image, Imu, JointState
from solo12_description import constants as C
from solo12_policy.bundle import save_bundle

pytestmark = pytest.mark.ros


@pytest.fixture(scope="module")
def random_bundle(tmp_path_factory):
    rng = np.random.default_rng(1)
    sizes = [741, 64, 12]
    layers = [(rng.normal(0, 0.05, (a, b)), np.zeros(b)) for a, b in zip(sizes[:-1], sizes[1:], strict=True)]
    return save_bundle(
        tmp_path_factory.mktemp("bundle") / "random",
        layers,
        metadata_extra={"task": "test"},
        action_clip=10.0,
    )


class FakeRobot:
    """Publishes the policy's inputs from the probe at 200 Hz; the joint-state content is settable."""

    def __init__(self, probe) -> None:
        from rclpy.qos import qos_profile_sensor_data

        node = probe.node
        self.joint_pub = node.create_publisher(JointState, "joint_states", qos_profile_sensor_data)
        self.imu_pub = node.create_publisher(Imu, "imu", qos_profile_sensor_data)
        self.odom_pub = node.create_publisher(Odometry, "odom", qos_profile_sensor_data)
        self.map_pub = node.create_publisher(Image, "height_map", qos_profile_sensor_data)
        self.cmd_pub = node.create_publisher(Twist, "cmd_vel", 10)
        self.names = list(C.JOINT_NAMES)
        self.position = C.NOMINAL_JOINT_POS.tolist()
        self.publish_map = True
        self.map_step = 21 * 4
        self.map_heights = np.zeros(C.HEIGHT_MAP_SIZE)
        self.odom_x = 0.0
        self.sent_stamps: list[tuple[int, int]] = []
        self.targets: list[JointState] = []
        node.create_subscription(JointState, "joint_targets", self.targets.append, 10)
        self.timer = node.create_timer(0.005, self.publish)
        self.node = node

    def publish(self) -> None:
        stamp = self.node.get_clock().now().to_msg()
        js = JointState(name=self.names, position=self.position, velocity=[0.0] * len(self.position))
        js.header.stamp = stamp
        self.joint_pub.publish(js)
        self.sent_stamps.append((stamp.sec, stamp.nanosec))
        imu = Imu()
        imu.orientation.w = 1.0
        self.imu_pub.publish(imu)
        odom = Odometry()
        odom.pose.pose.position.x = self.odom_x
        odom.pose.pose.position.z = 0.215
        odom.pose.pose.orientation.w = 1.0
        self.odom_pub.publish(odom)
        if self.publish_map:
            img = Image(height=33, width=21, encoding="32FC1", step=self.map_step)
            img.data = np.asarray(self.map_heights, dtype="<f4").tobytes()
            self.map_pub.publish(img)


def start_policy(domain_id, bundle, **params):
    return NodeProcess("solo12_policy", "policy_node", domain_id, params={"policy": str(bundle), **params})


def test_publishes_targets_with_the_joint_state_stamp(domain_id, probe, random_bundle):
    robot = FakeRobot(probe)
    with start_policy(domain_id, random_bundle) as node:
        assert probe.spin_until(lambda: len(robot.targets) >= 50, 30.0), node.output()
        msg = robot.targets[-1]
        assert list(msg.name) == list(C.JOINT_NAMES) and len(msg.position) == 12
        assert all(math.isfinite(v) for v in msg.position)
        assert (msg.header.stamp.sec, msg.header.stamp.nanosec) in set(robot.sent_stamps)
        # Targets stay within nominal +- 0.3 rad x |action| (random weights: |action| well below 10).
        assert np.all(np.abs(np.array(msg.position) - C.NOMINAL_JOINT_POS) < 3.0)
        assert node.stop() == 0, node.output()  # SIGINT while publishing: a clean exit


@pytest.mark.parametrize(
    "names, position, log_text",
    [
        (
            list(C.JOINT_NAMES),
            [float("nan")] + C.NOMINAL_JOINT_POS.tolist()[1:],
            "non-finite value for ['FL_HAA']",
        ),
        (["FL_HAA_WRONG"] + list(C.JOINT_NAMES[1:]), C.NOMINAL_JOINT_POS.tolist(), "unknown joint name"),
        (
            list(C.JOINT_NAMES) + ["EXTRA"],
            C.NOMINAL_JOINT_POS.tolist() + [0.0],
            "expected 12 joint names, got 13",
        ),
    ],
)
def test_bad_joint_states_stop_targets_and_good_ones_restart_them(
    domain_id, probe, random_bundle, names, position, log_text
):
    robot = FakeRobot(probe)
    with start_policy(domain_id, random_bundle) as node:
        assert probe.spin_until(lambda: len(robot.targets) >= 20, 30.0), node.output()
        robot.names, robot.position = names, position
        probe.spin_for(0.2)  # > 50 ms: the last good joint state is stale now
        count = len(robot.targets)
        probe.spin_for(0.5)
        assert len(robot.targets) == count, "targets published from bad or stale joint states"
        assert node.wait_for_output("rejected joint_states: ", 2.0)
        assert log_text in node.output()
        assert "no joint_targets published: stale input: joint_states" in node.output()
        robot.names, robot.position = list(C.JOINT_NAMES), C.NOMINAL_JOINT_POS.tolist()
        assert probe.spin_until(lambda: len(robot.targets) >= count + 20, 5.0), "no recovery on good input"
        assert all(all(math.isfinite(v) for v in m.position) for m in robot.targets)


def test_out_of_range_cmd_vel_is_clipped_and_logged(domain_id, probe, random_bundle):
    robot = FakeRobot(probe)
    with start_policy(domain_id, random_bundle) as node:
        assert probe.spin_until(lambda: len(robot.targets) >= 10, 30.0), node.output()
        cmd = Twist()
        cmd.linear.x = 7.0
        robot.cmd_pub.publish(cmd)
        nan_cmd = Twist()
        nan_cmd.angular.z = float("nan")
        probe.spin_for(0.1)
        robot.cmd_pub.publish(nan_cmd)
        assert node.wait_for_output("vx_mps=7.000->1.000", 3.0), node.output()
        assert node.wait_for_output("rejected cmd_vel: non-finite cmd_vel (yaw_rate_radps=nan)", 3.0)
        count = len(robot.targets)
        assert probe.spin_until(lambda: len(robot.targets) >= count + 20, 5.0)


def test_stale_height_map_warns_and_keeps_publishing(domain_id, probe, random_bundle):
    from diagnostic_msgs.msg import DiagnosticArray

    robot = FakeRobot(probe)
    robot.publish_map = False
    diagnostics: list[DiagnosticArray] = []
    probe.node.create_subscription(DiagnosticArray, "diagnostics", diagnostics.append, 10)
    with start_policy(domain_id, random_bundle) as node:
        assert probe.spin_until(lambda: len(robot.targets) >= 50, 30.0), node.output()
        assert node.wait_for_output("height_map stale (inf ms): flat ground under the base assumed", 3.0)
        assert probe.spin_until(
            lambda: any(d.status and "height_map stale" in d.status[0].message for d in diagnostics), 3.0
        )
        values = {kv.key: kv.value for kv in diagnostics[-1].status[0].values}
        assert values["height_map_age_ms"] == "inf" and int(values["height_map_fallback_ticks"]) > 0
        for key in (
            "inference_ms_median",
            "inference_ms_p99",
            "inference_ms_max",
            "period_err_ms_p99",
            "latency_ms_p99",
        ):
            assert math.isfinite(float(values[key])), key


def _diagnostic_values(diagnostics) -> dict[str, str]:
    return {kv.key: kv.value for kv in diagnostics[-1].status[0].values} if diagnostics else {}


@pytest.mark.parametrize(
    "spoof, log_text",
    [
        ({"map_step": 100}, "rejected height_map: height_map: step 100 bytes, expected 84 (no row padding)"),
        (
            {"map_heights": np.full(C.HEIGHT_MAP_SIZE, 1e9)},
            "rejected height_map: height_map: 693 heights beyond",
        ),
    ],
)
def test_a_height_map_the_codec_or_the_bounds_refuse_is_rejected_counted_and_the_fallback_used(
    domain_id, probe, random_bundle, spoof, log_text
):
    from diagnostic_msgs.msg import DiagnosticArray

    robot = FakeRobot(probe)
    diagnostics: list[DiagnosticArray] = []
    probe.node.create_subscription(DiagnosticArray, "diagnostics", diagnostics.append, 10)
    with start_policy(domain_id, random_bundle) as node:
        assert probe.spin_until(lambda: len(robot.targets) >= 20, 30.0), node.output()
        for key, value in spoof.items():
            setattr(robot, key, value)
        # Spinning the probe meanwhile: the fake robot publishes from its timer.
        assert probe.spin_until(lambda: log_text in node.output(), 5.0), node.output()
        # The last good map ages out: the flat-ground fallback, and targets keep coming.
        assert probe.spin_until(lambda: "height_map stale" in node.output(), 5.0), node.output()
        count = len(robot.targets)
        assert probe.spin_until(lambda: len(robot.targets) >= count + 20, 5.0)
        assert probe.spin_until(
            lambda: int(_diagnostic_values(diagnostics).get("rejected_height_map", 0)) > 10, 5.0
        )


def test_odom_far_beyond_any_course_is_rejected_and_stops_the_targets(domain_id, probe, random_bundle):
    robot = FakeRobot(probe)
    with start_policy(domain_id, random_bundle) as node:
        assert probe.spin_until(lambda: len(robot.targets) >= 20, 30.0), node.output()
        robot.odom_x = 1e9  # finite, so it passed before the bounds
        text = "rejected odom: odom: position (1e+09, 0, 0.215) m beyond"
        assert probe.spin_until(lambda: text in node.output(), 5.0), node.output()
        probe.spin_for(0.3)  # the last good odom is stale (> 0.1 s) by now
        count = len(robot.targets)
        # The withheld-targets warning is throttled (LOG_THROTTLE_S, 1 s) per call site: a start-up
        # "no joint_targets published" within the last second holds this one back, so wait past it.
        withheld = "no joint_targets published: stale input: odom"
        assert probe.spin_until(lambda: withheld in node.output(), 3.0), node.output()
        probe.spin_for(0.2)
        assert len(robot.targets) == count, "targets published from a rejected odom"
        robot.odom_x = 2.0
        assert probe.spin_until(lambda: len(robot.targets) >= count + 20, 5.0), "no recovery on good odom"


def _run_policy_node(domain_id: int, bundle_dir, *params: str) -> subprocess.CompletedProcess:
    exe = executable_path("solo12_policy", "policy_node")
    extra = [x for param in params for x in ("-p", param)]
    return subprocess.run(
        [str(exe), "--ros-args", "-p", f"policy:={bundle_dir}", *extra],
        env=ros_env(domain_id),
        capture_output=True,
        text=True,
        timeout=60,
    )


def _copy_bundle(src, dst):
    dst.mkdir()
    for f in src.iterdir():
        (dst / f.name).write_bytes(f.read_bytes())
    return dst


@pytest.mark.parametrize("damage", ["missing", "truncated_weights", "wrong_action_scale", "bad_json"])
def test_unusable_bundle_exits_1_with_one_line_reason(domain_id, random_bundle, tmp_path, damage):
    bundle = _copy_bundle(random_bundle, tmp_path / "b")
    expected = {
        "missing": "missing",
        "truncated_weights": "sha256 mismatch",
        "wrong_action_scale": "action.scale_rad is 0.5, this stack runs 0.3 rad",
        "bad_json": "is not valid JSON",
    }[damage]
    if damage == "missing":
        bundle = tmp_path / "nowhere"
    elif damage == "truncated_weights":
        data = (bundle / "policy.npz").read_bytes()
        (bundle / "policy.npz").write_bytes(data[: len(data) // 2])
    elif damage == "wrong_action_scale":
        meta = json.loads((bundle / "metadata.json").read_text())
        meta["action"]["scale_rad"] = 0.5
        (bundle / "metadata.json").write_text(json.dumps(meta))
    else:
        (bundle / "metadata.json").write_text("{ not json")
    result = _run_policy_node(domain_id, bundle)
    output = (result.stdout + result.stderr).strip()
    assert result.returncode == 1, output
    assert "Traceback" not in output
    lines = output.splitlines()
    assert len(lines) == 1 and "cannot run policy bundle" in lines[0] and expected in lines[0], output


@pytest.mark.parametrize("wait_ms", ["10.0", "-1.0"])
def test_a_joint_wait_of_a_period_or_negative_exits_1_with_one_line_reason(domain_id, random_bundle, wait_ms):
    result = _run_policy_node(domain_id, random_bundle, f"joint_wait_ms:={wait_ms}")
    output = (result.stdout + result.stderr).strip()
    assert result.returncode == 1 and "Traceback" not in output, output
    assert output.count("\n") == 0 and f"joint_wait_ms={float(wait_ms):g}: must be in [0, 10) ms" in output
