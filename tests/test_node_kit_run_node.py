"""run_node (solo12_node_kit.executor): the start-up rules every node's main() shares, one process each."""

import signal
import subprocess
import sys
import textwrap
import time

import pytest
from ros_harness import ros_env

pytestmark = pytest.mark.ros

PRELUDE = """
import rclpy
from rclpy.node import Node
from solo12_node_kit.executor import run_node
"""


def _run(domain_id: int, body: str) -> subprocess.CompletedProcess:
    code = PRELUDE + textwrap.dedent(body)
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, env=ros_env(domain_id)
    )


def test_declared_startup_error_is_one_line_and_the_nodes_exit_code(domain_id):
    result = _run(
        domain_id,
        """
        def make():
            raise ValueError("parameter rate_hz=-1: must be > 0")
        run_node("demo_node", make, (ValueError,), startup_exit_code=2)
        """,
    )
    assert result.returncode == 2, result.stderr
    assert result.stderr.strip() == "demo_node: parameter rate_hz=-1: must be > 0"


def test_a_parameter_error_is_one_line_and_exit_2_for_every_node(domain_id):
    # Not in the node's startup_errors: a parameter's type is a usage error whatever the node.
    result = _run(
        domain_id,
        """
        from solo12_node_kit.params import declare_param
        class Typed(Node):
            def __init__(self):
                super().__init__("typed")
                declare_param(self, "rate_hz", 50.0, "rate (Hz)")
        run_node("typed", Typed, (KeyError,), args=["--ros-args", "-p", "rate_hz:=fast"])
        """,
    )
    assert result.returncode == 2, result.stderr
    assert result.stderr.strip() == "typed: parameter rate_hz must be a number, got 'fast' (a string)"


def test_undeclared_startup_error_keeps_its_traceback(domain_id):
    result = _run(
        domain_id,
        """
        def make():
            raise KeyError("a bug")
        run_node("demo_node", make, (ValueError,))
        """,
    )
    assert result.returncode == 1 and "Traceback" in result.stderr and "KeyError" in result.stderr


@pytest.mark.parametrize("how", ["keyboard_interrupt", "error_from_shut_down_context"])
def test_ctrl_c_while_building_is_a_clean_stop(domain_id, how):
    # What a Ctrl-C during a constructor looks like: KeyboardInterrupt, or rclpy's handler has
    # shut the context down first and the constructor's next rcl call fails with an error.
    raise_it = (
        "raise KeyboardInterrupt"
        if how == "keyboard_interrupt"
        else "rclpy.shutdown(); raise RuntimeError('rcl: context invalid')"
    )
    result = _run(
        domain_id,
        f"""
        def make():
            {raise_it}
        run_node("demo_node", make, (RuntimeError,), startup_exit_code=2)
        """,
    )
    assert result.returncode == 0, result.stderr
    assert result.stderr.strip() == ""


def test_latched_runtime_fault_exits_1(domain_id):
    result = _run(
        domain_id,
        """
        class Faulty(Node):
            def __init__(self):
                super().__init__("faulty")
                self.error = "physics diverged"
                self.create_timer(0.05, lambda: rclpy.try_shutdown(context=self.context))
        run_node("faulty", Faulty, (), failed=lambda node: node.error is not None)
        """,
    )
    assert result.returncode == 1, result.stderr


def _ignore_sigint() -> None:
    """In the child before exec: SIGINT ignored, as `cmd &` in a script or nohup leave it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _start_with_sigint_ignored(domain_id: int, body: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-c", PRELUDE + textwrap.dedent(body)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=ros_env(domain_id),
        preexec_fn=_ignore_sigint,
    )


def _wait_for_line(proc: subprocess.Popen, text: str, timeout_s: float = 30.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if text in line:
            return
        if not line and proc.poll() is not None:
            break
    proc.kill()
    raise AssertionError(f"no {text!r} line: {proc.communicate()}")


def _stop(proc: subprocess.Popen, sig: signal.Signals) -> tuple[int, str]:
    proc.send_signal(sig)
    try:
        _, stderr = proc.communicate(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        raise AssertionError(f"still running 10 s after {sig.name}") from None
    return proc.returncode, stderr


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=lambda sig: sig.name)
def test_a_signal_while_building_stops_the_node_even_with_sigint_ignored(domain_id, sig):
    # Before run_node installed its handlers first, an ignored SIGINT stayed ignored through the
    # constructor (and rclpy's handler only shut the context down under it).
    proc = _start_with_sigint_ignored(
        domain_id,
        """
        import time
        def make():
            print("building", flush=True)
            time.sleep(60)  # a slow constructor: loading a bundle, building a world
        run_node("demo_node", make, (ValueError,))
        """,
    )
    _wait_for_line(proc, "building")
    rc, stderr = _stop(proc, sig)
    assert rc == 0 and stderr.strip() == "", stderr


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=lambda sig: sig.name)
def test_a_running_node_stops_on_a_signal_even_with_sigint_ignored(domain_id, sig):
    proc = _start_with_sigint_ignored(
        domain_id,
        """
        class Ticking(Node):
            def __init__(self):
                super().__init__("ticking")
                self.create_timer(0.01, lambda: None)
                print("spinning", flush=True)
        run_node("ticking", Ticking, ())
        """,
    )
    _wait_for_line(proc, "spinning")
    time.sleep(0.5)  # in the spin loop by now
    rc, stderr = _stop(proc, sig)
    assert rc == 0 and "Traceback" not in stderr, stderr


def test_events_executor_starts_where_stderr_is_no_file(domain_id):
    """rclpy's EventsExecutor() enables faulthandler on sys.stderr: where that is a stream with no
    descriptor (pytest's capsys), events_executor falls back to the process's stderr."""
    result = _run(
        domain_id,
        """
        import io, sys
        from solo12_node_kit.executor import events_executor
        context = rclpy.Context()
        rclpy.init(context=context)
        captured = io.StringIO()
        sys.stderr = captured
        executor = events_executor(context)
        assert sys.stderr is captured
        executor.shutdown()
        rclpy.try_shutdown(context=context)
        print("ok")
        """,
    )
    assert result.returncode == 0 and result.stdout.strip() == "ok", result.stderr
