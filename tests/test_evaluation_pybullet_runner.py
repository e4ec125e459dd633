"""The PyBullet runner's attempt logic against a scripted stand-in for the stack (no ROS, no sim).

The stand-in answers what the runner asks of solo12_sim's StackSession / StackClient: odom
(a base moving at a scripted speed once the bridge walks), sim/base_contact, the bridge state,
the services, the bridge's log. The real stack is exercised by `python -m evaluation.table_iv --sim pybullet`.
"""

import time
from types import SimpleNamespace

import pytest
from solo12_terrain_classifier.courses import load_course

from evaluation.protocol import plan_attempts
from evaluation.pybullet_runner import drive_attempt


class FakeClient:
    def __init__(self, speed_mps, start_xy, fall_after_s=None, damping_line="", touch_after_s=None, onsets=0):
        self.speed_mps = speed_mps
        self.start_xy = start_xy
        self.fall_after_s = fall_after_s
        self.damping_line = damping_line
        self.touch_after_s = touch_after_s  # a short base touch then, over before the next odom
        self.base_contact = False
        self.base_contact_onsets = onsets  # touches before this attempt (an earlier one's fall)
        self.walk_start = None
        self.bridge_state = "damping"
        self.calls = []
        self.commands = []
        self.log = []

    @property
    def base(self):
        t = 0.0 if self.walk_start is None else time.monotonic() - self.walk_start
        if self.fall_after_s is not None and t > self.fall_after_s and self.bridge_state != "damping":
            self.bridge_state = "damping"
            self.log.append(f"[pd_bridge]: walking -> damping: {self.damping_line}")
        if self.touch_after_s is not None and t > self.touch_after_s:
            self.touch_after_s = None
            self.base_contact_onsets += 1  # True then False on sim/base_contact between two samples
        x = self.start_xy[0] + self.speed_mps * t
        return SimpleNamespace(
            x_m=x, y_m=self.start_xy[1], z_m=0.22, roll_rad=0.0, pitch_rad=0.0, yaw_rad=0.0
        )

    def send_cmd_vel(self, vx, vy=0.0, yaw=0.0):
        self.commands.append((vx, vy, yaw))

    def call(self, service):
        self.calls.append(service)
        return True, "ok"

    def spin_for(self, seconds):
        time.sleep(seconds)


class FakeSession:
    def __init__(self, client):
        self.client = client
        bridge = SimpleNamespace(output=lambda: "\n".join(client.log))
        self.supervisor = SimpleNamespace(processes={"pd_bridge_node": bridge}, dead=lambda: [])

    def require_client(self):
        return self.client

    def check_alive(self):
        pass

    def stand_up_and_walk(self, standing_timeout_s=10.0, attempts=2):
        self.client.bridge_state = "walking"
        self.client.walk_start = time.monotonic()


@pytest.fixture(scope="module")
def planar():
    return load_course("planar")  # start (1, 0), goal (7, 0) radius 0.75 m, 20 s


def test_walking_to_the_goal_is_success_after_damp_reset_standup(planar):
    client = FakeClient(speed_mps=8.0, start_xy=(1.0, 0.0))  # 5.25 m to the circle: ~0.66 s
    plan = plan_attempts(planar, 1, seed=0, vary_start=False)[0]
    record = drive_attempt(FakeSession(client), planar, plan)
    assert record.outcome == "success"
    assert record.result.time_to_goal_s == pytest.approx(5.25 / 8.0, abs=0.1)
    assert client.calls[:2] == ["damp", "reset"]  # every attempt starts alike
    assert client.commands[1][0] == pytest.approx(plan.vx_mps)  # the plan's reference speed
    assert client.commands[-1] == (0.0, 0.0, 0.0)  # and ends with a stop


def test_tilt_damping_is_a_fall_and_a_watchdog_is_an_error(planar):
    plan = plan_attempts(planar, 1, seed=0, vary_start=False)[0]
    tilted = FakeClient(
        0.5, (1.0, 0.0), fall_after_s=0.3, damping_line="tilt: roll +1.20 rad beyond 1.00 rad"
    )
    assert drive_attempt(FakeSession(tilted), planar, plan).outcome == "fell"
    stale = FakeClient(0.5, (1.0, 0.0), fall_after_s=0.3, damping_line="imu stale (60 ms old > 50 ms)")
    record = drive_attempt(FakeSession(stale), planar, plan)
    assert record.outcome == "error"
    assert "imu stale" in record.error


def test_a_base_touch_between_two_samples_is_base_contact(planar):
    plan = plan_attempts(planar, 1, seed=0, vary_start=False)[0]
    # 0.5 m/s would reach the goal in ~10 s; the base touches something at 0.3 s.
    client = FakeClient(0.5, (1.0, 0.0), touch_after_s=0.3, onsets=2)
    record = drive_attempt(FakeSession(client), planar, plan)
    assert record.outcome == "base_contact"
    assert record.result.base_contact_s == pytest.approx(0.3, abs=0.1)
    assert client.commands[-1] == (0.0, 0.0, 0.0)
    # Touches before the attempt (counted when the stack started) are not this attempt's.
    fast = FakeClient(8.0, (1.0, 0.0), onsets=3)
    record = drive_attempt(FakeSession(fast), planar, plan)
    assert record.outcome == "success" and record.result.base_contact_s is None


def test_a_stack_per_attempt_gets_a_course_copy_starting_at_the_attempt_pose(planar, tmp_path):
    from dataclasses import replace

    from evaluation.pybullet_runner import course_with_start

    plan = plan_attempts(planar, 3, seed=2)[2]
    moved = load_course(course_with_start(planar, plan, tmp_path))
    assert moved.start_pose == pytest.approx(plan.start_pose)
    assert moved.goal_xy == planar.goal_xy and moved.time_limit_s == planar.time_limit_s
    assert (moved.field.heights_m == planar.field.heights_m).all()
    off_the_strip = replace(plan, start_pose=(1.0, 5.0, 0.0))
    with pytest.raises(ValueError, match="start_pose"):
        course_with_start(planar, off_the_strip, tmp_path)
