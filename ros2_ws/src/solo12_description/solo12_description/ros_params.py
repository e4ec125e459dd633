"""Declaring a node parameter with a description, numbers accepted as int or float.

`ros2 run ... --ros-args -p rate_hz:=200` passes an int where the default is
200.0; rclpy would refuse the type. A float default therefore declares a
dynamically typed parameter and converts, with a one-line error for a value
that is not a number.
"""

from __future__ import annotations

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node


def declare_param(node: Node, name: str, default, description: str):
    """The parameter's value; float defaults accept ints, other types as rclpy declares them."""
    if isinstance(default, float):
        descriptor = ParameterDescriptor(description=description, dynamic_typing=True)
        value = node.declare_parameter(name, default, descriptor).value
        try:
            return float(value)
        except (TypeError, ValueError):
            raise ValueError(f"parameter {name} must be a number, got {value!r}") from None
    return node.declare_parameter(name, default, ParameterDescriptor(description=description)).value
