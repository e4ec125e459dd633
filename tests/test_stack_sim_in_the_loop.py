"""Sim-in-the-loop: the five nodes from the colcon install, PyBullet, the shipped flat policy.

Each test starts its own stack on its own ROS_DOMAIN_ID (stack_session, the same helper as
`make demo` and `make bench-loop`), drives /cmd_vel from the test and watches odom, the bridge
state, joint_commands (every one must be finite) and the node logs. Every node is ended by
the session (SIGINT, then SIGKILL). No wall-clock assertions: thresholds are on distances,
speeds, angles and states, measured over windows long enough for a loaded machine; the walk and
the turn are timed by sim_node's simulated clock (stack_harness.SimulatedHold), which skips the
time a host stall made it drop.
"""

from __future__ import annotations

import math
import time

import pytest
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState
from solo12_description import constants as C
from solo12_sim.stack_session import StackSession
from stack_harness import SHIPPED_POLICY, SimulatedHold, ground_distance_m, hold, walking

pytestmark = [pytest.mark.ros, pytest.mark.slow]


@pytest.fixture
def walking_stack(domain_id, tmp_path):
    """The stack standing, then walking (bridge `walking`), with a zero command."""
    with walking(StackSession(tmp_path / "logs", domain_id=domain_id, policy_dir=str(SHIPPED_POLICY))) as s:
        yield s


def upright(session: StackSession) -> bool:
    """Not fallen: tilt under 0.5 rad and the base above 9 cm (lying on its belly it is lower)."""
    c = session.require_client()
    return abs(c.base.roll_rad) < 0.5 and abs(c.base.pitch_rad) < 0.5 and c.height_above_ground_m() > 0.09


def mean_speed_mps(session: StackSession, sim_seconds: float, cmd=(0.0, 0.0, 0.0)) -> float:
    """Ground-plane speed from odom positions, averaged over `sim_seconds` of simulated time (a
    host stall makes sim_node drop time, so a wall-clock window would under-read the speed)."""
    distance_m, held_s = ground_distance_m(session, cmd, sim_seconds)
    return distance_m / held_s


def log_of(session: StackSession, label: str) -> str:
    return session.supervisor[label].output()


def test_walk_forward_and_stop(walking_stack):
    s = walking_stack
    c = s.require_client()
    # Progress in the robot's own frame: a forward command moves the body along its heading,
    # which may itself wander a little (yaw-rate tracking error), so world y is no measure.
    forward_m = lateral_m = 0.0
    last = c.base
    for _ in SimulatedHold(s, (0.4, 0.0, 0.0), 6.0).ticks():  # 0.4 m/s for 6 simulated s is 2.4 m
        now = c.base
        dx, dy = now.x_m - last.x_m, now.y_m - last.y_m
        forward_m += dx * math.cos(now.yaw_rad) + dy * math.sin(now.yaw_rad)
        lateral_m += -dx * math.sin(now.yaw_rad) + dy * math.cos(now.yaw_rad)
        last = now
    # The first second is acceleration: ask for at least 1.5 m forward, and mostly forward.
    assert forward_m > 1.5 and upright(s), (forward_m, c.base, log_of(s, "pd_bridge_node")[-500:])
    assert abs(lateral_m) < 0.25 * forward_m, f"{lateral_m:.2f} m sideways for {forward_m:.2f} m forward"
    hold(s, (0.0, 0.0, 0.0), 1.5)  # decelerate
    assert mean_speed_mps(s, 2.0) < 0.1  # stopped: under 20 cm in 2 simulated s
    assert upright(s) and c.bridge_state == "walking"


def test_yaw_in_place(walking_stack):
    s = walking_stack
    c = s.require_client()
    x0, y0, yaw0 = c.base.x_m, c.base.y_m, c.base.yaw_rad
    turned = 0.0
    last = yaw0
    for _ in SimulatedHold(s, (0.0, 0.0, 0.5), 6.0).ticks():  # 0.5 rad/s for 6 simulated s: 3 rad
        turned += math.remainder(c.base.yaw_rad - last, math.tau)
        last = c.base.yaw_rad
    drift_m = math.hypot(c.base.x_m - x0, c.base.y_m - y0)
    print(f"yaw in place: turned {turned:.2f} rad of 3.0, drifted {drift_m:.2f} m")
    # A third of the command: beside a 2-thread training run the flat policy turned 2.88 rad
    # here (2026-12-22), but one full-suite run (load ~8 on 2 cores) left it at 1.4 rad. A broken
    # yaw path turns ~0 or the wrong way.
    assert turned > 1.0, f"turned {turned:.2f} rad of 3.0"
    assert drift_m < 0.6  # in place: drifts less than 0.6 m
    assert upright(s)


def test_cmd_vel_silence_stops_the_robot(walking_stack):
    s = walking_stack
    c = s.require_client()
    hold(s, (0.4, 0.0, 0.0), 3.0)
    walking_mps = mean_speed_mps(s, 1.0, (0.4, 0.0, 0.0))
    print(f"cmd_vel 0.4 m/s: {walking_mps:.2f} m/s over 1 simulated s")
    assert walking_mps > 0.15  # walking
    c.spin_for(2.0)  # silence: the policy zeroes the command 0.5 s after the last message
    x0, y0 = c.base.x_m, c.base.y_m
    c.spin_for(2.0)
    assert math.hypot(c.base.x_m - x0, c.base.y_m - y0) < 0.2, "still walking 2 s into cmd_vel silence"
    assert upright(s)


def test_killing_policy_node_damps_the_bridge(walking_stack):
    s = walking_stack
    c = s.require_client()
    hold(s, (0.3, 0.0, 0.0), 2.0)
    killed_at = time.monotonic()
    s.supervisor["policy_node"].kill()
    assert c.spin_until(lambda: c.bridge_state == "damping", 3.0), c.bridge_state
    damping_at = next(t for t, state in c.watch.bridge_states if state == "damping" and t >= killed_at)
    print(f"policy_node killed -> bridge damping after {1e3 * (damping_at - killed_at):.0f} ms")
    assert "walking -> damping" in log_of(s, "pd_bridge_node") and "stale" in log_of(s, "pd_bridge_node")
    c.spin_for(2.0)  # the robot settles under pure damping
    x0, y0 = c.base.x_m, c.base.y_m
    c.spin_for(1.0)
    assert math.hypot(c.base.x_m - x0, c.base.y_m - y0) < 0.05, "robot still moving under damping"
    assert c.bridge_state == "damping"


BAD_JOINT_STATES = {
    "nan": (list(C.JOINT_NAMES), [math.nan] + C.NOMINAL_JOINT_POS.tolist()[1:], "non-finite value"),
    "wrong_names": (["FL_HIP"] + list(C.JOINT_NAMES[1:]), C.NOMINAL_JOINT_POS.tolist(), "unknown joint name"),
    "13_joints": (list(C.JOINT_NAMES) + ["TAIL"], C.NOMINAL_JOINT_POS.tolist() + [0.0], "got 13"),
}


def test_bad_inputs_are_rejected_and_the_stack_recovers(walking_stack):
    s = walking_stack
    c = s.require_client()
    bad_pub = c.node.create_publisher(JointState, "joint_states", qos_profile_sensor_data)
    hold(s, (0.3, 0.0, 0.0), 2.0)
    for label, (names, position, reason) in BAD_JOINT_STATES.items():
        bad = JointState(name=names, position=position, velocity=[0.0] * len(position))
        # Bad messages among the sim's good ones for 1.5 s: policy_node logs a rejection at most
        # once per second per input, so a 1.0 s window could end just before the first log of its
        # kind was allowed (the previous kind's last log came at the end of its own window).
        deadline = time.monotonic() + 1.5
        while time.monotonic() < deadline:
            bad.header.stamp = c.node.get_clock().now().to_msg()
            bad_pub.publish(bad)
            c.send_cmd_vel(0.3)
            c.spin_for(0.01)
        policy_log = log_of(s, "policy_node")
        assert "rejected joint_states" in policy_log and reason in policy_log, label
        assert upright(s), f"fell after {label} joint states"
        assert c.bridge_state == "walking", f"{label}: bridge {c.bridge_state}"
    # Out of Table V: clipped to 1.0 m/s and logged; then NaN: rejected and logged.
    hold(s, (3.0, 0.0, 0.0), 0.3)
    hold(s, (math.nan, 0.0, 0.0), 0.3)
    policy_log = log_of(s, "policy_node")
    assert "cmd_vel outside Table V clipped: vx_mps=3.000->1.000" in policy_log
    assert "rejected cmd_vel: non-finite cmd_vel (vx_mps=nan)" in policy_log
    # Recovery: good input again, the robot walks on.
    x0 = c.base.x_m
    hold(s, (0.3, 0.0, 0.0), 4.0)
    assert c.base.x_m - x0 > 0.5 and upright(s) and c.bridge_state == "walking"
