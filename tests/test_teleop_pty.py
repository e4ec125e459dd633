"""teleop_keyboard in a pseudo-terminal: keys typed -> the Twists on cmd_vel (values and rate); space, q.

The executable from the colcon install (found as `ros2 run` finds it) runs on the slave side
of a pty (its controlling terminal, as in a real one) on the test's own ROS domain; a probe
node records every Twist with its receive time. Expected values by hand from the shipped
bundle's ranges (vx +-1.0, vy +-0.8 m/s, yaw +-0.65 rad/s) at the starting speed of 50 %, in
10 % steps. Rates are counted over seconds-long windows with loose bounds: a loaded 2-core
machine delays timers, it does not make them faster.
"""

from __future__ import annotations

import subprocess
import threading
import time

import pytest
from geometry_msgs.msg import Twist
from ros_harness import REPO, executable_path, ros_env
from solo12_teleop.pty_teleop import ARROW_UP, PtyTeleop

pytestmark = pytest.mark.ros

STARTUP_TIMEOUT_S = 60.0  # rclpy and the bundle on a loaded machine
STEP_TIMEOUT_S = 5.0
ZERO = (0.0, 0.0, 0.0)


class TwistLog:
    def __init__(self, probe) -> None:
        self.probe = probe
        self.messages: list[tuple[float, tuple[float, float, float]]] = []
        probe.node.create_subscription(Twist, "cmd_vel", self._on_twist, 100)

    def _on_twist(self, msg: Twist) -> None:
        self.messages.append((time.monotonic(), (msg.linear.x, msg.linear.y, msg.angular.z)))

    def latest(self) -> tuple[float, float, float] | None:
        return self.messages[-1][1] if self.messages else None

    def wait_for(self, command: tuple[float, float, float], timeout_s: float = STEP_TIMEOUT_S) -> float:
        """Spin until a message equals command (to 1e-6); its receive time."""
        start = len(self.messages)

        def seen() -> bool:
            return any(close(c, command) for _, c in self.messages[start:])

        assert self.probe.spin_until(seen, timeout_s), f"no {command} on cmd_vel; latest {self.latest()}"
        return next(t for t, c in self.messages[start:] if close(c, command))

    def between(self, start_s: float, end_s: float) -> list[tuple[float, float, float]]:
        return [c for t, c in self.messages if start_s <= t <= end_s]


def close(a, b) -> bool:
    return all(abs(x - y) < 1e-6 for x, y in zip(a, b, strict=True))


def start_teleop(domain_id: int, **params: object) -> PtyTeleop:
    command = [str(executable_path("solo12_teleop", "teleop_keyboard"))]
    if params:
        command.append("--ros-args")
        for key, value in params.items():
            command += ["-p", f"{key}:={str(value).lower() if isinstance(value, bool) else value}"]
    return PtyTeleop(command, ros_env(domain_id))


@pytest.fixture
def twists(probe):
    return TwistLog(probe)


def hold_spinning(teleop: PtyTeleop, probe, key: str, seconds: float) -> tuple[float, float]:
    """Hold the key (a thread types) while the probe spins, so receive times are true times."""
    times = []
    typist = threading.Thread(target=lambda: times.append(teleop.hold(key, seconds)))
    typist.start()
    probe.spin_until(lambda: not typist.is_alive(), seconds + 10.0)
    typist.join()
    return times[0]


def wait_publishing(teleop: PtyTeleop, twists: TwistLog) -> None:
    assert teleop.wait_for_output("sent vx", STARTUP_TIMEOUT_S), teleop.output()[-2000:]
    assert twists.probe.spin_until(lambda: len(twists.messages) >= 5, 20.0), "no Twist reached the probe"


def test_keys_set_the_twist_at_a_fixed_rate(domain_id, twists):
    with start_teleop(domain_id, latch=True) as teleop:  # latched: each value holds until the next key
        wait_publishing(teleop, twists)
        assert "command ranges from" in teleop.output() and "space" in teleop.output()  # the help

        # Idle: zeros at 20 Hz. 3 s should hold 60; a delayed timer gives fewer, never more.
        t0 = time.monotonic()
        twists.probe.spin_for(3.0)
        idle = twists.between(t0, t0 + 3.0)
        assert all(close(c, ZERO) for c in idle)
        assert 42 <= len(idle) <= 66, f"{len(idle)} messages in 3 s (20 Hz: 60)"

        steps = [
            ("w", (0.5, 0.0, 0.0)),  # forward: 0.5 x 1.0 m/s
            ("+", (0.6, 0.0, 0.0)),  # faster: 60 %, applies to the held motion at once
            ("j", (0.0, 0.0, 0.39)),  # turn left: 0.6 x 0.65 rad/s
            ("-", (0.0, 0.0, 0.325)),
            ("-", (0.0, 0.0, 0.26)),  # 40 %
            (ARROW_UP, (0.4, 0.0, 0.0)),  # the up arrow (ESC [ A) is forward too
            ("a", (0.0, 0.32, 0.0)),  # strafe left: 0.4 x 0.8 m/s
            ("d", (0.0, -0.32, 0.0)),
            ("s", (-0.4, 0.0, 0.0)),
            ("o", (0.4, 0.0, -0.26)),  # forward, turning right
            (" ", ZERO),  # space: stop
        ]
        for key, expected in steps:
            teleop.type(key)
            twists.wait_for(expected)

        # A latched motion keeps coming at the same rate: 2 s of forward (still 40 %), 40 messages.
        teleop.type("w")
        t0 = twists.wait_for((0.4, 0.0, 0.0))
        twists.probe.spin_for(2.2)
        walking = twists.between(t0 + 0.1, t0 + 2.1)
        assert all(close(c, (0.4, 0.0, 0.0)) for c in walking)
        assert 28 <= len(walking) <= 44, f"{len(walking)} messages in 2 s (20 Hz: 40)"
        teleop.type("q")
        assert teleop.wait(10.0) == 0, teleop.output()[-2000:]
        twists.probe.spin_for(0.5)
        assert close(twists.latest(), ZERO)


def test_held_key_moves_release_stops_space_and_q(domain_id, twists):
    # repeat_gap_s 0.5 (default 0.25): the test's own key thread can be late on a loaded machine.
    # first_repeat_s 4 (default 0.7): a tap then lasts 4 s, so a zero sooner can only be space's.
    with start_teleop(domain_id, first_repeat_s=4.0, repeat_gap_s=0.5) as teleop:
        wait_publishing(teleop, twists)
        first, last = hold_spinning(teleop, twists.probe, "w", 2.0)  # press, 0.5 s, then 30 a second
        twists.probe.spin_for(0.1)
        held = twists.between(first + 0.5, last)  # after the first message had time to arrive
        assert len(held) >= 20 and all(close(c, (0.5, 0.0, 0.0)) for c in held), held
        released = twists.wait_for(ZERO)  # let go: zero within the repeat gap
        assert released - last < 3.0, f"zero {released - last:.2f} s after the last repeat"

        teleop.type("j")  # one tap: a turn for first_repeat_s, then zero by itself
        tapped = twists.wait_for((0.0, 0.0, 0.325))
        stopped = twists.wait_for(ZERO, timeout_s=4.0 + STEP_TIMEOUT_S)
        assert stopped - tapped > 3.0, f"a tap turned for {stopped - tapped:.2f} s (first_repeat_s 4)"

        teleop.type("w")  # space stops a fresh press long before its first_repeat_s runs out
        twists.wait_for((0.5, 0.0, 0.0))
        spaced = time.monotonic()
        teleop.type(" ")
        assert twists.wait_for(ZERO) - spaced < 2.5

        teleop.type("w")
        twists.wait_for((0.5, 0.0, 0.0))
        teleop.type("q")  # quit: a zero command first, then exit 0
        rc = teleop.wait(10.0)
        twists.probe.spin_for(0.5)
        assert rc == 0, teleop.output()[-2000:]
        assert close(twists.latest(), ZERO)
        assert "zero command sent" in teleop.output() and "Traceback" not in teleop.output()


def test_ctrl_c_sends_zero_and_exits_0(domain_id, twists):
    with start_teleop(domain_id, latch=True) as teleop:
        wait_publishing(teleop, twists)
        teleop.type("w")
        twists.wait_for((0.5, 0.0, 0.0))
        teleop.type(b"\x03")  # Ctrl-C in the terminal: SIGINT to the teleop
        rc = teleop.wait(10.0)
        twists.probe.spin_for(0.5)
        assert rc == 0, teleop.output()[-2000:]
        assert close(twists.latest(), ZERO)
        assert "Traceback" not in teleop.output() and "Exception in" not in teleop.output()


def test_start_up_errors_are_one_line(domain_id):
    exe = str(executable_path("solo12_teleop", "teleop_keyboard"))
    piped = subprocess.run(
        [exe], stdin=subprocess.DEVNULL, capture_output=True, text=True, env=ros_env(domain_id), timeout=60
    )
    assert piped.returncode == 1
    assert piped.stderr.strip() == (
        "teleop_keyboard: stdin is not a terminal: run the teleop in a terminal of its own "
        "(make teleop), not with its input redirected"
    )
    for params, reason in (
        ({"policy": str(REPO / "no_such_bundle")}, "cannot read policy bundle"),
        ({"speed": 0.55}, "speed 0.55 is not one of 0.3, 0.4"),
        ({"rate_hz": 0}, "rate_hz must be > 0"),
    ):
        with start_teleop(domain_id, **params) as teleop:
            rc = teleop.wait(60.0)
            lines = [line for line in teleop.output().splitlines() if line.strip()]
            assert rc == 1 and len(lines) == 1 and reason in lines[0], (params, teleop.output())
