"""Helpers for tests that talk to real nodes over real DDS.

Every test gets its own ROS_DOMAIN_ID (held with a file lock, so concurrent
pytest runs on one machine never share one) and localhost-only discovery, and
every process a test starts is ended by the test. Executables are found the way
`ros2 run PKG EXE` finds them: the package prefix from the ament index, then
lib/PKG/EXE.
"""

from __future__ import annotations

import ast
import atexit
import contextlib
import fcntl
import os
import signal
import subprocess
import tempfile
import time
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterator
from pathlib import Path

from ament_index_python.packages import get_package_prefix
from solo12_node_kit.dds_environment import PROFILE_VARIABLE, loopback_udp_environment

REPO = Path(__file__).resolve().parent.parent
SRC = REPO / "ros2_ws" / "src"
_LOCK_DIR = Path(tempfile.gettempdir()) / "solo12_ros_domain_locks"
# Domain ids 1..100: 0 is the default a user's own ROS graph uses.
_DOMAIN_IDS = range(1, 101)


@contextlib.contextmanager
def unique_domain_id() -> Iterator[int]:
    """Hold a ROS_DOMAIN_ID no other process on this machine holds."""
    _LOCK_DIR.mkdir(exist_ok=True)
    start = os.getpid() % len(_DOMAIN_IDS)
    for offset in range(len(_DOMAIN_IDS)):
        domain_id = _DOMAIN_IDS[(start + offset) % len(_DOMAIN_IDS)]
        handle = open(_LOCK_DIR / f"{domain_id}.lock", "w")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.close()
            continue
        try:
            yield domain_id
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)
            handle.close()
        return
    raise RuntimeError("no free ROS_DOMAIN_ID in 1..100")


def package_name(package_dir: Path) -> str:
    return ET.parse(package_dir / "package.xml").getroot().findtext("name").strip()


def _console_scripts(setup_py: Path) -> list[str]:
    """Executable names from the console_scripts entry points of one setup.py (parsed, not run)."""
    tree = ast.parse(setup_py.read_text(), filename=str(setup_py))
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "setup":
            for keyword in node.keywords:
                if keyword.arg == "entry_points":
                    try:
                        entry_points = ast.literal_eval(keyword.value)
                    except ValueError as error:
                        raise AssertionError(f"{setup_py}: entry_points must be a literal dict") from error
                    scripts = entry_points.get("console_scripts", [])
                    return [spec.split("=", 1)[0].strip() for spec in scripts if spec.strip()]
            return []
    raise AssertionError(f"{setup_py}: no setup() call found")


def declared_executables() -> list[tuple[str, str]]:
    """(package, executable) of every console_script of every package under ros2_ws/src."""
    found = []
    for setup_py in sorted(SRC.glob("*/setup.py")):
        package = package_name(setup_py.parent)
        found += [(package, exe) for exe in _console_scripts(setup_py)]
    return found


def ros_env(domain_id: int, **extra: str) -> dict[str, str]:
    """The environment for a node under test: own domain, this host only (Fast DDS on loopback
    UDP, solo12_node_kit.dds_environment)."""
    env = loopback_udp_environment({k: v for k, v in os.environ.items() if k != PROFILE_VARIABLE})
    env.update(ROS_DOMAIN_ID=str(domain_id), PYTHONUNBUFFERED="1")
    env.update(extra)
    return env


def executable_path(package: str, executable: str) -> Path:
    """Where `ros2 run package executable` would find the executable."""
    path = Path(get_package_prefix(package)) / "lib" / package / executable
    if not path.is_file() or not os.access(path, os.X_OK):
        raise FileNotFoundError(f"{package}/{executable}: no executable at {path}")
    return path


_NODE_LOGS: list[Path] = []  # NodeProcess output files, removed when the test run ends


@atexit.register
def _remove_node_logs() -> None:
    # Tests read a node's output after its process ended (and print it when they fail), so the
    # files stay for the run; afterwards nothing of a test run is left in the temp directory.
    for path in _NODE_LOGS:
        path.unlink(missing_ok=True)


class NodeProcess:
    """One node started from the colcon install, output kept in a file until the run ends."""

    def __init__(
        self,
        package: str,
        executable: str,
        domain_id: int,
        params: dict[str, object] | None = None,
        args: list[str] | None = None,
        env: dict[str, str] | None = None,
    ) -> None:
        cmd = [str(executable_path(package, executable)), *(args or [])]
        if params:
            cmd += ["--ros-args"] + [x for k, v in params.items() for x in ("-p", f"{k}:={_param(v)}")]
        self.name = f"{package}/{executable}"
        self._log = tempfile.NamedTemporaryFile(prefix=f"{executable}-", suffix=".log", delete=False)
        _NODE_LOGS.append(Path(self._log.name))
        self.proc = subprocess.Popen(
            cmd,
            env=env or ros_env(domain_id),
            stdout=self._log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
        )

    def output(self) -> str:
        return Path(self._log.name).read_text(errors="replace")

    def alive(self) -> bool:
        return self.proc.poll() is None

    def wait_for_output(self, text: str, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if text in self.output():
                return True
            if not self.alive():
                return text in self.output()
            time.sleep(0.05)
        return False

    def stop(self, timeout_s: float = 5.0) -> int:
        """SIGINT, as Ctrl-C would; SIGKILL the whole group if it lingers."""
        if self.alive():
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
                return -9
        return self.proc.returncode

    def kill(self) -> None:
        if self.alive():
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait()

    def __enter__(self) -> NodeProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
        self.kill()


def _param(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


class ProbeNode:
    """An rclpy node in the test process, on the test's own domain.

    Spun by rclpy's C++ EventsExecutor, as the stack's nodes are (solo12_node_kit.executor):
    Python's SingleThreadedExecutor costs ~0.6 ms of CPU per message, so a probe taking the
    sim's 200 Hz joint states and IMU while its timers stand in for the bridge took CPU the
    nodes under test then missed on the 2-core machine (their 0.25 s watchdogs tripped)."""

    def __init__(self, domain_id: int, name: str = "test_probe") -> None:
        import rclpy
        from solo12_node_kit.executor import events_executor

        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = events_executor(self.context)
        self.executor.add_node(self.node)

    def spin_for(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.01)

    def spin_until(self, predicate: Callable[[], bool], timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if predicate():
                return True
            self.executor.spin_once(timeout_sec=0.01)
        return predicate()

    def close(self) -> None:
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
