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
"""

from __future__ import annotations

import signal
import threading
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.signals import uninstall_signal_handlers

SPIN_SLICE_S = 0.1
# A callback can fail a moment before a shutdown from elsewhere shows in context.ok().
SHUTDOWN_GRACE_S = 0.5
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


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
