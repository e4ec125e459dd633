"""Keys -> velocity command for the keyboard teleop (ROS-free).

The keys (BINDINGS is the one table; the help screen is printed from it):

    w / up     forward                  s / down    back
    a          strafe left              d           strafe right
    j / left   turn left                l / right   turn right
    u / o      forward, turning left / right
    + / =      faster                   - / _       slower  (10 % of the range a press)
    space      stop                     q / ctrl-d  quit (the zero command first)

Speed: one fraction of the bundle's range for every axis, in 10 % steps, from the
lowest step at which the slowest planar motion still reaches the bundle's
zero_below_mps (slower planar commands were trained as "stand still", so the
robot would not move) up to 100 %.

Holding a key: a terminal reports key presses, never releases, but repeats a held
key (autorepeat: the first repeat after a delay of 250-660 ms on common desktops,
then one every 30-40 ms). So a motion key keeps its command for first_repeat_s
after a new press and for repeat_gap_s after each repeat; when the next repeat
does not come in time the key was let go and the command is zero: the robot stops
when the key is released. latch=True keeps the last motion instead, until space or
another motion key (teleop_twist_keyboard's behaviour).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from solo12_teleop.command_ranges import CommandRanges

Vector = tuple[float, float, float]  # vx (m/s), vy (m/s), yaw rate (rad/s)
ZERO: Vector = (0.0, 0.0, 0.0)

SPEED_STEPS = 10  # the speed is k / SPEED_STEPS of the range
DEFAULT_SPEED = 0.5
# Longer than the common autorepeat delays (GNOME 500 ms, KDE 600 ms, X server 660 ms),
# so holding a key does not stutter before its first repeat.
FIRST_REPEAT_S = 0.7
# Several repeat periods (30-40 ms): a repeat that comes late on a loaded machine is no release.
REPEAT_GAP_S = 0.25


@dataclass(frozen=True)
class Binding:
    keys: tuple[str, ...]
    action: str
    direction: Vector | None = None  # motions: -1, 0 or 1 per axis, scaled by speed and range


BINDINGS: tuple[Binding, ...] = (
    Binding(("w", "up"), "forward", (1.0, 0.0, 0.0)),
    Binding(("s", "down"), "back", (-1.0, 0.0, 0.0)),
    Binding(("a",), "strafe left", (0.0, 1.0, 0.0)),
    Binding(("d",), "strafe right", (0.0, -1.0, 0.0)),
    Binding(("j", "left"), "turn left", (0.0, 0.0, 1.0)),
    Binding(("l", "right"), "turn right", (0.0, 0.0, -1.0)),
    Binding(("u",), "forward + turn left", (1.0, 0.0, 1.0)),
    Binding(("o",), "forward + turn right", (1.0, 0.0, -1.0)),
    Binding(("+", "="), "faster"),
    Binding(("-", "_"), "slower"),
    Binding(("space",), "stop"),
    Binding(("q", "ctrl-d", "ctrl-c"), "quit"),
)
KEY_BINDINGS = {key: binding for binding in BINDINGS for key in binding.keys}


def speed_steps(ranges: CommandRanges) -> range:
    """The allowed k of speed = k / SPEED_STEPS (see the module doc)."""
    planar = [abs(v) for axis in (ranges.vx_mps, ranges.vy_mps) for v in axis if v != 0.0]
    slowest = min(planar, default=0.0)
    for k in range(1, SPEED_STEPS + 1):
        if k / SPEED_STEPS * slowest >= ranges.min_planar_mps - 1e-9:
            return range(k, SPEED_STEPS + 1)
    return range(SPEED_STEPS, SPEED_STEPS + 1)


class KeyTeleop:
    """Takes key presses with their times (s, any monotonic clock); answers the command at a time."""

    def __init__(
        self,
        ranges: CommandRanges,
        speed: float = DEFAULT_SPEED,
        first_repeat_s: float = FIRST_REPEAT_S,
        repeat_gap_s: float = REPEAT_GAP_S,
        latch: bool = False,
    ) -> None:
        if not (first_repeat_s > 0.0 and repeat_gap_s > 0.0):
            raise ValueError(
                f"first_repeat_s and repeat_gap_s must be > 0, got {first_repeat_s}, {repeat_gap_s}"
            )
        self.ranges = ranges
        self.steps = speed_steps(ranges)
        step = round(speed * SPEED_STEPS)
        if not (math.isclose(step / SPEED_STEPS, speed, abs_tol=1e-9) and step in self.steps):
            allowed = ", ".join(f"{k / SPEED_STEPS:.1f}" for k in self.steps)
            raise ValueError(f"speed {speed:g} is not one of {allowed} (10 % steps of the bundle's range)")
        self._step = step
        self.first_repeat_s = float(first_repeat_s)
        self.repeat_gap_s = float(repeat_gap_s)
        self.latch = bool(latch)
        self._motion: Binding | None = None
        self._until_s = -math.inf
        self.quit = False

    @property
    def speed(self) -> float:
        return self._step / SPEED_STEPS

    def press(self, key: str, now_s: float) -> str:
        """Apply one key (a character or a name: 'up', 'space'); returns its action, '' if unbound."""
        binding = KEY_BINDINGS.get(key.lower() if len(key) == 1 else key)
        if binding is None:
            return ""
        if binding.direction is not None:
            repeat = self.motion(now_s) is binding
            self._motion = binding
            if self.latch:
                self._until_s = math.inf
            else:
                self._until_s = now_s + (self.repeat_gap_s if repeat else self.first_repeat_s)
        elif binding.action == "faster":
            self._step = min(self._step + 1, self.steps[-1])
        elif binding.action == "slower":
            self._step = max(self._step - 1, self.steps[0])
        else:  # stop, quit
            self._motion = None
            self.quit = self.quit or binding.action == "quit"
        return binding.action

    def motion(self, now_s: float) -> Binding | None:
        """The motion held at now_s, or None (forgets a motion whose key was let go)."""
        if self._motion is not None and now_s > self._until_s:
            self._motion = None
        return self._motion

    def command(self, now_s: float) -> Vector:
        motion = self.motion(now_s)
        if motion is None:
            return ZERO
        return tuple(
            0.0 if d == 0.0 else d * self.speed * (high if d > 0.0 else -low)
            for d, (low, high) in zip(motion.direction, self.ranges.axes(), strict=True)
        )
