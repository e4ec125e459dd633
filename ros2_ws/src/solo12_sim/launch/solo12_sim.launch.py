"""ros2 launch solo12_sim solo12_sim.launch.py [gui:=true] [course:=flat] [policy:=DIR] [description:=true]

The nodes `python -m solo12_sim.bringup` starts, with the same parameters (the simulation's
watchdog values included): both read the one stack description, solo12_sim.sim_stack, and
tests/test_sim_stack_launch.py holds them equal. For an apt install of ROS 2 Jazzy with
ros2launch (the PyPI wheels of this repository have no launch package, so bringup.py is the
launcher used here and in the tests). `description:=true` also starts description_node
(robot_description, for a visualiser). It only starts the nodes; stand the robot up and walk
with the bridge services:

    ros2 service call /pd_bridge/stand_up std_srvs/srv/Trigger
    ros2 service call /pd_bridge/walk std_srvs/srv/Trigger

and drive it with /cmd_vel (e.g. `ros2 run solo12_teleop teleop_keyboard`).
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from solo12_sim.sim_stack import SIM_STACK, STACK_ARGUMENTS, node_parameters


def generate_launch_description() -> LaunchDescription:
    arguments = [
        DeclareLaunchArgument(name, default_value=default, description=about)
        for name, (default, about) in STACK_ARGUMENTS.items()
    ]
    arguments.append(
        DeclareLaunchArgument("description", default_value="true", description="publish robot_description")
    )
    values = {name: LaunchConfiguration(name) for name in STACK_ARGUMENTS}
    nodes = []
    for node in SIM_STACK:
        parameters = node_parameters(node, values)
        nodes.append(
            Node(
                package=node.package,
                executable=node.executable,
                output="screen",
                parameters=[parameters] if parameters else None,
                condition=IfCondition(LaunchConfiguration("description")) if node.launch_only else None,
            )
        )
    return LaunchDescription([*arguments, *nodes])
