"""Scripted /cmd_vel courses: named sequences of constant-command segments (ROS-free).

A course is written at its nominal duration and scaled in time to the run's
duration (every segment stretched by the same factor), so `--duration 30`
runs the default course as written and `--duration 60` runs each segment twice
as long. The commands themselves are never scaled: a 0.4 m/s segment stays
0.4 m/s.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Segment:
    label: str
    duration_s: float
    vx_mps: float = 0.0
    vy_mps: float = 0.0
    yaw_rate_radps: float = 0.0

    @property
    def command(self) -> tuple[float, float, float]:
        return (self.vx_mps, self.vy_mps, self.yaw_rate_radps)


# Default course (issue 5): forward 0.4 m/s for 15 s, turn, sideways, stop; 30 s nominal.
COURSES: dict[str, tuple[Segment, ...]] = {
    "default": (
        Segment("forward", 15.0, vx_mps=0.4),
        Segment("turn", 6.0, vx_mps=0.3, yaw_rate_radps=0.5),
        Segment("sideways", 6.0, vy_mps=0.3),
        Segment("stop", 3.0),
    ),
    "forward": (
        Segment("forward", 12.0, vx_mps=0.4),
        Segment("stop", 3.0),
    ),
    "yaw": (
        Segment("yaw_left", 6.0, yaw_rate_radps=0.5),
        Segment("yaw_right", 6.0, yaw_rate_radps=-0.5),
        Segment("stop", 3.0),
    ),
    "square": (
        Segment("forward", 5.0, vx_mps=0.4),
        Segment("left", 5.0, vy_mps=0.3),
        Segment("back", 5.0, vx_mps=-0.3),
        Segment("right", 5.0, vy_mps=-0.3),
        Segment("stop", 3.0),
    ),
}


class CmdVelCourse:
    """A course scaled to a total duration; answers the command at a course time."""

    publishes = True  # bringup sends these commands on /cmd_vel itself (cf. external_commands)

    def __init__(self, name: str, duration_s: float | None = None) -> None:
        if name not in COURSES:
            raise KeyError(f"unknown course {name!r}; known: {', '.join(sorted(COURSES))}")
        segments = COURSES[name]
        nominal_s = sum(s.duration_s for s in segments)
        if duration_s is None:
            duration_s = nominal_s
        if not duration_s > 0.0:
            raise ValueError(f"course duration must be > 0 s, got {duration_s}")
        self.name = name
        self.scale = duration_s / nominal_s
        self.segments = tuple(
            Segment(s.label, s.duration_s * self.scale, s.vx_mps, s.vy_mps, s.yaw_rate_radps)
            for s in segments
        )
        self.duration_s = float(duration_s)
        starts, t = [], 0.0
        for s in self.segments:
            starts.append(t)
            t += s.duration_s
        self.starts_s = tuple(starts)

    def segment_at(self, t_s: float) -> Segment:
        """The segment running at course time t_s; past the end, the last one (a stop)."""
        for start, segment in zip(self.starts_s, self.segments, strict=True):
            if t_s < start + segment.duration_s:
                return segment
        return self.segments[-1]

    def command_at(self, t_s: float) -> tuple[float, float, float]:
        return self.segment_at(t_s).command

    def note(self, t_s: float) -> str:
        """For the status line: the running segment's label."""
        return self.segment_at(t_s).label

    def change_times_s(self) -> tuple[float, ...]:
        """Times where the command steps (segment starts after the first)."""
        return self.starts_s[1:]
