"""robot_description publisher: the SOLO12 URDF with the real limits, latched.

Publishes once on `robot_description` (std_msgs/String, reliable,
transient local, depth 1), so late subscribers such as a visualiser still get
it, then spins until shut down. Exits 1 with a one-line reason when
example-robot-data is missing.
"""

from __future__ import annotations

from rclpy.node import Node
from solo12_node_kit.executor import run_node
from solo12_node_kit.params import declare_param
from solo12_node_kit.qos import topic_qos
from std_msgs.msg import String

from solo12_description.urdf_source import RobotModelNotFound, solo12_urdf_text


class DescriptionNode(Node):
    """Publishes the URDF text once on a latched topic."""

    def __init__(self, urdf_text: str) -> None:
        super().__init__("description_node")
        topic = declare_param(
            self, "topic", "robot_description", "topic the URDF is latched on (relative name)"
        )
        # Latched whatever the topic is called: robot_description's QoS.
        self._publisher = self.create_publisher(String, topic, topic_qos("robot_description"))
        self._publisher.publish(String(data=urdf_text))
        chars = len(urdf_text)
        self.get_logger().info(f"published SOLO12 URDF ({chars} chars) on {self._publisher.topic_name}")


def main(args: list[str] | None = None) -> None:
    # Sphere feet: the description names the collision model the simulators run.
    run_node(
        "description_node", lambda: DescriptionNode(solo12_urdf_text()), (RobotModelNotFound,), args=args
    )


if __name__ == "__main__":
    main()
