"""Start and end the stack's nodes (sim_stack) as separate processes from the colcon install (ROS-free).

One helper for `bringup`, `bench_loop` and the sim-in-the-loop tests. Each
node is found the way `ros2 run PKG EXE` finds it (ament index prefix, then
lib/PKG/EXE), runs in its own session (so a Ctrl-C in the terminal reaches
only the supervisor, which then ends the nodes in order), and writes stdout
and stderr to its own log file. Stopping is SIGINT (the nodes' clean
shutdown path), then SIGKILL to the whole process group after a timeout, so
no node outlives the supervisor; a node starts with the default SIGINT/SIGTERM
dispositions whatever the supervisor inherited, so the SIGINT always counts.
"""

from __future__ import annotations

import ctypes
import fcntl
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from solo12_node_kit.dds_environment import loopback_udp_environment
from solo12_node_kit.stop_signals import reset_in_child

from solo12_sim.sim_stack import SESSION_NODES, node_parameters

# Outside the 1..100 range the tests lock, so a demo never lands in a test's graph. Two demos
# at once on one machine each claim their own id from DEFAULT_DOMAIN_IDS (a file lock each).
DEFAULT_DOMAIN_ID = 142
DEFAULT_DOMAIN_IDS = range(DEFAULT_DOMAIN_ID, DEFAULT_DOMAIN_ID + 30)
_LOCK_DIR = Path(tempfile.gettempdir()) / "solo12_ros_domain_locks"
PR_SET_PDEATHSIG = 1  # <linux/prctl.h>
# Loaded here, not in the forked child: dlopen after fork can deadlock on a lock another thread held.
_LIBC = ctypes.CDLL(None, use_errno=True) if sys.platform.startswith("linux") else None


class DomainClaim:
    """A ROS_DOMAIN_ID of `ids` (default DEFAULT_DOMAIN_IDS) held (flock) until release() or exit.

    The same lock files as the tests' domains (tests/ros_harness.py), so no two sessions or
    tests on one machine share a domain; RuntimeError (one line) when every id is taken.
    """

    def __init__(self, ids: Iterable[int] = DEFAULT_DOMAIN_IDS) -> None:
        ids = tuple(ids)
        _LOCK_DIR.mkdir(exist_ok=True)
        for domain_id in ids:
            handle = open(_LOCK_DIR / f"{domain_id}.lock", "w")
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                handle.close()
                continue
            self.domain_id = domain_id
            self._handle = handle
            return
        if len(ids) == 1:
            raise RuntimeError(
                f"ROS_DOMAIN_ID {ids[0]} is taken by another session or test on this machine; "
                "give this one its own (ROS_DOMAIN_ID=N for it and for whatever talks to it)"
            )
        raise RuntimeError(f"every ROS_DOMAIN_ID in {ids[0]}..{ids[-1]} is taken; set ROS_DOMAIN_ID")

    def release(self) -> None:
        if not self._handle.closed:
            fcntl.flock(self._handle, fcntl.LOCK_UN)
            self._handle.close()


@dataclass(frozen=True)
class NodeSpec:
    """One node of the stack: where it lives and the parameters it starts with."""

    package: str
    executable: str
    params: Mapping[str, object] = field(default_factory=dict)
    args: tuple[str, ...] = ()  # command-line arguments before --ros-args (e.g. bringup's options)
    essential: bool = True  # sim_stack.StackNode.essential: its loss stops the stack (after damping)
    stop_rank: int = 0  # sim_stack.StackNode.stop_rank: lower ranks are stopped first

    @property
    def label(self) -> str:
        return self.executable


def stack_nodes(
    policy_dir: str | None = None,
    course: str | None = None,
    node_params: Mapping[str, Mapping[str, object]] | None = None,
    gui: bool | None = None,
) -> list[NodeSpec]:
    """The session's nodes of the stack description (sim_stack), in start order, with their parameters.

    course goes to sim_node and heightmap_node (both must build the same terrain), policy_dir to
    policy_node, gui to sim_node (None: not passed, the node's default); node_params adds or
    overrides parameters by executable name (the simulation's watchdog values included).
    """
    extra = dict(node_params or {})
    executables = [node.executable for node in SESSION_NODES]
    unknown = set(extra) - set(executables)
    if unknown:
        raise ValueError(f"parameters for unknown node(s) {sorted(unknown)}; nodes: {executables}")
    given = {"course": course, "policy": None if policy_dir is None else str(policy_dir), "gui": gui}
    arguments = {name: value for name, value in given.items() if value is not None}
    return [
        NodeSpec(
            node.package,
            node.executable,
            {**node_parameters(node, arguments), **extra.get(node.executable, {})},
            essential=node.essential,
            stop_rank=node.stop_rank,
        )
        for node in SESSION_NODES
    ]


def executable_path(package: str, executable: str) -> Path:
    """Where `ros2 run package executable` finds it; a clear error when it is not installed."""
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix

    try:
        prefix = Path(get_package_prefix(package))
    except PackageNotFoundError:
        raise FileNotFoundError(
            f"package {package!r} is not in the ament index: run `make setup` and source the install"
        ) from None
    path = prefix / "lib" / package / executable
    if not path.is_file() or not os.access(path, os.X_OK):
        raise FileNotFoundError(f"{package}/{executable}: no executable at {path} (run `make setup`)")
    return path


def ros_environment(domain_id: int | None = None, base: Mapping[str, str] | None = None) -> dict[str, str]:
    """Environment for the nodes: domain_id if given, else the base's ROS_DOMAIN_ID; Fast DDS on
    loopback UDP only (solo12_node_kit.dds_environment: this host, no shared memory).

    With neither, ROS_DOMAIN_ID is DEFAULT_DOMAIN_ID (StackSession claims a free one instead).
    """
    env = loopback_udp_environment(base)
    if domain_id is not None:
        env["ROS_DOMAIN_ID"] = str(domain_id)
    else:
        env.setdefault("ROS_DOMAIN_ID", str(DEFAULT_DOMAIN_ID))
    env["PYTHONUNBUFFERED"] = "1"
    return env


def _param_text(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def node_command(spec: NodeSpec) -> list[str]:
    cmd = [str(executable_path(spec.package, spec.executable)), *spec.args]
    if spec.params:
        cmd.append("--ros-args")
        for key, value in spec.params.items():
            cmd += ["-p", f"{key}:={_param_text(value)}"]
    return cmd


def _interrupt_when_parent_dies() -> None:
    """In the child before exec (Linux): SIGINT when the supervising thread dies, however it dies.

    The nodes run in their own sessions (a Ctrl-C in the terminal reaches the supervisor only,
    which stops them in order), so without this a supervisor killed by SIGTERM or SIGKILL left
    five orphaned nodes running (seen: `pkill -f evaluation.make_tables`). SIGINT is a clean stop
    for every node. Elsewhere than Linux nothing happens.

    The child also gets the default SIGINT/SIGTERM dispositions back: a supervisor started with
    `&` or nohup ignores SIGINT, an ignored signal survives exec, and a node still importing
    would then ignore both this death signal and the supervisor's own stop (measured: heightmap
    node SIGKILLed after 5 s; a killed supervisor's child left running).
    """
    reset_in_child()
    if _LIBC is not None:
        _LIBC.prctl(PR_SET_PDEATHSIG, int(signal.SIGINT), 0, 0, 0)


class ManagedProcess:
    """One running node with its own log file."""

    def __init__(self, spec: NodeSpec, env: Mapping[str, str], log_dir: Path) -> None:
        self.spec = spec
        self.log_path = Path(log_dir) / f"{spec.label}.log"
        self._log = open(self.log_path, "wb")
        self.proc = subprocess.Popen(
            node_command(spec),
            env=dict(env),
            stdout=self._log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
            preexec_fn=_interrupt_when_parent_dies,
        )

    @property
    def pid(self) -> int:
        return self.proc.pid

    def alive(self) -> bool:
        return self.proc.poll() is None

    def returncode(self) -> int | None:
        return self.proc.poll()

    def output(self) -> str:
        self._log.flush()
        return self.log_path.read_text(errors="replace")

    def send_sigint(self) -> None:
        if self.alive():
            self.proc.send_signal(signal.SIGINT)

    def kill(self) -> None:
        """SIGKILL the node's whole process group (it ran in its own session)."""
        if self.alive():
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        self.proc.wait()

    def wait(self, timeout_s: float) -> bool:
        try:
            self.proc.wait(timeout=timeout_s)
            return True
        except subprocess.TimeoutExpired:
            return False

    def close_log(self) -> None:
        if not self._log.closed:
            self._log.close()


class StackSupervisor:
    """Starts nodes, watches that they live, ends them all (also as a context manager)."""

    def __init__(self, specs: Iterable[NodeSpec], log_dir: Path, env: Mapping[str, str]) -> None:
        self.specs = list(specs)
        self.log_dir = Path(log_dir)
        self.env = dict(env)
        self.processes: dict[str, ManagedProcess] = {}
        self.stopped_at: dict[str, float] = {}  # label -> monotonic time stop_all saw it exit

    def start(self) -> None:
        self.log_dir.mkdir(parents=True, exist_ok=True)
        try:
            for spec in self.specs:
                self.processes[spec.label] = ManagedProcess(spec, self.env, self.log_dir)
        except BaseException:
            self.stop_all()  # a node that did start must not be left behind
            raise

    def __getitem__(self, label: str) -> ManagedProcess:
        return self.processes[label]

    def dead(self) -> list[str]:
        """Labels of nodes that have exited, with their exit codes, e.g. 'policy_node (rc=1)'."""
        return [f"{label} (rc={p.returncode()})" for label, p in self.processes.items() if not p.alive()]

    def last_lines(self, label: str, count: int = 5) -> str:
        lines = self.processes[label].output().strip().splitlines()
        return "\n".join(lines[-count:])

    def stop(self, label: str, sigint_timeout_s: float = 5.0) -> int | None:
        process = self.processes[label]
        process.send_sigint()
        if not process.wait(sigint_timeout_s):
            process.kill()
        process.close_log()
        return process.returncode()

    def stop_all(self, sigint_timeout_s: float = 5.0) -> dict[str, int | None]:
        """End every node in waves of NodeSpec.stop_rank (sim_stack: the policy and the nodes that
        feed it, then the bridge, then the actuator): SIGINT to a wave, wait until it has exited
        (SIGKILL after sigint_timeout_s), then the next. So the bridge damps (its shutdown) while
        the actuator still runs, and no policy target arrives after the bridge's damping.

        Returns the exit codes in stop order; `stopped_at` keeps when each exit was seen."""
        ranks = sorted({p.spec.stop_rank for p in self.processes.values()})
        order: list[str] = []
        for rank in ranks:
            wave = [label for label, p in self.processes.items() if p.spec.stop_rank == rank]
            for label in wave:
                self.processes[label].send_sigint()
            deadline = time.monotonic() + sigint_timeout_s
            for label in wave:
                process = self.processes[label]
                if not process.wait(max(0.0, deadline - time.monotonic())):
                    process.kill()
                self.stopped_at.setdefault(label, time.monotonic())
                process.close_log()
            order += wave
        return {label: self.processes[label].returncode() for label in order}

    def __enter__(self) -> StackSupervisor:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop_all()
