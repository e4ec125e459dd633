"""One onlooker for `make stress`: a fresh process that only subscribes, as `ros2 topic echo` does.

    python -m solo12_sim.stress_onlooker [--seconds S]

Joins the graph on the environment's ROS_DOMAIN_ID, subscribes to the stack's main topics
(the contract's QoS), spins S seconds (default 2), counts what arrived and leaves. Prints one
line, `onlooker messages=N`; exit code 0 once it has subscribed and spun.
"""

from __future__ import annotations

import argparse
import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import Image, Imu, JointState
from solo12_node_kit.qos import topic_qos
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

TOPICS = (
    (JointState, "joint_states"),
    (Imu, "imu"),
    (Odometry, "odom"),
    (JointState, "joint_targets"),
    (JointTrajectory, "joint_commands"),
    (Image, "height_map"),
    (String, "terrain_type"),
    (String, "pd_bridge/state"),
    (DiagnosticArray, "diagnostics"),
)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="solo12_sim.stress_onlooker")
    parser.add_argument("--seconds", type=float, default=2.0)
    args = parser.parse_args(argv)
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node(f"stress_onlooker_{int(time.monotonic() * 1e3) % 100000}", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    received = [0]

    def count(_msg: object) -> None:
        received[0] += 1

    for msg_type, topic in TOPICS:
        node.create_subscription(msg_type, topic, count, topic_qos(topic))
    deadline = time.monotonic() + args.seconds
    try:
        while time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    print(f"onlooker messages={received[0]}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
