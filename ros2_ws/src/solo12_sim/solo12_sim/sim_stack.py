"""The simulated stack, described once: its nodes in start order and the parameters they start with.

Read by both ways of starting it: launch/solo12_sim.launch.py (`ros2 launch`, the apt route)
and stack_supervisor.stack_nodes, behind StackSession (bringup: `make demo`, `make sim`;
bench_loop, the evaluation and the sim-in-the-loop tests). tests/test_sim_stack_launch.py
holds the launch file's nodes and parameters equal to the session's.

A node's parameters, in increasing precedence: its fixed ones here (the simulation's
watchdogs), then the stack's arguments it takes (STACK_ARGUMENTS: `course`, `policy`, `gui`,
each a parameter of the same name), then a caller's own (bringup's --param). Plain data,
ROS-free, so a launch file can import it without starting anything.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

# The bridge's and the policy's watchdogs (joint states 20 ms, IMU 50 ms, targets 50 ms) are
# set for the real robot, whose loop runs on a dedicated core. On this 2-core VM class a plain
# Python thread that sleeps 1 ms, with nothing else running, is stalled by the host far beyond
# them (measured over 30 s: 22 gaps > 50 ms, 6 > 100 ms, max 155 ms), so the hardware figures
# damp a healthy sim stack every few seconds. The simulated stack therefore runs them with
# 0.25 s: a dead policy is still damped within ~0.25 s. (sim_node's own command timeout
# defaults to the same 0.25 s, for the same reason: sim_node.DEFAULT_COMMAND_TIMEOUT_S.)
SIM_WATCHDOG_S = 0.25


@dataclass(frozen=True)
class StackNode:
    package: str
    executable: str
    parameters: Mapping[str, object] = field(default_factory=dict)  # fixed for the simulated stack
    takes: tuple[str, ...] = ()  # stack arguments passed on as the parameter of the same name
    # Started by the launch file only (its `description` argument): nothing in a session reads
    # robot_description, and a process less matters on a 2-core machine.
    launch_only: bool = False


# name -> (launch default, description). A session passes only the arguments it is given;
# for one it leaves out the node's own parameter default applies (the same values).
STACK_ARGUMENTS: dict[str, tuple[str, str]] = {
    "course": ("flat", "terrain course of sim_node and heightmap_node (courses/ name or YAML path)"),
    "policy": ("", "policy bundle dir (empty: the shipped policies/solo12_flat)"),
    "gui": ("true", "PyBullet GUI of sim_node"),
}

SIM_STACK: tuple[StackNode, ...] = (
    # Sensors first, then their consumers, the bridge last; sim_node and heightmap_node must
    # build the same course.
    StackNode("solo12_sim", "sim_node", takes=("course", "gui")),
    StackNode("solo12_terrain_classifier", "heightmap_node", takes=("course",)),
    StackNode("solo12_terrain_classifier", "classifier_node"),
    StackNode(
        "solo12_policy",
        "policy_node",
        {
            "joint_state_timeout_s": SIM_WATCHDOG_S,
            "imu_timeout_s": SIM_WATCHDOG_S,
            "odom_timeout_s": SIM_WATCHDOG_S,
        },
        takes=("policy",),
    ),
    StackNode(
        "solo12_pd_bridge",
        "pd_bridge_node",
        {
            "joint_state_timeout_s": SIM_WATCHDOG_S,
            "imu_timeout_s": SIM_WATCHDOG_S,
            "target_timeout_s": SIM_WATCHDOG_S,
        },
    ),
    StackNode("solo12_description", "description_node", launch_only=True),
)

SESSION_NODES: tuple[StackNode, ...] = tuple(node for node in SIM_STACK if not node.launch_only)


def node_parameters(node: StackNode, arguments: Mapping[str, object]) -> dict[str, object]:
    """`node`'s fixed parameters, then those of `arguments` it takes (values of any kind: the
    launch file's are substitutions). An argument missing from `arguments` is not passed."""
    taken = {name: arguments[name] for name in node.takes if name in arguments}
    return {**node.parameters, **taken}
