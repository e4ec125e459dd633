"""Table IV attempts through the real ROS stack in PyBullet (sim-to-sim transfer from MuJoCo).

The five nodes (sim_node on the row's course, heightmap_node, classifier_node, policy_node with
the bundle, pd_bridge_node) run as processes from the colcon install through
solo12_sim.stack_session; this process is only the operator: it subscribes odom (and sim_node's
sim/base_contact), publishes cmd_vel and calls the bridge and sim services
(solo12_sim.stack_client).

One stack per row. Before each attempt: pd_bridge/damp, sim/reset (the robot back at the
course's start pose), pd_bridge/stand_up from there (retried when a watchdog aborts it on a
loaded machine), wait for `standing`, pd_bridge/walk; the attempt clock starts when the
bridge reports `walking`. sim/reset always restores the course's own start pose, so on one stack the
attempts vary the command only (protocol.plan_attempts(vary_start=False)); with
restart_per_attempt (table_iv --restart-per-attempt) every attempt gets a fresh stack on a
copy of the course that starts at the attempt's start pose, so start poses vary as in MuJoCo.
The robot is sampled from odom at 50 Hz. Base contact comes from sim_node's sim/base_contact
(std_msgs/Bool, published on every change): a sample has base contact when the base touches
something then or touched it at any moment since the previous sample, so the scorer's
base_contact (the base against a wall, a riser, the ground) sees even a short touch. The
bridge going to `damping` for a tilt beyond its limit is a fall; for a watchdog (stale joint
states, IMU or targets: the stack, not the policy, failed) the attempt is reported as an error
with the bridge's reason. A node that dies ends the row: the attempts not run are reported as
errors, never as numbers.
"""

from __future__ import annotations

import math
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import yaml
from solo12_terrain_classifier.courses import Course, load_course

from evaluation.protocol import AttemptPlan, dropped_off_course, goal_of, heading_commands, left_course
from evaluation.results import AttemptRecord, RowResult
from evaluation.scoring import Trajectory, score_if_decided

SAMPLE_PERIOD_S = 0.02  # 50 Hz odom samples and cmd_vel messages
DECIDE_PERIOD_S = 0.5
STANDING_TIMEOUT_S = 15.0
STAND_UP_TRIES = 4  # a watchdog can abort a stand-up on a loaded machine; the bridge allows retries
SETTLE_AFTER_RESET_S = 0.5  # the damped robot settles on the ground at the start pose


class AttemptSamples:
    """Odom samples of one attempt (lists while running, a Trajectory at the end)."""

    def __init__(self) -> None:
        self.t: list[float] = []
        self.xyz: list[tuple[float, float, float]] = []
        self.height: list[float] = []
        self.roll: list[float] = []
        self.pitch: list[float] = []
        self.fall: list[bool] = []
        self.left: list[bool] = []
        self.contact: list[bool] = []

    def add(
        self,
        t_s: float,
        xyz,
        height_m: float,
        roll: float,
        pitch: float,
        fall: bool,
        left: bool,
        contact: bool = False,
    ) -> None:
        self.t.append(t_s)
        self.xyz.append(tuple(xyz))
        self.height.append(height_m)
        self.roll.append(roll)
        self.pitch.append(pitch)
        self.fall.append(bool(fall or (self.fall[-1] if self.fall else False)))  # once fallen, fallen
        self.left.append(bool(left))
        self.contact.append(bool(contact))

    def __len__(self) -> int:
        return len(self.t)

    def trajectory(self) -> Trajectory:
        xyz = np.asarray(self.xyz, dtype=np.float64).reshape(-1, 3)
        return Trajectory(
            np.asarray(self.t),
            xyz[:, :2].copy(),
            np.asarray(self.height),
            np.asarray(self.roll),
            np.asarray(self.pitch),
            external_fall=np.asarray(self.fall, dtype=bool),
            left_course=np.asarray(self.left, dtype=bool),
            base_contact=np.asarray(self.contact, dtype=bool),
        )


def merge_node_params(*layers: dict[str, dict[str, object]]) -> dict[str, dict[str, object]]:
    merged: dict[str, dict[str, object]] = {}
    for layer in layers:
        for node, params in layer.items():
            merged.setdefault(node, {}).update(params)
    return merged


def parse_node_param(text: str) -> tuple[str, str, object]:
    """'NODE:NAME=VALUE' -> (node, name, value as bool, int, float or str); ValueError otherwise."""
    node, sep, rest = text.partition(":")
    name, eq, raw = rest.partition("=")
    if not (sep and eq and node and name and raw):
        raise ValueError(
            f"node parameter {text!r}: expected NODE:NAME=VALUE, e.g. pd_bridge_node:rate_hz=200"
        )
    value: object = raw
    if raw.lower() in ("true", "false"):
        value = raw.lower() == "true"
    else:
        for kind in (int, float):
            try:
                value = kind(raw)
                break
            except ValueError:
                continue
    return node, name, value


def node_params_from_args(items: list[str]) -> dict[str, dict[str, object]]:
    """Repeated --node-param NODE:NAME=VALUE options as {node: {name: value}}."""
    params: dict[str, dict[str, object]] = {}
    for item in items:
        node, name, value = parse_node_param(item)
        params.setdefault(node, {})[name] = value
    return params


def add_node_param_option(parser) -> None:
    parser.add_argument(
        "--node-param",
        action="append",
        default=[],
        metavar="NODE:NAME=VALUE",
        help="PyBullet stack: extra node parameter (repeatable); recorded with the results",
    )


def _prepare_attempt(session) -> None:
    """Damp, teleport to the start, stand up from there, walk: every attempt starts alike."""
    from solo12_sim.stack_session import StackError

    client = session.require_client()
    client.send_cmd_vel(0.0, 0.0, 0.0)
    ok, message = client.call("damp")  # accepted from any state; stand_up then starts a fresh one
    if not ok:
        raise StackError(f"pd_bridge/damp failed: {message}")
    ok, message = client.call("reset")
    if not ok:
        raise StackError(f"sim/reset failed: {message}")
    client.spin_for(SETTLE_AFTER_RESET_S)
    session.stand_up_and_walk(standing_timeout_s=STANDING_TIMEOUT_S, attempts=STAND_UP_TRIES)


def drive_attempt(
    session, course: Course, plan: AttemptPlan, max_time_s: float | None = None
) -> AttemptRecord:
    """One attempt on a running stack, from its preparation to its final outcome.

    max_time_s caps the course's time limit (smoke runs), as in the MuJoCo runner.
    """
    client = session.require_client()
    _prepare_attempt(session)
    goal = goal_of(course)
    if max_time_s is not None:
        goal = replace(goal, time_limit_s=min(goal.time_limit_s, max_time_s))
    samples = AttemptSamples()
    faults_before = len(_damping_lines(session))
    contact_onsets = client.base_contact_onsets
    start = time.monotonic()
    next_sample = start
    next_decide = start + DECIDE_PERIOD_S
    while True:
        now = time.monotonic()
        t = now - start
        session.check_alive()
        if now >= next_sample:
            b = client.base
            cmd = heading_commands(course, [plan], np.array([[b.x_m, b.y_m]]), np.array([b.yaw_rad]))[0]
            client.send_cmd_vel(*cmd)
            if math.isfinite(b.x_m):
                xyz = (b.x_m, b.y_m, b.z_m)
                ground = float(course.field.height_at(b.x_m, b.y_m))
                damped = client.bridge_state == "damping"
                if damped:
                    reason = _damping_reason(session, faults_before)
                    if not reason.startswith("tilt"):
                        client.send_cmd_vel(0.0, 0.0, 0.0)
                        return AttemptRecord(plan, None, f"bridge watchdog, not a fall: {reason}")
                pose = np.array(xyz)
                fall = damped or bool(dropped_off_course(course, pose)[0])
                left = bool(left_course(course, pose)[0])
                # Touching now, or a touch began (and maybe ended) since the last sample.
                contact = client.base_contact or client.base_contact_onsets > contact_onsets
                contact_onsets = client.base_contact_onsets
                samples.add(t, xyz, b.z_m - ground, b.roll_rad, b.pitch_rad, fall, left, contact)
            next_sample += SAMPLE_PERIOD_S
        if now >= next_decide and len(samples) >= 2:
            result = score_if_decided(samples.trajectory(), goal)
            if result is not None:
                client.send_cmd_vel(0.0, 0.0, 0.0)
                return AttemptRecord(plan, result)
            next_decide += DECIDE_PERIOD_S
        if t > goal.time_limit_s + 2.0 and len(samples) < 2:
            return AttemptRecord(plan, None, "no odom during the attempt")
        client.spin_for(max(0.0, min(next_sample, next_decide) - time.monotonic()))


def _damping_lines(session) -> list[str]:
    process = session.supervisor.processes.get("pd_bridge_node")
    return [line for line in process.output().splitlines() if "-> damping" in line] if process else []


def _damping_reason(session, seen: int, wait_s: float = 0.5) -> str:
    """The reason of the first '-> damping' the bridge logged after `seen` of them (log may lag)."""
    deadline = time.monotonic() + wait_s
    while True:
        lines = _damping_lines(session)
        if len(lines) > seen:
            return lines[seen].split("-> damping: ", 1)[-1]
        if time.monotonic() > deadline:
            return "unknown (no damping line in the bridge log)"
        session.require_client().spin_for(0.05)


def course_with_start(course: Course, plan: AttemptPlan, directory: Path) -> Path:
    """A copy of the course file with the plan's start pose (for a stack started per attempt)."""
    raw = yaml.safe_load(course.path.read_text())
    x, y, yaw = plan.start_pose
    raw["start_pose"] = {"x_m": float(x), "y_m": float(y), "yaw_rad": float(yaw)}
    path = Path(directory) / f"{course.name}_attempt{plan.index}.yaml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    load_course(path)  # ValueError (file, key) if the moved start is not valid
    return path


def run_row_pybullet(
    policy_dir: str,
    course: Course,
    plans: list[AttemptPlan],
    row: str,
    log_dir: Path | None = None,
    domain_id: int | None = None,
    progress=print,
    node_params: dict[str, dict[str, object]] | None = None,
    restart_per_attempt: bool = False,
    max_time_s: float | None = None,
) -> RowResult:
    """All attempts of one row; node logs go to log_dir (a temp dir by default).

    One stack for the row (sim/reset between attempts: the course's own start pose), or with
    restart_per_attempt a fresh stack per attempt on a copy of the course that starts at the
    plan's start pose. node_params: extra node parameters by executable. max_time_s caps the
    course's time limit (smoke runs).
    """
    started = time.monotonic()
    log_dir = Path(log_dir or tempfile.mkdtemp(prefix=f"solo12_eval_{row}_"))
    result = RowResult(row, course.name, "pybullet")
    params = merge_node_params({"sim_node": {"gui": False}}, node_params or {})
    if restart_per_attempt:
        for plan in plans:
            try:
                variant = course_with_start(course, plan, log_dir / "courses")
            except ValueError as exc:
                result.attempts.append(AttemptRecord(plan, None, str(exc)))
                continue
            attempt_logs = log_dir / f"attempt{plan.index}"
            result.attempts += _attempts_on_one_stack(
                policy_dir,
                variant,
                course,
                [plan],
                row,
                attempt_logs,
                domain_id,
                params,
                progress,
                max_time_s,
            )
    else:
        result.attempts += _attempts_on_one_stack(
            policy_dir, course.path, course, plans, row, log_dir, domain_id, params, progress, max_time_s
        )
    result.wall_s = time.monotonic() - started
    return result


def _attempts_on_one_stack(
    policy_dir, course_file, course, plans, row, log_dir, domain_id, params, progress, max_time_s=None
) -> list[AttemptRecord]:
    from solo12_sim.stack_session import StackError, StackSession

    records: list[AttemptRecord] = []
    session = StackSession(
        log_dir,
        domain_id=domain_id,
        policy_dir=str(policy_dir),
        course=str(Path(course_file).resolve()),  # sim_node and heightmap_node build the same terrain from it
        node_params=params,
    )
    try:
        session.start()
        for plan in plans:
            try:
                attempt = drive_attempt(session, course, plan, max_time_s)
            except StackError as exc:
                if session.supervisor.dead():
                    raise
                # The stack lives but would not stand or walk this time: this attempt is an error.
                attempt = AttemptRecord(plan, None, str(exc).splitlines()[0])
            records.append(attempt)
            detail = f" ({attempt.error})" if attempt.error else ""
            progress(f"  {row} attempt {plan.index}: {attempt.outcome}{detail}")
    except StackError as exc:
        reason = str(exc).splitlines()[0]
        progress(f"  {row}: stack failed ({reason}); node logs in {log_dir}")
        records += [AttemptRecord(plan, None, reason) for plan in plans[len(records) :]]
    finally:
        session.stop()
    return records
