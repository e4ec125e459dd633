"""`make drive-check`: `make sim` headless, driven by `make teleop` in a pseudo-terminal, as a person would.

    python -m solo12_sim.drive_check [--hold S] [--course NAME] [--policy DIR] [--out DIR]

1. Starts bringup --commands external --headless (the `make sim` program) on a
   ROS_DOMAIN_ID of its own (the environment's, else a free one) and waits for its
   "ready for /cmd_vel" line.
2. Starts teleop_keyboard (found as `ros2 run` finds it) in a pseudo-terminal on that
   domain and waits until its status line shows the bridge walking (the check's own
   observer first waits until it has the bridge state and odom itself).
3. Holds w as a desktop's autorepeat sends it (press, 0.5 s, then 30 a second) for
   --hold s and lets go: the teleop sends zero, the robot stands.
4. Holds w again QUIET_HOLD_S and freezes the teleop (SIGSTOP) while the key is still
   down, so no zero is sent and the publisher just goes quiet (a hung teleop, a lost
   link): policy_node's cmd_vel timeout has to stop the robot. Thaws it after SETTLE_S.
5. Presses q: the teleop sends zero and exits 0.
6. Ctrl-C (SIGINT) to the sim, which must end with exit code 0 and its summary line.
One teleop process does it all: starting a second one (imports, DDS discovery) on a busy
2-core machine stalled the stack's 0.25 s watchdogs once.

Meanwhile it watches odom, the bridge state, /cmd_vel and the sim's real-time factor
(drive_observer). Figures:
- distance_m: ground path (run_metrics.path_length_m) from the first w to the release;
  falls: the sim session's own count (its summary line: run_metrics' fall onsets, with the
  height map); sim_rtf: the sim's mean real-time factor over the hold (below 1 on a loaded
  machine: less sim time, so less distance).
- release_zero_cmd_s: from the last w to the teleop's first zero Twist.
- release_stop_s, quiet_stop_s: from the last w (or the frozen teleop's last Twist) to
  when the robot stands: from then on it moves under STOPPED_MPS over STOP_WINDOW_S.
Last line, key=value:

    distance_m=... falls=... sim_rtf=... release_zero_cmd_s=... release_stop_s=...
    quiet_stop_s=... cmd_vel_timeout_s=... teleop_rc=... sim_rc=... ignored_msgs=... ok=true|false

ignored_msgs: odom, cmd_vel and diagnostics messages the observer left out (non-finite, beyond
the sensor bounds, unparsable), none of which moved a figure.

ok (exit 0): distance over MIN_DISTANCE_M, no fall, the bridge walking throughout, the
zero sent within the cmd_vel timeout of the release, the robot standing within
STOP_LIMIT_S after the release and after the silence, q answered with a zero and exit 0,
the sim ended with 0.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from solo12_node_kit.stop_signals import StopSignals
from solo12_policy.command_filter import CMD_VEL_TIMEOUT_S
from solo12_teleop.pty_teleop import PtyTeleop

from solo12_sim.drive_observer import DriveObserver
from solo12_sim.run_metrics import path_length_m
from solo12_sim.stack_supervisor import (
    DomainClaim,
    ManagedProcess,
    NodeSpec,
    executable_path,
    ros_environment,
)

HOLD_S = 10.0
SETTLE_S = 3.0
QUIET_HOLD_S = 3.0
STOP_WINDOW_S = 0.25  # about one gait cycle
STOPPED_MPS = 0.1
MIN_DISTANCE_M = 3.0
# The command is zero within the cmd_vel timeout; the body then needs a step or two to stand.
STOP_LIMIT_S = CMD_VEL_TIMEOUT_S + 1.5
SIM_READY_TIMEOUT_S = 240.0  # five nodes importing torch, mujoco, pybullet on a loaded 2-core machine
TELEOP_READY_TIMEOUT_S = 60.0
OBSERVER_READY_TIMEOUT_S = 30.0  # the observer's discovery of the stack (bridge state, odom)
SIM_STOP_TIMEOUT_S = 30.0
READY_LINE = "ready for /cmd_vel"


class CheckError(RuntimeError):
    """The check could not run to the end; str() says where."""


def stop_after_s(t: np.ndarray, x: np.ndarray, y: np.ndarray, since_s: float) -> float:
    """Seconds from since_s until the robot stands (see the module doc); inf if it never did.

    t, x, y: odom samples from since_s on (monotonic s, m).
    """
    for i in range(len(t)):
        # Every window from sample i on must be slow: standing, not one slow step.
        j = np.searchsorted(t, t[i:] + STOP_WINDOW_S)
        inside = j < len(t)
        if not np.any(inside):
            break
        starts, ends = np.arange(i, len(t))[inside], j[inside]
        speed = np.hypot(x[ends] - x[starts], y[ends] - y[starts]) / (t[ends] - t[starts])
        if np.all(speed < STOPPED_MPS):
            return float(t[i] - since_s)
    return math.inf


def watch(observer: DriveObserver, seconds: float, until: Callable[[], bool] | None = None) -> None:
    """Spin the observer for `seconds` (or until until()); CheckError once the bridge leaves walking."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline and not (until is not None and until()):
        observer.spin_for(0.05)
        if observer.bridge_state != "walking":
            raise CheckError(f"the bridge left walking: {observer.bridge_state!r} (see the sim's log)")


def wait_for_walking(observer: DriveObserver) -> None:
    """Spin the new observer until it has the bridge's (latched) state and odom itself: its
    discovery and the latched sample's delivery take a while (0.1 s measured beside training,
    odom first), and watch() reads only the state the observer has. The teleop's "bridge
    walking" is the teleop's view; taking it for the observer's read a state not yet
    received as the bridge leaving walking ('')."""

    def known() -> bool:
        return bool(observer.bridge_state and observer.odom)

    if not observer.spin_until(known, OBSERVER_READY_TIMEOUT_S):
        raise CheckError(
            f"the observer got no bridge state and odom in {OBSERVER_READY_TIMEOUT_S:.0f} s "
            f"(state {observer.bridge_state!r}, {len(observer.odom)} odom)"
        )
    if observer.bridge_state != "walking":
        raise CheckError(f"the bridge is not walking: {observer.bridge_state!r} (see the sim's log)")


def hold_while_watching(
    teleop: PtyTeleop, key: str, seconds: float, observer: DriveObserver
) -> tuple[float, float]:
    """Hold the key in a thread while this one spins the observer; (first, last) key times."""
    times: list[tuple[float, float]] = []
    typist = threading.Thread(target=lambda: times.append(teleop.hold(key, seconds)), daemon=True)
    typist.start()
    try:
        watch(observer, seconds + 5.0, until=lambda: not typist.is_alive())
    finally:
        typist.join()
    if not times:
        raise CheckError("the key-holding thread failed (teleop gone?)")
    return times[0]


def teleop_command(policy: str | None) -> list[str]:
    command = [str(executable_path("solo12_teleop", "teleop_keyboard"))]
    if policy:
        command += ["--ros-args", "-p", f"policy:={policy}"]
    return command


def start_teleop(policy: str | None, env: dict[str, str]) -> PtyTeleop:
    """The teleop in a pty, once its status line shows the bridge walking (it sees the stack)."""
    teleop = PtyTeleop(teleop_command(policy), env)
    if not teleop.wait_for_output("bridge walking", TELEOP_READY_TIMEOUT_S):
        tail = teleop.output()[-600:]
        teleop.close()
        raise CheckError(f"teleop never showed 'bridge walking' in {TELEOP_READY_TIMEOUT_S:.0f} s: {tail!r}")
    return teleop


@dataclass
class CheckResult:
    distance_m: float = 0.0
    falls: int | None = None
    sim_rtf: float = math.nan
    release_zero_cmd_s: float = math.inf
    release_stop_s: float = math.inf
    quiet_stop_s: float = math.inf
    cmd_vel_timeout_s: float = CMD_VEL_TIMEOUT_S
    q_sent_zero: bool = False
    teleop_rc: int | None = None
    sim_rc: int | None = None
    sim_summary: str = ""
    ignored_msgs: int = 0  # odom, cmd_vel, diagnostics the observer did not believe (drive_observer)
    error: str = ""

    @property
    def ok(self) -> bool:
        return (
            not self.error
            and self.distance_m > MIN_DISTANCE_M
            and self.falls == 0
            and self.release_zero_cmd_s <= self.cmd_vel_timeout_s
            and self.release_stop_s <= STOP_LIMIT_S
            and self.quiet_stop_s <= STOP_LIMIT_S
            and self.q_sent_zero
            and self.teleop_rc == 0
            and self.sim_rc == 0
        )

    def line(self) -> str:
        return (
            f"distance_m={self.distance_m:.2f} falls={self.falls} sim_rtf={self.sim_rtf:.2f} "
            f"release_zero_cmd_s={self.release_zero_cmd_s:.2f} release_stop_s={self.release_stop_s:.2f} "
            f"quiet_stop_s={self.quiet_stop_s:.2f} cmd_vel_timeout_s={self.cmd_vel_timeout_s:g} "
            f"teleop_rc={self.teleop_rc} sim_rc={self.sim_rc} ignored_msgs={self.ignored_msgs} "
            f"ok={str(self.ok).lower()}"
        )


def drive_phases(
    result: CheckResult, observer: DriveObserver, env: dict[str, str], args: argparse.Namespace
) -> None:
    """Steps 2-5 of the module doc; fills result."""
    with start_teleop(args.policy, env) as teleop:
        print(f"teleop up; holding w for {args.hold:g} s", flush=True)
        first, last = hold_while_watching(teleop, "w", args.hold, observer)
        watch(observer, SETTLE_S)
        result.distance_m = path_length_m(*observer.odom_arrays(first, last))
        result.sim_rtf = observer.mean_rtf(first, last)
        result.release_zero_cmd_s = observer.first_zero_cmd_after(last) - last
        result.release_stop_s = stop_after_s(*observer.odom_arrays(last), last)
        print(
            f"released after {last - first:.1f} s: {result.distance_m:.2f} m (sim real-time factor "
            f"{result.sim_rtf:.2f}); zero sent after {result.release_zero_cmd_s:.2f} s, standing after "
            f"{result.release_stop_s:.2f} s",
            flush=True,
        )
        print(f"holding w {QUIET_HOLD_S:g} s, then freezing the teleop (SIGSTOP: no zero)", flush=True)
        hold_while_watching(teleop, "w", QUIET_HOLD_S, observer)
        teleop.freeze()
        try:
            observer.spin_for(0.2)  # what it sent before it froze has arrived
            final = observer.cmd_vel[-1] if observer.cmd_vel else None
            if final is None or not any(final[1:]):
                raise CheckError(f"the frozen teleop's last cmd_vel was {final}, not the held forward")
            watch(observer, SETTLE_S)
            result.quiet_stop_s = stop_after_s(*observer.odom_arrays(final[0]), final[0])
        finally:
            teleop.thaw()
        print(f"publisher quiet: standing after {result.quiet_stop_s:.2f} s; thawed", flush=True)
        watch(observer, 1.0)
        teleop.type("q")
        result.teleop_rc = teleop.wait(10.0)
        watch(observer, 0.5)
        final = observer.cmd_vel[-1] if observer.cmd_vel else None
        result.q_sent_zero = final is not None and not any(final[1:])
        print(f"q: teleop exit code {result.teleop_rc}, last cmd_vel {final[1:] if final else None}")


def run_check(args: argparse.Namespace, domain_id: int, out: Path) -> CheckResult:
    result = CheckResult()
    env = ros_environment(domain_id)
    sim_args = ["--commands", "external", "--headless", "--out", str(out), "--course", args.course]
    if args.policy:
        sim_args += ["--policy", args.policy]
    sim = ManagedProcess(NodeSpec("solo12_sim", "bringup", args=tuple(sim_args)), env, out)
    observer = None
    try:
        print(f"ROS_DOMAIN_ID={domain_id}; starting the sim (bringup --commands external) ...", flush=True)
        deadline = time.monotonic() + SIM_READY_TIMEOUT_S
        while READY_LINE not in sim.output():
            if not sim.alive() or time.monotonic() > deadline:
                raise CheckError(f"sim not ready (rc={sim.returncode()}): {sim.output()[-800:]!r}")
            time.sleep(0.2)
        observer = DriveObserver(domain_id)
        wait_for_walking(observer)
        drive_phases(result, observer, env, args)
    except CheckError as exc:
        result.error = str(exc)
    finally:
        if observer is not None:
            result.ignored_msgs = sum(observer.ignored.values())
            observer.close()
        sim.send_sigint()  # the user's Ctrl-C
        if not sim.wait(SIM_STOP_TIMEOUT_S):
            sim.kill()
        result.sim_rc = sim.returncode()
        lines = sim.output().strip().splitlines()
        sim.close_log()
    result.sim_summary = lines[-1] if lines and lines[-1].startswith("distance_m=") else ""
    falls = re.search(r"\bfalls=(\d+)", result.sim_summary)
    result.falls = int(falls.group(1)) if falls else None
    ended_early = [line for line in lines if line.startswith("course ended early")]
    if ended_early and not result.error:
        result.error = ended_early[0]
    if not result.sim_summary and not result.error:
        result.error = "the sim printed no summary line"
    return result


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="solo12_sim.drive_check", description=__doc__.split("\n\n")[0])
    parser.add_argument("--hold", type=float, default=HOLD_S, help=f"seconds w is held (default {HOLD_S:g})")
    parser.add_argument("--course", default="flat", help="terrain course (default: flat)")
    parser.add_argument("--policy", default=None, help="policy bundle dir (default: the shipped one)")
    parser.add_argument("--out", type=Path, default=None, help="dir for the sim's logs (default: a temp dir)")
    return parser.parse_args(argv)


def main(argv: list[str] | None = None, domain_id: int | None = None) -> int:
    """domain_id: the caller's (a test's); else ROS_DOMAIN_ID if set, else a free one claimed here."""
    args = parse_args(argv)
    if not args.hold > 1.0:
        print(f"--hold must be > 1 s, got {args.hold}", file=sys.stderr)
        return 2
    out = args.out or Path(tempfile.mkdtemp(prefix="solo12_drive_check_"))
    out.mkdir(parents=True, exist_ok=True)
    claim = None
    if domain_id is None and os.environ.get("ROS_DOMAIN_ID", "").strip():
        domain_id = int(os.environ["ROS_DOMAIN_ID"])
    elif domain_id is None:
        claim = DomainClaim()
        domain_id = claim.domain_id
    try:
        # Ctrl-C/SIGTERM as KeyboardInterrupt also when started with SIGINT ignored (`&`, nohup):
        # run_check's finally then stops the sim as a user would.
        with StopSignals(interrupting=True):
            result = run_check(args, domain_id, out)
    finally:
        if claim is not None:
            claim.release()
    if result.error:
        print(f"drive-check failed: {result.error}", file=sys.stderr)
    print(f"sim summary: {result.sim_summary or '(none)'}; logs in {out}", flush=True)
    print(result.line(), flush=True)
    return 0 if result.ok else 1


if __name__ == "__main__":
    sys.exit(main())
