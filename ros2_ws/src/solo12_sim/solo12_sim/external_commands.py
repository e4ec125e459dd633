"""`bringup --commands external` (`make sim`): /cmd_vel from any publisher drives the stack.

The session then publishes nothing on cmd_vel itself. To show and record the
command the policy acts on, it subscribes cmd_vel too and runs what arrives
through policy_node's own CommandFilter (Table V clip, non-finite messages
dropped, zero after cmd_vel_timeout_s of silence) with the node's timeout, so the
status line, the plot and the tracking errors use exactly that command.

One caveat: every subscriber discovers a new publisher on its own, so in the first second
or so of a new teleop this process may see its messages later than policy_node does (seen
once under load: the robot walking while the status line still said "cmd_vel quiet").
"""

from __future__ import annotations

import math
import time

from geometry_msgs.msg import Twist
from solo12_node_kit.qos import topic_qos
from solo12_policy.command_filter import CMD_VEL_TIMEOUT_S, CommandFilter

from solo12_sim.stack_client import StackClient

EXTERNAL = "external"


class ExternalCmdVel:
    """A command source for bringup's drive loop: whatever /cmd_vel says, as the policy sees it."""

    name = EXTERNAL
    publishes = False  # bringup leaves /cmd_vel to others

    def __init__(
        self, client: StackClient, timeout_s: float = CMD_VEL_TIMEOUT_S, duration_s: float | None = None
    ) -> None:
        self.filter = CommandFilter(timeout_s=timeout_s)
        self.timeout_s = float(timeout_s)
        self.duration_s = math.inf if duration_s is None else float(duration_s)
        self.messages = 0
        client.node.create_subscription(Twist, "cmd_vel", self._on_cmd_vel, topic_qos("cmd_vel"))

    def _on_cmd_vel(self, msg: Twist) -> None:
        self.messages += 1
        self.filter.update(msg.linear.x, msg.linear.y, msg.angular.z, time.monotonic())

    def command_at(self, t_s: float) -> tuple[float, float, float]:
        """The policy's command now (t_s, the session time, is not needed: the filter keeps time)."""
        vx, vy, yaw_rate = self.filter.command(time.monotonic())
        return (float(vx), float(vy), float(yaw_rate))

    def note(self, t_s: float) -> str:
        return "cmd_vel quiet" if self.filter.is_timed_out(time.monotonic()) else "cmd_vel live"
