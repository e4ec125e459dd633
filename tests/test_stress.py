"""`make stress` at a tiny duration (issue 14): it runs every phase and its last line parses, on
sim_node and on hardware_node (PyBullet adapter) as the actuator, with either essential kill.

The stress module from the colcon install, as `make stress`, on its own ROS_DOMAIN_ID with
localhost discovery (ros_environment); every node and onlooker is ended by the module (the
session's stop, the onlookers' kill), checked here by the processes left in its group.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest
from ros_harness import REPO, ros_env

pytestmark = [pytest.mark.ros, pytest.mark.slow]


# sim_node with the policy killed last (the bridge damps); either actuator with the bridge killed
# last (its command watchdog latches damping, timed by hardware/state or sim/state).
@pytest.mark.parametrize(("actuator", "kill"), [("sim", "policy"), ("sim", "bridge"), ("hardware", "bridge")])
def test_stress_runs_and_reports(domain_id, tmp_path, actuator, kill):
    env = ros_env(domain_id)
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "solo12_sim.stress",
            "--duration",
            "5",
            "--onlookers",
            "2",
            "--log-dir",
            str(tmp_path / "logs"),
            "--actuator",
            actuator,
            "--kill",
            kill,
        ],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        start_new_session=True,
    )
    lines = proc.stdout.strip().splitlines()
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    figures = dict(item.split("=", 1) for item in lines[-1].split())
    for key in (
        "falls",
        "watchdog_trips",
        "nonfinite_commands",
        "kill_to_damping_ms",
        "onlooker_joins",
        "duration_s",
        f"rej_{actuator}_source",
        "rej_bridge_joint_targets",
        "rej_policy_odom",
        "upright",
    ):
        assert key in figures, (key, lines[-1])
    assert figures["nonfinite_commands"] == "0", lines[-1]
    assert figures["actuator"] == actuator and figures["killed"] == kill, lines[-1]
    if kill == "bridge":  # the latch arrives on the state topic, 0.5 s (the session's timeout) after
        assert 0.0 < float(figures["kill_to_damping_ms"]) < 1500.0, lines[-1]
    assert re.fullmatch(r"\d+", figures["onlooker_joins"]), lines[-1]
    assert [line for line in lines if line.startswith("phase ")], proc.stdout
    assert processes_on_domain(domain_id) == []


def processes_on_domain(domain_id: int) -> list[str]:
    """This user's processes whose environment holds the test's ROS_DOMAIN_ID: what was left."""
    mark = f"ROS_DOMAIN_ID={domain_id}".encode()
    left = []
    for proc in Path("/proc").glob("[0-9]*"):
        try:
            if mark in (proc / "environ").read_bytes().split(b"\0"):
                left.append(f"{proc.name}: {(proc / 'cmdline').read_bytes()[:120]!r}")
        except OSError:
            continue
    return left
