"""Every executable's parameters from outside: a wrong type is one line and exit 2, an int for a float runs.

The executables are read from the console_scripts of every package's setup.py (as in
test_packages_console_scripts), and each must have its case below, so a new node cannot
skip this check. Each runs from the colcon install, as `ros2 run` finds it, on the test's
own ROS domain (localhost discovery) and in a namespace of its own, so the nodes that run
side by side never see each other's topics.

- wrong type (`-p rate_hz:=fast`): the process exits by itself with code 2 and one line
  that names the parameter, no traceback (all started at once: seconds, not minutes).
- an integer where the default is a float (`-p rate_hz:=50`, as everyone types it): the
  node comes up and answers its get_parameters service with the value as a double (its
  constructor finished with the parameter accepted), then stops cleanly on SIGINT.
  description_node has no float parameter: it runs with a string of the right type.

bringup is a supervisor with command-line options, not a node: its wrong-type case is
`--duration fast` (argparse: usage, then the line naming the option, exit 2).
"""

from __future__ import annotations

import signal
import time
from dataclasses import dataclass, field

import pytest
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import GetParameters
from ros_harness import (
    NodeProcess,
    ProbeNode,
    declared_executables,
    executable_path,
    ros_env,
    unique_domain_id,
)
from solo12_teleop.pty_teleop import PtyTeleop

pytestmark = pytest.mark.ros

EXIT_TIMEOUT_S = 60.0  # imports (torch, pybullet) on a loaded 2-core machine, all at once
UP_TIMEOUT_S = 120.0  # every node of the stack starting at once beside a training run
SIGINT_TIMEOUT_S = 10.0
# PyBullet's C library prints this banner on import, before any code of the node runs.
IMPORT_BANNERS = ("pybullet build time:",)


@dataclass(frozen=True)
class Case:
    wrong: tuple[str, str]  # a parameter and a value of the wrong type for it
    runs: dict[str, object]  # what it runs with: an int for `checked`'s float, and what it needs here
    checked: str  # the parameter read back from the running node
    needs_terminal: bool = False
    args: list[str] = field(default_factory=list)


CASES: dict[tuple[str, str], Case | None] = {
    ("solo12_description", "description_node"): Case(("topic", "5"), {"topic": "urdf"}, "topic"),
    ("solo12_terrain_classifier", "heightmap_node"): Case(("rate_hz", "fast"), {"rate_hz": 50}, "rate_hz"),
    ("solo12_terrain_classifier", "classifier_node"): Case(
        ("max_age_s", "fast"), {"max_age_s": 1}, "max_age_s"
    ),
    ("solo12_policy", "policy_node"): Case(
        ("cmd_vel_timeout_s", "fast"), {"cmd_vel_timeout_s": 1}, "cmd_vel_timeout_s"
    ),
    ("solo12_pd_bridge", "pd_bridge_node"): Case(("rate_hz", "fast"), {"rate_hz": 100}, "rate_hz"),
    # The simulated stand-in for the robot, at normal priority: a test must not take a core.
    ("solo12_hardware", "hardware_node"): Case(
        ("loop_rate_hz", "fast"),
        {"adapter": "pybullet", "loop_rate_hz": 1000, "realtime_priority": 0},
        "loop_rate_hz",
    ),
    ("solo12_sim", "sim_node"): Case(
        ("real_time_factor", "fast"), {"real_time_factor": 1}, "real_time_factor"
    ),
    ("solo12_teleop", "teleop_keyboard"): Case(
        ("rate_hz", "fast"), {"rate_hz": 20}, "rate_hz", needs_terminal=True
    ),
    ("solo12_sim", "bringup"): None,  # not a node: test_bringup_refuses_a_wrong_type_in_one_line
}
EXECUTABLES = declared_executables()
NODES = [exe for exe in EXECUTABLES if CASES.get(exe) is not None]
IDS = [f"{package}/{executable}" for package, executable in NODES]


def test_every_executable_has_a_case():
    assert set(EXECUTABLES) == set(CASES), "add the new executable's case to CASES"


def _namespace(executable: str) -> str:
    return f"/kit_{executable}"


def _ros_args(executable: str, params: dict[str, object]) -> list[str]:
    pairs = [x for name, value in params.items() for x in ("-p", f"{name}:={value}")]
    return ["--ros-args", "-r", f"__ns:={_namespace(executable)}", *pairs]


@pytest.fixture(scope="module")
def module_domain():
    with unique_domain_id() as domain_id:
        yield domain_id


@pytest.fixture(scope="module")
def wrong_type_runs(module_domain):
    """Every node started at once with its wrong-type parameter; ended however the test goes."""
    started = time.monotonic()
    processes = {}
    try:
        for package, executable in NODES:
            name, value = CASES[(package, executable)].wrong
            args = _ros_args(executable, {name: value})
            processes[(package, executable)] = NodeProcess(package, executable, module_domain, args=args)
        yield processes, started
    finally:
        for process in processes.values():
            process.kill()


@pytest.mark.parametrize(("package", "executable"), NODES, ids=IDS)
def test_a_wrong_type_exits_2_with_one_line_naming_the_parameter(wrong_type_runs, package, executable):
    processes, started = wrong_type_runs
    process = processes[(package, executable)]
    name, value = CASES[(package, executable)].wrong
    try:
        rc = process.proc.wait(timeout=max(1.0, EXIT_TIMEOUT_S - (time.monotonic() - started)))
    except Exception:
        pytest.fail(f"{executable} -p {name}:={value} still running after {EXIT_TIMEOUT_S:.0f} s")
    output = process.output()
    lines = [line for line in output.splitlines() if line.strip() and not line.startswith(IMPORT_BANNERS)]
    assert rc == 2 and "Traceback" not in output, f"{executable}: rc {rc}\n{output[-2000:]}"
    assert len(lines) == 1 and f"parameter {name} " in lines[0], output[-2000:]


def test_bringup_refuses_a_wrong_type_in_one_line(domain_id):
    with NodeProcess("solo12_sim", "bringup", domain_id, args=["--duration", "fast"]) as process:
        rc = process.proc.wait(timeout=EXIT_TIMEOUT_S)
        output = process.output()
    lines = [line for line in output.splitlines() if line.strip()]
    assert rc == 2 and "Traceback" not in output, output[-2000:]
    assert "argument --duration: invalid float value: 'fast'" in lines[-1], output[-2000:]


class _Running:
    """One node started with its integer-for-float case, on a pty when it reads keys."""

    def __init__(self, package: str, executable: str, domain_id: int) -> None:
        case = CASES[(package, executable)]
        args = _ros_args(executable, case.runs)
        self.pty = None
        self.process = None
        if case.needs_terminal:
            command = [str(executable_path(package, executable)), *args]
            self.pty = PtyTeleop(command, ros_env(domain_id))
        else:
            self.process = NodeProcess(package, executable, domain_id, args=args)

    @property
    def proc(self):
        return self.pty.proc if self.pty is not None else self.process.proc

    def output(self) -> str:
        return self.pty.output() if self.pty is not None else self.process.output()

    def close(self) -> None:
        if self.pty is not None:
            self.pty.close()
        else:
            self.process.kill()


@pytest.fixture(scope="module")
def integer_runs(module_domain):
    """Every node started at once with an integer for a float parameter; ended however the test goes."""
    probe = ProbeNode(module_domain, name="kit_params_probe")
    running = {}
    try:
        for package, executable in NODES:
            running[(package, executable)] = _Running(package, executable, module_domain)
        yield running, probe
    finally:
        for run in running.values():
            run.close()
        probe.close()


def _node_in(probe, namespace: str) -> str | None:
    names = [name for name, ns in probe.node.get_node_names_and_namespaces() if ns == namespace]
    return names[0] if names else None


def _get_parameter(probe, service: str, name: str, deadline: float):
    """The parameter's value as the running node answers it; None if it did not before the deadline."""
    client = probe.node.create_client(GetParameters, service)
    try:
        while time.monotonic() < deadline:
            if client.wait_for_service(timeout_sec=0.5):
                future = client.call_async(GetParameters.Request(names=[name]))
                probe.spin_until(future.done, max(0.1, deadline - time.monotonic()))
                if future.done() and future.result() is not None:
                    return future.result().values[0]
            probe.spin_for(0.2)
        return None
    finally:
        probe.node.destroy_client(client)


@pytest.mark.parametrize(("package", "executable"), NODES, ids=IDS)
def test_an_integer_for_a_float_runs_and_stops_on_sigint(integer_runs, package, executable):
    running, probe = integer_runs
    run = running[(package, executable)]
    case = CASES[(package, executable)]
    deadline = time.monotonic() + UP_TIMEOUT_S
    namespace = _namespace(executable)
    assert probe.spin_until(lambda: _node_in(probe, namespace) or run.proc.poll() is not None, UP_TIMEOUT_S)
    assert run.proc.poll() is None, f"{executable} exited {run.proc.returncode}:\n{run.output()[-2000:]}"
    service = f"{namespace}/{_node_in(probe, namespace)}/get_parameters"
    value = _get_parameter(probe, service, case.checked, deadline)
    assert value is not None, f"{executable}: no answer on {service}\n{run.output()[-2000:]}"
    given = case.runs[case.checked]
    if isinstance(given, int):
        assert (value.type, value.double_value) == (ParameterType.PARAMETER_DOUBLE, float(given))
    else:
        assert (value.type, value.string_value) == (ParameterType.PARAMETER_STRING, given)

    run.proc.send_signal(signal.SIGINT)
    try:
        rc = run.proc.wait(timeout=SIGINT_TIMEOUT_S)
    except Exception:
        pytest.fail(f"{executable} still running {SIGINT_TIMEOUT_S:.0f} s after SIGINT")
    output = run.output()
    assert rc == 0 and "Traceback" not in output, f"{executable}: rc {rc} on SIGINT\n{output[-2000:]}"
