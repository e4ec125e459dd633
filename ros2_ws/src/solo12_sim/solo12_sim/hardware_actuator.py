"""hardware_node on the PyBullet SOLO12 as a stack session's actuator, in place of sim_node.

The hardware driver's own 1 kHz loop (motor mapping, limits, command acceptance and watchdog)
against the PyBullet SOLO12, whose simulated drivers keep wall time: every other node of the
stack runs unchanged, which is what the topic contract promises. The shipped robot config is
copied with the session's command timeout (the robot's is 50 ms; on this VM class a session uses
sim_stack.SIM_WATCHDOG_S, for the host's stalls), and joint_states/imu go out at 250 Hz, odom at
125 Hz, as sim_node publishes them.
"""

from __future__ import annotations

from pathlib import Path

import yaml
from solo12_hardware.hardware_config import default_config_path

from solo12_sim.stack_supervisor import NodeSpec

# The status name of hardware_node's diagnostics (sim_node's is "sim").
DIAGNOSTICS_NAME = "hardware_node: loop"


def robot_command_timeout_s() -> float:
    """The shipped robot config's command watchdog (s): what hardware_node runs on the robot."""
    return float(yaml.safe_load(default_config_path().read_text())["watchdogs"]["command_timeout_s"])


def hardware_actuator(config_dir: Path, command_timeout_s: float | None) -> NodeSpec:
    """The NodeSpec of hardware_node (adapter pybullet), its config written into config_dir;
    command_timeout_s None keeps the shipped config's (the robot's)."""
    config = yaml.safe_load(default_config_path().read_text())
    if command_timeout_s is not None:
        config["watchdogs"]["command_timeout_s"] = command_timeout_s
    path = Path(config_dir) / "solo12_hardware_session.yaml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(config))
    params = {"adapter": "pybullet", "config": str(path), "publish_rate_hz": 250.0, "odom_rate_hz": 125.0}
    return NodeSpec("solo12_hardware", "hardware_node", params)
