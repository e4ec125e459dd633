"""How every node of this stack spins: rclpy's C++ EventsExecutor, stopped cleanly on Ctrl-C.

Why not `rclpy.spin(node)`: on this 2-core class of machine the Python
SingleThreadedExecutor of Jazzy costs ~0.6 ms of CPU per received message
(it rebuilds its wait set in Python every time), so a node taking joint
states, IMU and odometry at a few hundred Hz each burns most of a core doing
nothing. The EventsExecutor (rclpy.experimental, C++) costs ~0.17 ms per
message measured the same way. It is spun in short slices so that a stop
request or a shutdown (rclpy.try_shutdown from a callback) ends the loop.

Shutdown order. rclpy's own SIGINT handler shuts the context down at once and
Python then raises KeyboardInterrupt in whatever runs: with the EventsExecutor
that is usually one of the node's callbacks, which the executor reports as a
FATAL "Exception in ... callback" although nothing failed. So SIGINT and
SIGTERM only *request* a stop here; the loop then stops the executor (no
callback runs any more), destroys the node (which stops its own threads) and
only then shuts the context down. Anything a callback raises while no stop was
requested and the context is alive is a real error and propagates.

Start-up (run_node) follows one rule set for every node: a Ctrl-C while the
node is still being built is a clean stop, and a start-up error the node
declares (bad parameter, missing file) is one line on stderr and one exit,
never a traceback and never a crash loop under a respawning launch file. A parameter of
the wrong type (params.ParameterError) or command-line arguments rcl cannot parse
(`-p rate_hz:=`) are such an error for every node, with exit code 2.
The stop handlers (solo12_node_kit.stop_signals) go in before rclpy.init and
the constructor, whatever dispositions were inherited (a node started with `&`
or nohup inherits SIGINT ignored, and rclpy's own handler only shuts the context
down under a running constructor); rclpy installs none of its own.
"""

from __future__ import annotations

import contextlib
import sys
import threading
import time
from collections.abc import Callable
from typing import TypeVar

import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions, uninstall_signal_handlers

from solo12_node_kit.params import ParameterError
from solo12_node_kit.stop_signals import StopSignals

SPIN_SLICE_S = 0.1
# A usage error (a parameter's type, unparsable --ros-args), as argparse exits on one.
USAGE_EXIT_CODE = 2
# A callback can fail a moment before a shutdown from elsewhere shows in context.ok().
SHUTDOWN_GRACE_S = 0.5

NodeT = TypeVar("NodeT", bound=Node)


class StopRequest(StopSignals):
    """Set by SIGINT/SIGTERM (installed in the main thread) or by stop()."""

    def install(self) -> bool:
        uninstall_signal_handlers()  # rclpy's would shut the context down under running callbacks
        return super().install()


def events_executor(context: rclpy.Context) -> Executor:
    """rclpy's EventsExecutor on `context`, also where sys.stderr is no file.

    EventsExecutor() enables faulthandler on sys.stderr, which raises io.UnsupportedOperation
    when stderr has been replaced by a stream without a file descriptor (pytest's capsys, an
    embedding application); the process's own stderr (sys.__stderr__) takes the dumps then."""
    if _has_descriptor(sys.stderr):
        return EventsExecutor(context=context)
    with contextlib.redirect_stderr(sys.__stderr__):
        return EventsExecutor(context=context)


def _has_descriptor(stream) -> bool:
    try:
        stream.fileno()
    except (AttributeError, OSError, ValueError):  # io.UnsupportedOperation is an OSError
        return False
    return True


def spin_until_shutdown(
    node: NodeT, stop: StopRequest | None = None, on_stop: Callable[[NodeT], None] | None = None
) -> None:
    """Spin `node` until a stop signal or its context's shutdown; then destroy it and shut rclpy down.

    on_stop(node): the node's last word once the loop ended (a stop signal, or an error), before
    it is destroyed, with no callback running any more and the context still up (publishing
    works): the bridge's damping. Called only while the context is alive; what it raises is
    logged, not raised.
    """
    if stop is None:
        stop = StopRequest()
        if threading.current_thread() is threading.main_thread():
            stop.install()
    executor = events_executor(node.context)
    executor.add_node(node)
    try:
        while node.context.ok() and not stop.is_set():
            executor.spin_once(timeout_sec=SPIN_SLICE_S)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if not (stop.is_set() or _shutting_down(node)):
            raise
    finally:
        executor.shutdown()
        if on_stop is not None and node.context.ok():
            try:
                on_stop(node)
            except Exception as error:  # a stop must still end in destroy and shutdown
                print(f"{node.get_name()}: on_stop failed: {error}", file=sys.stderr, flush=True)
        node.destroy_node()
        rclpy.try_shutdown(context=node.context)


def _shutting_down(node: Node) -> bool:
    """True when the context is (or within SHUTDOWN_GRACE_S becomes) shut down."""
    deadline = time.monotonic() + SHUTDOWN_GRACE_S
    while node.context.ok():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.01)
    return True


def run_node(
    name: str,
    make_node: Callable[[], NodeT],
    startup_errors: tuple[type[Exception], ...],
    *,
    args: list[str] | None = None,
    startup_exit_code: int = 1,
    failed: Callable[[NodeT], bool] | None = None,
    on_stop: Callable[[NodeT], None] | None = None,
) -> None:
    """A node's main(): init rclpy, build the node, spin it, exit with what happened.

    Exit 0 on Ctrl-C or SIGTERM, also during start-up; `startup_exit_code` with the one-line
    reason when make_node raises one of startup_errors; USAGE_EXIT_CODE (2) with the one line for
    a ParameterError or arguments rcl refuses; 1 when `failed(node)` says the node latched a
    fault while running (on_stop: see spin_until_shutdown). Anything else make_node raises is a
    bug and keeps its traceback.
    """
    # Own handlers before anything else: a signal while rclpy starts or the constructor runs
    # aborts it (KeyboardInterrupt), and from then on only sets the flag the spin loop polls.
    stop = StopRequest(interrupting=True)
    stop.install()
    node = None
    try:
        _init_rclpy(name, args, stop)
        node = make_node()
        stop.interrupting = False
    except KeyboardInterrupt:
        _shutdown(node)
        return
    except Exception as error:
        # The stop caused it: a KeyboardInterrupt inside rclpy's C++ comes out as RuntimeError.
        if stop.is_set():
            _shutdown(node)
            return
        if not isinstance(error, (ParameterError, *startup_errors)):
            raise  # a bug: keeps its traceback
        if rclpy.ok():  # else a shutdown from elsewhere under the constructor caused the error
            print(f"{name}: {error}", file=sys.stderr, flush=True)
            rclpy.try_shutdown()
            sys.exit(USAGE_EXIT_CODE if isinstance(error, ParameterError) else startup_exit_code)
        return
    spin_until_shutdown(node, stop, on_stop)
    if failed is not None and failed(node):
        sys.exit(1)


def _init_rclpy(name: str, args: list[str] | None, stop: StopRequest) -> None:
    """rclpy.init; arguments rcl refuses (e.g. `-p rate_hz:=`, no value) exit 2 with one line."""
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except RCLError as error:
        if stop.is_set():
            raise KeyboardInterrupt from None
        reason = str(error).split(", at ")[0]  # rcl appends the C source location
        print(f"{name}: bad arguments: {reason}", file=sys.stderr, flush=True)
        sys.exit(USAGE_EXIT_CODE)


def _shutdown(node: Node | None) -> None:
    if node is not None:
        node.destroy_node()
    rclpy.try_shutdown()
