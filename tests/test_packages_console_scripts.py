"""Every console_script of every ROS package: built by colcon, found like `ros2 run`, clean on SIGINT.

The workspace is built with colcon into a temporary folder (never the shared
ros2_ws/install), then each executable declared in any ros2_ws/src/*/setup.py
is looked up the way `ros2 run PKG EXE` does (the first AMENT_PREFIX_PATH
entry whose ament index lists PKG, then lib/PKG/EXE), started with that
install's environment on the test's own ROS domain, and interrupted with
SIGINT once it is up. A node must then exit 0 within 5 s, without a Python
traceback or a callback exception logged by the executor. An executable that
cannot run here (e.g. a hardware driver with no robot) may instead exit by
itself, non-zero, with a short reason.

The list of executables is read from the setup.py files, so it grows by itself
as nodes land.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import pytest
from ros_harness import REPO, SRC, declared_executables, package_name, ros_env

COLCON = REPO / ".venv" / "bin" / "colcon"
SIGINT_EXIT_TIMEOUT_S = 5.0
# How long a node may take to appear in the ROS graph on a loaded 2-core
# machine (imports of torch, mujoco); a functional timeout, not a benchmark.
STARTUP_TIMEOUT_S = 40.0
# An executable that prints but never joins the graph gets this long after
# its first output before the SIGINT.
QUIET_GRACE_S = 2.0
MAX_REASON_LINES = 3

pytestmark = pytest.mark.ros


EXECUTABLES = declared_executables()
# bringup opens the PyBullet GUI by default, and a test machine has no display: sim_node then
# exits, and bringup's own failure raced the test's SIGINT (once it died by the SIGINT during
# interpreter shutdown, rc -2). Headless, it runs the real stack until the SIGINT stops it.
EXTRA_ARGS = {("solo12_sim", "bringup"): ["--headless"]}


def test_every_package_is_listed():
    # A package without console scripts still has to parse; the list is not empty once one node exists.
    packages = {package_name(p.parent) for p in SRC.glob("*/setup.py")}
    assert "solo12_description" in packages
    assert ("solo12_description", "description_node") in EXECUTABLES


@pytest.fixture(scope="module")
def colcon_install(tmp_path_factory) -> Path:
    """The workspace built by colcon into a fresh temporary folder; returns the install prefix."""
    root = tmp_path_factory.mktemp("colcon")
    cmd = [
        str(COLCON),
        "--log-base",
        str(root / "log"),
        "build",
        "--base-paths",
        str(SRC),
        "--build-base",
        str(root / "build"),
        "--install-base",
        str(root / "install"),
        "--event-handlers",
        "console_direct-",
    ]
    result = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, env=_env_without_repo_install())
    assert result.returncode == 0, f"colcon build failed:\n{result.stdout[-4000:]}\n{result.stderr[-4000:]}"
    return root / "install"


def _env_without_repo_install() -> dict[str, str]:
    """os.environ minus the repo's own ros2_ws/install, so only the temporary install is found."""
    own = str(REPO / "ros2_ws" / "install")
    env = dict(os.environ)
    for var in ("AMENT_PREFIX_PATH", "COLCON_PREFIX_PATH", "PYTHONPATH", "PATH", "LD_LIBRARY_PATH"):
        if var in env:
            kept = [p for p in env[var].split(os.pathsep) if p and not p.startswith(own)]
            env[var] = os.pathsep.join(kept)
    return env


def _sourced_env(install: Path) -> dict[str, str]:
    """The environment after `source install/setup.bash`."""
    out = subprocess.run(
        ["bash", "-c", f'set +u; source "{install}/setup.bash" && env -0'],
        env=_env_without_repo_install(),
        capture_output=True,
        check=True,
    ).stdout
    pairs = (item.split(b"=", 1) for item in out.split(b"\0") if b"=" in item)
    return {k.decode(): v.decode() for k, v in pairs}


def _ros2_run_lookup(env: dict[str, str], package: str, executable: str) -> Path:
    """What `ros2 run` resolves: the first prefix whose ament index lists the package, then lib/PKG/EXE."""
    for prefix in env.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        marker = Path(prefix) / "share" / "ament_index" / "resource_index" / "packages" / package
        if prefix and marker.is_file():
            return Path(prefix) / "lib" / package / executable
    raise AssertionError(f"package {package} is in no ament index on AMENT_PREFIX_PATH")


def _graph_nodes(probe) -> set[str]:
    return {name for name, _ns in probe.node.get_node_names_and_namespaces()}


@pytest.mark.parametrize(("package", "executable"), EXECUTABLES, ids=[f"{p}/{e}" for p, e in EXECUTABLES])
def test_console_script_runs_and_stops_cleanly(
    colcon_install, domain_id, probe, tmp_path, package, executable
):
    env = _sourced_env(colcon_install)
    path = _ros2_run_lookup(env, package, executable)
    assert path.is_relative_to(colcon_install), f"{path} is not from the temporary install"
    assert path.is_file() and os.access(path, os.X_OK), (
        f"`ros2 run {package} {executable}`: no executable {path}"
    )

    # Only what the harness changes (own domain, localhost discovery): ros_env copies os.environ,
    # whose PYTHONPATH and AMENT_PREFIX_PATH point at the repo's own install.
    env.update({k: v for k, v in ros_env(domain_id).items() if os.environ.get(k) != v})
    before = _graph_nodes(probe)
    log_path = tmp_path / f"{executable}.log"
    with open(log_path, "w") as log:
        proc = subprocess.Popen(
            [str(path), *EXTRA_ARGS.get((package, executable), [])],
            env=env,
            stdout=log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
        )
    try:
        up = _wait_until_up(proc, probe, before, log_path)
        output = log_path.read_text(errors="replace")
        if proc.poll() is not None:
            _assert_exited_with_reason(proc.returncode, output, f"{package}/{executable}")
            return
        assert up, f"{package}/{executable} neither joined the ROS graph nor printed in {STARTUP_TIMEOUT_S} s"
        proc.send_signal(signal.SIGINT)
        try:
            rc = proc.wait(timeout=SIGINT_EXIT_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            pytest.fail(f"{package}/{executable} still running {SIGINT_EXIT_TIMEOUT_S} s after SIGINT")
        output = log_path.read_text(errors="replace")
        assert "Traceback" not in output, f"{package}/{executable} printed a traceback:\n{output[-3000:]}"
        # The EventsExecutor logs "Exception in '...' callback" when Ctrl-C interrupts a callback.
        assert "Exception in" not in output, (
            f"{package}/{executable} logged a callback exception:\n{output[-3000:]}"
        )
        assert rc == 0, f"{package}/{executable} exited {rc} on SIGINT (must be 0):\n{output[-3000:]}"
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def _wait_until_up(proc: subprocess.Popen, probe, before: set[str], log_path: Path) -> bool:
    """True once a new node is in the graph (or output appeared and a grace passed); False on timeout."""
    deadline = time.monotonic() + STARTUP_TIMEOUT_S
    first_output_at = None
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            return False
        if _graph_nodes(probe) - before:
            # Joined the graph; let it finish its constructor before the signal.
            probe.spin_for(0.5)
            return True
        if first_output_at is None and log_path.stat().st_size > 0:
            first_output_at = time.monotonic()
        if first_output_at is not None and time.monotonic() - first_output_at > QUIET_GRACE_S:
            return True
        probe.spin_for(0.1)
    return False


def _assert_exited_with_reason(rc: int, output: str, name: str) -> None:
    lines = [line for line in output.splitlines() if line.strip()]
    assert rc != 0, f"{name} exited 0 by itself before any SIGINT: a node should keep running"
    assert "Traceback" not in output, f"{name} exited {rc} with a traceback:\n{output[-3000:]}"
    assert lines, f"{name} exited {rc} without saying why"
    assert len(lines) <= MAX_REASON_LINES, (
        f"{name} exited {rc}; the reason should be one line:\n{output[-3000:]}"
    )
