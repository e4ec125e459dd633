"""./scripts/ros2: `ros2 run` on the wheels route, resolved through the ament index as ros2cli does."""

from __future__ import annotations

import signal
import subprocess
import time

import pytest
from ros_harness import REPO, executable_path, ros_env

ROS2 = str(REPO / "scripts" / "ros2")


def ros2(*args: str, timeout_s: float = 60.0) -> subprocess.CompletedProcess:
    return subprocess.run([ROS2, *args], capture_output=True, text=True, cwd=REPO, timeout=timeout_s)


def test_unknown_package_or_executable_lists_what_exists():
    result = ros2("run", "solo12_nope", "x")
    assert result.returncode == 1 and result.stdout == ""
    assert result.stderr.count("\n") == 1  # one line
    assert result.stderr.startswith("ros2 run: package 'solo12_nope' not found; packages with executables: ")
    for package in ("solo12_policy", "solo12_sim", "solo12_teleop"):
        assert package in result.stderr

    result = ros2("run", "solo12_policy", "polcy_node")
    assert result.returncode == 1 and result.stderr.count("\n") == 1
    assert (
        result.stderr
        == "ros2 run: no executable 'polcy_node' in package 'solo12_policy'; it has: policy_node\n"
    )


def test_other_verbs_say_what_exists_here():
    result = ros2("topic", "list")
    assert result.returncode == 2 and result.stderr.count("\n") == 1
    assert "only `ros2 run` and `ros2 pkg`" in result.stderr


def test_pkg_lists_the_same_executables_run_finds():
    result = ros2("pkg", "executables", "solo12_teleop")
    assert result.returncode == 0 and result.stdout == "solo12_teleop teleop_keyboard\n"
    assert ros2("pkg", "prefix", "solo12_sim").stdout.strip() == str(
        REPO / "ros2_ws" / "install" / "solo12_sim"
    )
    # --prefix goes before the executable, the arguments after it, as with ros2cli.
    result = ros2("run", "--prefix", "echo", "solo12_teleop", "teleop_keyboard", "--ros-args", "-p", "a:=1")
    assert result.stdout == f"{executable_path('solo12_teleop', 'teleop_keyboard')} --ros-args -p a:=1\n"


@pytest.mark.ros
def test_runs_policy_node_with_a_relative_bundle_and_stops_on_sigint(domain_id, tmp_path):
    log_path = tmp_path / "policy_node.log"
    with open(log_path, "w") as log:
        # The README's line, from the repository root; the exec'd node is this very process.
        proc = subprocess.Popen(
            [ROS2, "run", "solo12_policy", "policy_node", "--ros-args", "-p", "policy:=policies/solo12_flat"],
            cwd=REPO,
            env=ros_env(domain_id),
            stdout=log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
        )
    try:
        up = "policy policies/solo12_flat: 7 obs terms, 48 values, 100 Hz"
        for _ in range(600):  # up to 60 s: torch-free, but a loaded machine
            if up in log_path.read_text() or proc.poll() is not None:
                break
            time.sleep(0.1)
        output = log_path.read_text()
        assert up in output, output[-2000:]
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=10) == 0, log_path.read_text()[-2000:]
        assert "Traceback" not in log_path.read_text()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
