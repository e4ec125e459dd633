"""How every node declares its parameters: a description, the default's type, integers for floats.

Why not `node.declare_parameter` alone: `--ros-args -p rate_hz:=50` passes an integer where
the default is 50.0, the way everyone types it, and rclpy refuses it with an
InvalidParameterTypeException traceback; so does any other type mismatch (`rate_hz:=fast`).
Here the given value is first read through a dynamically typed declaration and checked
against the default's type: a float default takes an int or a float, any other default its
own type only (true is no number, 20.0 is no integer). A mismatch raises ParameterError,
whose text is the one line run_node prints (exit code 2), naming the parameter. Then the
parameter is declared again as it stays: of the default's type (`ros2 param get` shows 50.0)
and read-only, since every node reads its parameters once, while it starts, and a later
`ros2 param set` would change nothing; refusing it says so.
"""

from __future__ import annotations

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node

_EXPECTED = {float: "a number", int: "an integer", bool: "true or false", str: "a string"}
_GIVEN = {float: "a float", int: "an integer", bool: "a bool", str: "a string"}


class ParameterError(ValueError):
    """A parameter of the wrong type; str() is one line naming it."""


def declare_param(node: Node, name: str, default, description: str):
    """Declare `name` on `node` and return its value, of the default's type (a float for a float default)."""
    given = node.declare_parameter(name, default, ParameterDescriptor(dynamic_typing=True)).value
    value = _of_default_type(name, default, given)
    node.undeclare_parameter(name)
    descriptor = ParameterDescriptor(description=description, read_only=True)
    # ignore_override: the override is the `given` just checked; declared as is it would be refused.
    return node.declare_parameter(name, value, descriptor, ignore_override=True).value


def _of_default_type(name: str, default, given):
    kind = type(default)
    if type(given) is kind:
        return given
    if kind is float and type(given) is int:  # bool is an int subclass: `type() is` leaves it out
        return float(given)
    expected = _EXPECTED.get(kind, f"a {kind.__name__}")
    given_kind = _GIVEN.get(type(given), type(given).__name__)
    raise ParameterError(f"parameter {name} must be {expected}, got {given!r} ({given_kind})")
