"""The launch file and the bringup/test session start the same nodes with the same parameters.

Both read solo12_sim.sim_stack. The launch file itself is run here: the wheels have no
ros2launch, so `launch` and `launch_ros` are stood in for by recorders of what the file
builds, and its LaunchConfigurations are resolved as launch_ros resolves a parameter
(the argument's text through YAML: 'false' is a bool, empty is ''). The session side is a
real StackSession's supervisor specs (nothing is started).
"""

from __future__ import annotations

import importlib.util
import sys
import types

import pytest
import yaml
from ros_harness import REPO
from solo12_sim.sim_stack import SIM_WATCHDOG_S
from solo12_sim.stack_session import StackSession

LAUNCH_FILE = REPO / "ros2_ws" / "src" / "solo12_sim" / "launch" / "solo12_sim.launch.py"


class LaunchConfiguration:
    def __init__(self, name: str) -> None:
        self.name = name


class DeclareLaunchArgument:
    def __init__(self, name: str, default_value: str | None = None, description: str = "") -> None:
        self.name, self.default_value = name, default_value


class IfCondition:
    def __init__(self, predicate: LaunchConfiguration) -> None:
        self.predicate = predicate


class Node:
    def __init__(self, **kwargs) -> None:
        self.kwargs = kwargs


class LaunchDescription:
    def __init__(self, entities) -> None:
        self.entities = list(entities)


@pytest.fixture
def launch_file(monkeypatch):
    """The launch file's generate_launch_description, run against the recorders above."""
    fakes = {
        "launch": {"LaunchDescription": LaunchDescription},
        "launch.actions": {"DeclareLaunchArgument": DeclareLaunchArgument},
        "launch.conditions": {"IfCondition": IfCondition},
        "launch.substitutions": {"LaunchConfiguration": LaunchConfiguration},
        "launch_ros": {},
        "launch_ros.actions": {"Node": Node},
    }
    for name, attributes in fakes.items():
        module = types.ModuleType(name)
        module.__dict__.update(attributes)
        monkeypatch.setitem(sys.modules, name, module)
    spec = importlib.util.spec_from_file_location("solo12_sim_launch", LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.generate_launch_description


def launched(generate, **arguments: str) -> list[tuple[str, str, dict[str, object]]]:
    """(package, executable, parameters) of every node `ros2 launch ... name:=value` starts."""
    entities = generate().entities
    values = {e.name: e.default_value for e in entities if isinstance(e, DeclareLaunchArgument)}
    unknown = set(arguments) - set(values)
    assert not unknown, f"the launch file declares no {unknown}"
    values.update(arguments)

    def resolve(value):
        if not isinstance(value, LaunchConfiguration):
            return value
        parsed = yaml.safe_load(values[value.name])
        return "" if parsed is None else parsed

    nodes = []
    for node in (e for e in entities if isinstance(e, Node)):
        condition = node.kwargs.get("condition")
        if condition is not None and str(values[condition.predicate.name]).lower() not in ("true", "1"):
            continue
        params: dict[str, object] = {}
        for group in node.kwargs.get("parameters") or []:
            params.update({name: resolve(value) for name, value in group.items()})
        nodes.append((node.kwargs["package"], node.kwargs["executable"], params))
    return nodes


def session(tmp_path, **arguments) -> list[tuple[str, str, dict[str, object]]]:
    specs = StackSession(tmp_path / "logs", domain_id=0, **arguments).supervisor.specs
    return [(spec.package, spec.executable, dict(spec.params)) for spec in specs]


@pytest.mark.parametrize(
    ("launch_arguments", "session_arguments"),
    [
        (
            {"course": "trench", "gui": "false", "policy": "/tmp/bundle"},
            {"course": "trench", "gui": False, "policy_dir": "/tmp/bundle"},
        ),
        (
            {"course": "stairs", "gui": "true", "policy": "policies/solo12_rough"},
            {"course": "stairs", "gui": True, "policy_dir": "policies/solo12_rough"},
        ),
    ],
)
def test_the_launch_file_starts_the_sessions_nodes_with_its_parameters(
    launch_file, tmp_path, launch_arguments, session_arguments
):
    expected = session(tmp_path, **session_arguments)
    assert launched(launch_file, description="false", **launch_arguments) == expected
    # description:=true (the default) adds the URDF publisher, and nothing else changes.
    assert launched(launch_file, **launch_arguments) == [
        *expected,
        ("solo12_description", "description_node", {}),
    ]


def test_default_launch_equals_bringups_defaults(launch_file, tmp_path):
    # bringup: course flat, GUI on, the shipped bundle. The launch file passes policy '' for that
    # (policy_node: empty is the shipped bundle); a session passes none (`-p policy:=` is no
    # parameter rcl parses).
    launch_nodes = launched(launch_file, description="false")
    launch_nodes = [
        (p, e, {k: v for k, v in params.items() if (e, k, v) != ("policy_node", "policy", "")})
        for p, e, params in launch_nodes
    ]
    assert launch_nodes == session(tmp_path, course="flat", gui=True)


def test_both_carry_the_simulations_watchdogs(launch_file, tmp_path):
    # The values the launch file lacked before: the hardware figures damp a sim on a loaded host.
    params = {executable: p for _, executable, p in launched(launch_file)}
    for name in ("joint_state_timeout_s", "imu_timeout_s", "target_timeout_s"):
        assert params["pd_bridge_node"][name] == SIM_WATCHDOG_S
    for name in ("joint_state_timeout_s", "imu_timeout_s", "odom_timeout_s"):
        assert params["policy_node"][name] == SIM_WATCHDOG_S
