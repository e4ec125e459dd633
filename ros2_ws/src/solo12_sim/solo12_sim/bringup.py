"""`make demo` / `make sim`: the whole stack in PyBullet, walking a scripted cmd_vel course or /cmd_vel.

    python -m solo12_sim.bringup [--headless] [--duration S] [--course NAME] [--commands NAME]
                                 [--policy DIR] [--out DIR]

Starts the nodes of the stack description (sim_stack: sim_node, heightmap_node,
classifier_node, policy_node, pd_bridge_node, with the simulation's watchdog values)
as separate processes from the colcon install (run it under scripts/with_ros.sh),
each with its own log file, waits until they are up, stands the robot up,
switches the bridge to walking, drives the cmd_vel script (`--commands`,
default forward 0.4 m/s 15 s, turn, sideways, stop; scaled to --duration) on
the terrain course (`--course`, for sim_node and heightmap_node), prints a live status
line, ends every node (SIGINT, SIGKILL after 5 s) at the end or on Ctrl-C or SIGTERM
(also when started with SIGINT ignored, as `&` and nohup do), writes the tracking plot and
prints the summary (run_metrics) as its last line:

    distance_m=... falls=... vx_err_mps=... yaw_err_radps=... loop_hz=... terrain_classes=...
    ignored_samples=... unknown_terrain=... lost_nodes=...

Supervision (sim_stack says which nodes are essential): a non-essential node that exits
(heightmap_node, classifier_node) is reported in one line and in the summary's lost_nodes,
and the course goes on; an essential one (sim_node, policy_node, pd_bridge_node) ends in
damping (the bridge is asked to damp; a dead bridge leaves it to the actuator's command
watchdog), then the stack stops with the reason (exit code 1). Every shutdown stops the
policy first, then the bridge (which commands damping before it exits), the actuator last.

`--commands external` (`make sim`) drives nothing: the robot stands walking-ready and
/cmd_vel from any publisher (`make teleop`, `ros2 topic pub`, a planner) drives it;
policy_node's cmd_vel timeout stops it when the publisher goes quiet. It runs until
Ctrl-C (or --duration s, if given); the status line, plot and summary use the command the
policy acted on (external_commands).

ROS_DOMAIN_ID: the environment's if set; else, for a scripted course, a free one from
stack_supervisor.DEFAULT_DOMAIN_IDS (so two demos never meet), and for `external`, 0, ROS's
own default, so a publisher started the ordinary way finds the robot; a second `external`
session on 0 on this machine is refused with one line (set ROS_DOMAIN_ID for it). A fall
(the bridge damping) ends an external session as it ends a scripted one.

Exit code 0 after a run (whatever the figures) and after Ctrl-C (a user's ordinary
stop, as for every node of the stack), 1 when the stack failed to come up or a node died.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from datetime import datetime
from pathlib import Path
from typing import Protocol

from solo12_node_kit.stop_signals import StopSignals
from solo12_policy.command_filter import CMD_VEL_TIMEOUT_S

from solo12_sim.cmd_vel_courses import COURSES, CmdVelCourse
from solo12_sim.external_commands import EXTERNAL, ExternalCmdVel
from solo12_sim.run_metrics import RunRecord, summarise
from solo12_sim.run_plot import write_tracking_plot
from solo12_sim.stack_session import StackError, StackSession, parse_params
from solo12_sim.stack_supervisor import DomainClaim

RECORD_PERIOD_S = 0.02  # 50 Hz samples for the plot and the metrics
STATUS_PERIOD_S = 0.25
AFTER_DAMPING_RECORD_S = 1.5
STATUS_WIDTH = 132


class CommandSource(Protocol):
    """What the drive loop follows: a scripted CmdVelCourse or ExternalCmdVel."""

    name: str
    duration_s: float
    publishes: bool  # bringup sends the commands on /cmd_vel itself

    def command_at(self, t_s: float) -> tuple[float, float, float]: ...

    def note(self, t_s: float) -> str: ...


class StatusLine:
    """One line, rewritten in place on a terminal; plain lines (1 per second) into a pipe or file."""

    def __init__(self, stream=sys.stdout) -> None:
        self.stream = stream
        self.tty = stream.isatty()
        self._last_plain_s = -math.inf

    def show(self, text: str, now_s: float) -> None:
        if self.tty:
            self.stream.write("\r" + text.ljust(STATUS_WIDTH)[:STATUS_WIDTH])
            self.stream.flush()
        elif now_s - self._last_plain_s >= 1.0:
            self._last_plain_s = now_s
            print(text, file=self.stream, flush=True)

    def end(self) -> None:
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()


def status_text(t_s: float, session: StackSession, cmd: tuple[float, float, float], note: str = "") -> str:
    c = session.require_client()
    b = c.base
    return (
        f"t={t_s:5.1f}s pos=({b.x_m:+6.2f},{b.y_m:+6.2f}) "
        f"vx {cmd[0]:+.2f}/{b.vx_mps:+.2f} vy {cmd[1]:+.2f}/{b.vy_mps:+.2f} "
        f"yaw {cmd[2]:+.2f}/{b.yaw_rate_radps:+.2f} terrain={c.terrain_class or '?'} "
        f"loop={c.target_rate_hz():5.1f}Hz bridge={c.bridge_state or '?'}" + (f" [{note}]" if note else "")
    )


def drive_course(
    session: StackSession,
    course: CommandSource,
    record: RunRecord,
    status: StatusLine,
    window: list[float],
) -> str:
    """Follow the command source (sending its commands if it publishes) and record samples.

    Returns '' at the end of its duration, or why it stopped early. window gets [start, end]
    (monotonic s) of the drive, for the loop rate over it. A Ctrl-C comes out of the client's
    spin as KeyboardInterrupt (the session's StopSignals), between spins.
    """
    client = session.require_client()
    start = time.monotonic()
    window[:] = [start, start]
    next_record = start
    next_status = start
    stop_at: float | None = None
    reason = ""
    while True:
        now = time.monotonic()
        t = now - start
        window[1] = now
        if t >= course.duration_s:
            return ""
        session.check_alive()
        cmd = course.command_at(t)
        if now >= next_record:
            if course.publishes:
                client.send_cmd_vel(*cmd)
            b = client.base
            if math.isfinite(b.x_m):
                record.add(
                    t,
                    b.x_m,
                    b.y_m,
                    client.height_above_ground_m(),
                    b.roll_rad,
                    b.pitch_rad,
                    cmd,
                    (b.vx_mps, b.vy_mps, b.yaw_rate_radps),
                    client.terrain_class,
                )
            next_record += RECORD_PERIOD_S
        if now >= next_status:
            status.show(status_text(t, session, cmd, course.note(t)), t)
            next_status += STATUS_PERIOD_S
        if client.bridge_state == "damping" and stop_at is None:
            # Keep recording a little: a fall that tripped the bridge shows in odom just after.
            reason = f"bridge went to damping at t={t:.1f} s ({session.last_bridge_fault()})"
            stop_at = t + AFTER_DAMPING_RECORD_S
        if stop_at is not None and t >= stop_at:
            return reason
        client.spin_for(max(0.0, min(next_record, next_status) - time.monotonic()))


def targets_rate_hz(session: StackSession, window: list[float]) -> float:
    """joint_targets received per second over the course (the policy loop as the bridge sees it)."""
    if session.client is None or len(window) != 2 or window[1] - window[0] < 0.5:
        return 0.0
    start, end = window
    count = sum(1 for t in session.client.watch.joint_target_times_s if start <= t <= end)
    return count / (end - start)


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="solo12_sim.bringup", description=__doc__.split("\n\n")[0])
    parser.add_argument("--headless", action="store_true", help="no PyBullet GUI")
    parser.add_argument(
        "--duration",
        type=float,
        default=None,
        help="course length in s (default: nominal; for external: until Ctrl-C)",
    )
    parser.add_argument(
        "--course", default="flat", help="terrain course of sim_node and heightmap_node (default: flat)"
    )
    parser.add_argument(
        "--commands",
        default="default",
        choices=[*sorted(COURSES), EXTERNAL],
        help=f"cmd_vel script (default: default); {EXTERNAL}: /cmd_vel from any publisher",
    )
    parser.add_argument(
        "--policy", default=None, help="policy bundle dir (default: policy_node's shipped one)"
    )
    parser.add_argument(
        "--out", type=Path, default=None, help="dir for logs and the plot (default: runs/demo/...)"
    )
    parser.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NODE.NAME=VALUE",
        help="extra node parameter, e.g. sim_node.sensor_noise=true (repeatable; the demo bar uses none)",
    )
    return parser.parse_args(argv)


def external_domain(environ: dict[str, str]) -> tuple[int, DomainClaim | None]:
    """ROS_DOMAIN_ID for `external` and the claim held on it.

    The environment's id is the caller's choice, used as it is (as for a scripted course);
    without one, 0 is claimed, so two default sessions on one machine never share a robot.
    ValueError or RuntimeError: one line.
    """
    text = environ.get("ROS_DOMAIN_ID", "").strip()
    if not text:
        return 0, DomainClaim((0,))
    if not text.isdigit() or int(text) > 232:
        raise ValueError(f"ROS_DOMAIN_ID={text!r}: expected a number 0..232")
    return int(text), None


def main(argv: list[str] | None = None) -> int:
    # Ctrl-C and SIGTERM stop the run cleanly from here on, also when this process was started
    # with SIGINT ignored (`&`, nohup); the client raises them between spins.
    stop = StopSignals()
    stop.install()
    try:
        return run(parse_args(argv), stop)
    finally:
        stop.uninstall()


def run(args: argparse.Namespace, stop: StopSignals) -> int:
    external = args.commands == EXTERNAL
    if args.duration is not None and not args.duration > 0.0:
        print(f"--duration must be > 0 s, got {args.duration}", file=sys.stderr)
        return 2
    course = None if external else CmdVelCourse(args.commands, args.duration)
    out = args.out or Path.cwd() / "runs" / ("sim" if external else "demo") / datetime.now().strftime(
        "%Y%m%d-%H%M%S"
    )
    claim = None
    try:
        node_params = parse_params(args.param)
        domain_id = None
        if external:
            domain_id, claim = external_domain(dict(os.environ))
    except (ValueError, RuntimeError) as exc:
        print(exc, file=sys.stderr)
        return 2
    session = StackSession(
        out / "logs",
        domain_id=domain_id,
        policy_dir=args.policy,
        course=args.course,
        gui=not args.headless,
        node_params=node_params,
        stop=stop,
    )
    print(f"ROS_DOMAIN_ID={session.domain_id}; node logs in {out / 'logs'}", flush=True)
    record = RunRecord()
    status = StatusLine()
    exit_code = 0
    window: list[float] = []
    try:
        nodes = ", ".join(spec.executable for spec in session.supervisor.specs)
        print(f"starting {nodes} ...", flush=True)
        stop.check()  # a Ctrl-C before any node runs
        session.start()
        print("stack up; standing up", flush=True)
        session.stand_up_and_walk()
        if course is None:
            timeout_s = float(node_params.get("policy_node", {}).get("cmd_vel_timeout_s", CMD_VEL_TIMEOUT_S))
            course = ExternalCmdVel(session.require_client(), timeout_s, args.duration)
            print(
                f"walking, ready for /cmd_vel (geometry_msgs/Twist) from any publisher on ROS_DOMAIN_ID="
                f"{session.domain_id}, e.g. `make teleop` in a second terminal; zero after "
                f"{timeout_s:g} s without a message; Ctrl-C ends",
                flush=True,
            )
        else:
            print(f"walking: cmd_vel script {course.name!r}, {course.duration_s:.0f} s", flush=True)
        stopped_early = drive_course(session, course, record, status, window)
        status.end()
        if stopped_early:
            print(f"course ended early: {stopped_early}", flush=True)
    except StackError as exc:
        status.end()
        print(f"bringup failed: {exc}", file=sys.stderr, flush=True)
        exit_code = 1
    except KeyboardInterrupt:
        status.end()
        print(f"interrupted ({stop.signal_name or 'stop requested'}): shutting the stack down", flush=True)
        exit_code = 0
    finally:
        loop_hz = targets_rate_hz(session, window)
        codes = session.stop()
        if claim is not None:
            claim.release()
        print("nodes ended: " + ", ".join(f"{k} rc={v}" for k, v in codes.items()), flush=True)
    if isinstance(course, ExternalCmdVel):
        print(f"cmd_vel messages received: {course.messages}", flush=True)
    if len(record) > 1:
        name = course.name if course is not None else args.commands
        plot = write_tracking_plot(record, out / "tracking.png", title=f"SOLO12 {name} on {args.course}")
        print(f"plot: {plot}", flush=True)
    print(summarise(record, loop_hz, session.lost).line(), flush=True)
    return exit_code


if __name__ == "__main__":
    sys.exit(main())
