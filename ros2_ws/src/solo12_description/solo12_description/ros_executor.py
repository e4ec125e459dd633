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
never a traceback and never a crash loop under a respawning launch file.
"""

from __future__ import annotations

import signal
import sys
import threading
import time
from collections.abc import Callable
from typing import TypeVar

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.signals import uninstall_signal_handlers

SPIN_SLICE_S = 0.1
# A callback can fail a moment before a shutdown from elsewhere shows in context.ok().
SHUTDOWN_GRACE_S = 0.5
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)

NodeT = TypeVar("NodeT", bound=Node)


class StopRequest:
    """Set by SIGINT/SIGTERM (installed in the main thread) or by stop()."""

    def __init__(self) -> None:
        self._event = threading.Event()
        self.signal_name = ""

    def install(self) -> None:
        uninstall_signal_handlers()  # rclpy's would shut the context down under running callbacks
        for sig in STOP_SIGNALS:
            signal.signal(sig, self._on_signal)

    def _on_signal(self, signum, _frame) -> None:
        self.signal_name = signal.Signals(signum).name
        self._event.set()
        for sig in STOP_SIGNALS:  # a second Ctrl-C forces the exit, should the clean stop hang
            signal.signal(sig, signal.SIG_DFL)

    def stop(self) -> None:
        self._event.set()

    def is_set(self) -> bool:
        return self._event.is_set()


def spin_until_shutdown(node: Node, stop: StopRequest | None = None) -> None:
    """Spin `node` until a stop signal or its context's shutdown; then destroy it and shut rclpy down."""
    if stop is None:
        stop = StopRequest()
        if threading.current_thread() is threading.main_thread():
            stop.install()
    executor = EventsExecutor(context=node.context)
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
) -> None:
    """A node's main(): init rclpy, build the node, spin it, exit with what happened.

    Exit 0 on Ctrl-C or SIGTERM, also during start-up; `startup_exit_code` with the one-line
    reason when make_node raises one of startup_errors; 1 when `failed(node)` says the node
    latched a fault while running. Anything else make_node raises is a bug and keeps its traceback.
    """
    rclpy.init(args=args)
    try:
        node = make_node()
    except KeyboardInterrupt:
        rclpy.try_shutdown()
        return
    except startup_errors as error:
        if not rclpy.ok():  # a Ctrl-C shut the context down under the constructor: it caused the error
            return
        print(f"{name}: {error}", file=sys.stderr, flush=True)
        rclpy.try_shutdown()
        sys.exit(startup_exit_code)
    spin_until_shutdown(node)
    if failed is not None and failed(node):
        sys.exit(1)
