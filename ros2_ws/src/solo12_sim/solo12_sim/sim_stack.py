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
# damp a healthy sim stack every few seconds. The simulated stack therefore runs them, and
# sim_node's command timeout, with 0.5 s. It was 0.25 s until fresh-clone `make test` runs
# showed sim_node's whole output pausing 330-340 ms when a participant joined the walking stack
# (the drive check's teleop: "joint_states 333 ms old" at the policy, then "joint_targets
# stale (258 ms old > 250 ms)" at the bridge, the robot down; 4 such pauses logged). The cause
# was Fast DDS's shared-memory transport, in use although FASTDDS_BUILTIN_TRANSPORTS said UDPv4
# (solo12_node_kit.dds_environment); on loopback UDP only, one `make stress` run's oldest input
# at the bridge during 20 joins was 44 ms. The 0.5 s stay for the host's own stalls above.
# A dead policy is still damped at once: the session asks the bridge to
# damp when it sees the exit (61-67 ms measured), the watchdog is the fallback.
SIM_WATCHDOG_S = 0.5


@dataclass(frozen=True)
class StackNode:
    package: str
    executable: str
    parameters: Mapping[str, object] = field(default_factory=dict)  # fixed for the simulated stack
    takes: tuple[str, ...] = ()  # stack arguments passed on as the parameter of the same name
    # Started by the launch file only (its `description` argument): nothing in a session reads
    # robot_description, and a process less matters on a 2-core machine.
    launch_only: bool = False
    # Supervision (stack_session): losing an essential node ends in damping and then the stack
    # stops, with the reason; losing a non-essential one is reported and walking goes on.
    essential: bool = True
    # Shutdown order (stack_supervisor.stop_all): lower ranks are stopped (and waited for) first,
    # so the bridge still commands its damping to a running actuator: STOP_FIRST, STOP_BRIDGE,
    # STOP_ACTUATOR.
    stop_rank: int = 0


# Stop ranks: the policy and the nodes that only feed it or the operator, then the bridge (it
# damps before it exits: pd_bridge_node's shutdown_damping_s), then the actuator, last, so it
# is still there to execute the damping and then latches its own (command watchdog).
STOP_FIRST, STOP_BRIDGE, STOP_ACTUATOR = 0, 1, 2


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
    #
    # Essential or not, each by what its loss does to a walking robot:
    # - sim_node (hardware_node on the robot), the actuator: without it nothing executes any
    #   command, damping included; essential, stopped last.
    # - heightmap_node: not essential. policy_node's height-map input falls back to flat ground
    #   under the base when the map is older than height_map_timeout_s (0.1 s; policy_runtime,
    #   "fallback, not a stop"), warns and says so on /diagnostics; the flat bundle does not
    #   read heights at all. Walking goes on, blind to the terrain, as a rough-terrain robot
    #   with a failed depth camera would.
    # - classifier_node: not essential. /terrain_type is read by no node of the stack (the
    #   policy's reward-adaptive training used the class; the deployed policy does not), only
    #   by the operator's status line and summary.
    # - policy_node: essential. Without targets the bridge's target watchdog damps (the sim's
    #   0.25 s, the robot's 50 ms), and the session asks for damping as soon as it sees the exit.
    # - pd_bridge_node: essential. The only node that may drive the motors; when it dies the
    #   actuator's command watchdog latches damping (command_acceptance.CommandWatchdog).
    # - description_node (launch only): not essential; robot_description is latched for
    #   visualisation tools, and no node of the control path reads it.
    StackNode(
        "solo12_sim",
        "sim_node",
        {"command_timeout_s": SIM_WATCHDOG_S},
        takes=("course", "gui"),
        stop_rank=STOP_ACTUATOR,
    ),
    StackNode("solo12_terrain_classifier", "heightmap_node", takes=("course",), essential=False),
    StackNode("solo12_terrain_classifier", "classifier_node", essential=False),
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
        stop_rank=STOP_BRIDGE,
    ),
    StackNode("solo12_description", "description_node", launch_only=True, essential=False),
)

SESSION_NODES: tuple[StackNode, ...] = tuple(node for node in SIM_STACK if not node.launch_only)


def node_parameters(node: StackNode, arguments: Mapping[str, object]) -> dict[str, object]:
    """`node`'s fixed parameters, then those of `arguments` it takes (values of any kind: the
    launch file's are substitutions). An argument missing from `arguments` is not passed."""
    taken = {name: arguments[name] for name in node.takes if name in arguments}
    return {**node.parameters, **taken}
