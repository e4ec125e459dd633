"""declare_param (solo12_node_kit.params): integers for floats, one-line errors, typed and read-only after.

In-process nodes given parameter overrides the way `--ros-args -p` gives them; every executable
is checked from the outside in test_node_kit_executables.py.
"""

from __future__ import annotations

import pytest
import rclpy
from rcl_interfaces.msg import ParameterType
from rclpy.exceptions import ParameterImmutableException
from rclpy.parameter import Parameter
from solo12_node_kit.params import ParameterError, declare_param

pytestmark = pytest.mark.ros


@pytest.fixture
def make_node(domain_id):
    """make_node(**overrides): a node in its own context with those parameter overrides."""
    made = []

    def make(**overrides):
        context = rclpy.Context()
        rclpy.init(context=context, domain_id=domain_id)
        node = rclpy.create_node(
            "params_test",
            context=context,
            parameter_overrides=[Parameter(name, value=value) for name, value in overrides.items()],
        )
        made.append((node, context))
        return node

    yield make
    for node, context in made:
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def test_an_integer_for_a_float_is_the_float_and_stays_typed_double(make_node):
    node = make_node(rate_hz=50)
    value = declare_param(node, "rate_hz", 100.0, "rate (Hz)")
    assert value == 50.0 and type(value) is float
    assert node.get_parameter("rate_hz").type_ == Parameter.Type.DOUBLE  # `ros2 param get`: 50.0
    assert node.describe_parameter("rate_hz").description == "rate (Hz)"


def test_defaults_and_matching_types_pass_through(make_node):
    node = make_node(policy="/tmp/bundle", window=20, latch=True, timeout_s=0.25)
    assert declare_param(node, "policy", "", "bundle") == "/tmp/bundle"
    assert declare_param(node, "window", 100, "ticks") == 20
    assert declare_param(node, "latch", False, "latch") is True
    assert declare_param(node, "timeout_s", 0.05, "s") == 0.25
    assert declare_param(node, "course", "flat", "course") == "flat"  # not given: the default
    assert node.describe_parameter("window").type == ParameterType.PARAMETER_INTEGER


@pytest.mark.parametrize(
    ("default", "given", "message"),
    [
        (50.0, "fast", "parameter p must be a number, got 'fast' (a string)"),
        (50.0, True, "parameter p must be a number, got True (a bool)"),
        (20, 20.5, "parameter p must be an integer, got 20.5 (a float)"),
        (False, "yes please", "parameter p must be true or false, got 'yes please' (a string)"),
        ("flat", 5, "parameter p must be a string, got 5 (an integer)"),
    ],
)
def test_a_wrong_type_is_one_line_naming_the_parameter(make_node, default, given, message):
    node = make_node(p=given)
    with pytest.raises(ParameterError) as raised:
        declare_param(node, "p", default, "a parameter")
    assert str(raised.value) == message
    assert isinstance(raised.value, ValueError)  # nodes that refuse ValueError at start-up still do


def test_parameters_are_read_only_once_declared(make_node):
    # Every node reads its parameters once at start: a later set would silently do nothing.
    node = make_node()
    declare_param(node, "rate_hz", 50.0, "rate (Hz)")
    result = node.set_parameters([Parameter("rate_hz", value=10.0)])[0]
    assert not result.successful and node.get_parameter("rate_hz").value == 50.0
    with pytest.raises(ParameterImmutableException):
        node.undeclare_parameter("rate_hz")
