"""ros2 launch solo12_sim solo12_sim.launch.py [gui:=false] [course:=flat] [policy:=DIR]

The same five nodes `python -m solo12_sim.bringup` starts, for an apt install of
ROS 2 Jazzy with ros2launch (the PyPI wheels of this repository have no launch
package, so bringup.py is the launcher used here and in the tests). It only
starts the nodes; stand the robot up and walk with the bridge services:

    ros2 service call /pd_bridge/stand_up std_srvs/srv/Trigger
    ros2 service call /pd_bridge/walk std_srvs/srv/Trigger

and drive it with /cmd_vel (e.g. `ros2 run solo12_teleop teleop_keyboard`).
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node


def generate_launch_description() -> LaunchDescription:
    gui = LaunchConfiguration("gui")
    course = LaunchConfiguration("course")
    policy = LaunchConfiguration("policy")
    return LaunchDescription(
        [
            DeclareLaunchArgument("gui", default_value="true", description="PyBullet GUI"),
            DeclareLaunchArgument("course", default_value="flat", description="terrain course of sim_node"),
            DeclareLaunchArgument(
                "policy",
                default_value="",
                description="policy bundle dir (empty: shipped policies/solo12_flat)",
            ),
            DeclareLaunchArgument(
                "description", default_value="true", description="publish robot_description"
            ),
            Node(
                package="solo12_sim",
                executable="sim_node",
                output="screen",
                parameters=[{"gui": gui, "course": course}],
            ),
            Node(package="solo12_terrain_classifier", executable="heightmap_node", output="screen"),
            Node(package="solo12_terrain_classifier", executable="classifier_node", output="screen"),
            Node(
                package="solo12_policy",
                executable="policy_node",
                output="screen",
                parameters=[{"policy": policy}],
            ),
            Node(package="solo12_pd_bridge", executable="pd_bridge_node", output="screen"),
            Node(
                package="solo12_description",
                executable="description_node",
                output="screen",
                condition=IfCondition(
                    PythonExpression(["'", LaunchConfiguration("description"), "' == 'true'"])
                ),
            ),
        ]
    )
