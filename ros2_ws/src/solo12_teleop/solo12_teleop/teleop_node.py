"""teleop_keyboard: drive SOLO12 from a terminal; geometry_msgs/Twist on cmd_vel at a fixed rate.

    ros2 run solo12_teleop teleop_keyboard [--ros-args -p policy:=DIR -p speed:=0.5 ...]

A thin node over key_mapper (keys -> command, ROS-free) and terminal_keys (stdin
in cbreak mode). A thread reads the keys; a timer publishes the command at
rate_hz whatever the keys do (zero while no motion key is held), so policy_node's
cmd_vel timeout (0.5 s) only acts when this node is gone. The status line shows
the command sent, the robot's measured velocity (odom twist, base frame) and the
bridge state (pd_bridge/state).

Quitting: q, Ctrl-D, Ctrl-C (SIGINT) or the end of input publish a zero command,
wait until every subscriber acknowledged it (at most ZERO_ACK_TIMEOUT_S), restore
the terminal and exit 0.

Parameters: policy (bundle whose command ranges bound the keys; empty: the shipped
one; give the bundle the stack runs), rate_hz, speed (fraction of the range at
start), first_repeat_s, repeat_gap_s, latch (see key_mapper).
A start-up error (stdin not a terminal, a bad bundle or parameter): one line, exit 1.
"""

from __future__ import annotations

import math
import os
import sys
import threading
import time

import rclpy
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.duration import Duration
from rclpy.node import Node
from solo12_node_kit.executor import run_node
from solo12_node_kit.params import declare_param
from solo12_node_kit.qos import topic_qos
from std_msgs.msg import String

from solo12_teleop.command_ranges import RangeError, load_ranges
from solo12_teleop.key_mapper import (
    DEFAULT_SPEED,
    FIRST_REPEAT_S,
    REPEAT_GAP_S,
    ZERO,
    KeyTeleop,
    Vector,
)
from solo12_teleop.teleop_screen import help_text, status_text
from solo12_teleop.terminal_keys import CbreakTerminal, NotATerminal

DEFAULT_RATE_HZ = 20.0
KEY_POLL_S = 0.05  # the key thread checks for a stop this often
SCREEN_PERIOD_S = 0.1  # status line redraws on a terminal; into a pipe or file, one line a second
PLAIN_PERIOD_S = 1.0
ODOM_STALE_S = 1.0
ZERO_ACK_TIMEOUT_S = 1.0


class TeleopError(RuntimeError):
    """The teleop can't start; str() is the one-line reason."""


class TeleopNode(Node):
    def __init__(self) -> None:
        super().__init__("teleop_keyboard")
        policy = declare_param(self, "policy", "", "policy bundle whose command ranges bound the keys")
        rate_hz = declare_param(self, "rate_hz", DEFAULT_RATE_HZ, "cmd_vel publish rate (Hz)")
        speed = declare_param(self, "speed", DEFAULT_SPEED, "starting speed, fraction of the range")
        first_repeat_s = declare_param(
            self, "first_repeat_s", FIRST_REPEAT_S, "a new key press holds this long (autorepeat delay)"
        )
        repeat_gap_s = declare_param(
            self, "repeat_gap_s", REPEAT_GAP_S, "after a repeat, the key counts as released after this"
        )
        latch = declare_param(self, "latch", False, "motions hold until space or another motion key")
        if not rate_hz > 0.0:
            raise TeleopError(f"rate_hz must be > 0, got {rate_hz}")
        try:
            ranges = load_ranges(policy)
            self.teleop = KeyTeleop(ranges, speed, first_repeat_s, repeat_gap_s, latch)
        except (RangeError, ValueError) as exc:
            raise TeleopError(str(exc)) from None
        self._lock = threading.Lock()  # the teleop state: key thread writes, timer reads
        self._measured: Vector | None = None
        self._odom_s = -math.inf
        self._bridge_state = ""
        self._quitting = False

        self.cmd_pub = self.create_publisher(Twist, "cmd_vel", topic_qos("cmd_vel"))
        self.create_subscription(
            String, "pd_bridge/state", self._on_bridge_state, topic_qos("pd_bridge/state")
        )
        self.create_subscription(Odometry, "odom", self._on_odom, topic_qos("odom"))
        # The terminal last: everything that can refuse to start has passed.
        try:
            self.terminal = CbreakTerminal(sys.stdin.fileno())
        except NotATerminal as exc:
            raise TeleopError(str(exc)) from None
        domain_id = int(os.environ.get("ROS_DOMAIN_ID", "0") or 0)
        print(help_text(self.teleop, ranges, rate_hz, domain_id), flush=True)
        self._tty_out = sys.stdout.isatty()
        self._screen_period_s = SCREEN_PERIOD_S if self._tty_out else PLAIN_PERIOD_S
        self._next_screen_s = 0.0
        self.create_timer(1.0 / rate_hz, self._publish)
        self._stop_keys = threading.Event()
        self._key_thread = threading.Thread(target=self._read_keys, name="keys", daemon=True)
        self._key_thread.start()

    # --- inputs ----------------------------------------------------------------------------------
    def _on_bridge_state(self, msg: String) -> None:
        self._bridge_state = msg.data

    def _on_odom(self, msg: Odometry) -> None:
        t = msg.twist.twist
        self._measured = (t.linear.x, t.linear.y, t.angular.z)
        self._odom_s = time.monotonic()

    def _read_keys(self) -> None:
        """Key thread: feed the mapper; on quit, zero the robot and end the node."""
        while not self._stop_keys.is_set():
            keys = self.terminal.read_keys(KEY_POLL_S)
            with self._lock:
                now = time.monotonic()
                for key in keys:
                    self.teleop.press(key, now)
                quit_now = (self.teleop.quit or self.terminal.closed) and not self._quitting
                self._quitting = self._quitting or quit_now
            if quit_now:
                self._send_zero_and_wait()
                print("\nteleop: zero command sent; quitting", flush=True)
                rclpy.try_shutdown(context=self.context)  # ends the spin loop; exit code 0
                return

    # --- output ----------------------------------------------------------------------------------
    def _publish(self) -> None:
        with self._lock:
            if self._quitting:
                return
            now = time.monotonic()
            command = self.teleop.command(now)
            self._send(command)
            if now >= self._next_screen_s:
                self._next_screen_s = now + self._screen_period_s
                measured = self._measured if now - self._odom_s < ODOM_STALE_S else None
                self._show(status_text(command, self.teleop, now, measured, self._bridge_state))

    def _send(self, command: Vector) -> None:
        msg = Twist()
        msg.linear.x, msg.linear.y, msg.angular.z = command
        self.cmd_pub.publish(msg)

    def _send_zero_and_wait(self) -> None:
        if not self.context.ok():
            return
        self._send(ZERO)
        # Reliable QoS: wait for the acknowledgements, or the zero could die with this process.
        self.cmd_pub.wait_for_all_acked(Duration(seconds=ZERO_ACK_TIMEOUT_S))

    def _show(self, text: str) -> None:
        if self._tty_out:
            sys.stdout.write("\r" + text + "\x1b[K")
            sys.stdout.flush()
        else:
            print(text, flush=True)

    def destroy_node(self) -> None:
        """Ctrl-C / SIGTERM end here with the context still up: the zero goes out first."""
        self._stop_keys.set()
        with self._lock:
            already_zeroed = self._quitting
            self._quitting = True
        if not already_zeroed:
            self._send_zero_and_wait()
            print("\nteleop: zero command sent; stopped", flush=True)
        if self._key_thread.is_alive() and self._key_thread is not threading.current_thread():
            self._key_thread.join(timeout=2 * KEY_POLL_S + ZERO_ACK_TIMEOUT_S)
        self.terminal.restore()
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    run_node("teleop_keyboard", TeleopNode, (TeleopError,), args=args)


if __name__ == "__main__":
    main()
