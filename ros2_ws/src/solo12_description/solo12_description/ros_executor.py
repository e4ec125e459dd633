"""How every node of this stack spins: rclpy's C++ EventsExecutor, shut down cleanly on Ctrl-C.

Why not `rclpy.spin(node)`: on this 2-core class of machine the Python
SingleThreadedExecutor of Jazzy costs ~0.6 ms of CPU per received message
(it rebuilds its wait set in Python every time), so a node taking joint
states, IMU and odometry at a few hundred Hz each burns most of a core doing
nothing. The EventsExecutor (rclpy.experimental, C++) costs ~0.17 ms per
message measured the same way. It is spun in short slices so that a shutdown
(Ctrl-C, or rclpy.try_shutdown from a callback) ends the loop at once.

Callbacks that race the shutdown (a timer publishing while Ctrl-C tears the
context down) raise inside the executor; once the context is no longer ok that
is a shutdown, not a failure. Anything raised while the context is alive is real.
"""

from __future__ import annotations

import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node

SPIN_SLICE_S = 0.1
# A callback can fail a moment before Ctrl-C's shutdown shows in context.ok().
SHUTDOWN_GRACE_S = 0.5


def spin_until_shutdown(node: Node) -> None:
    """Spin `node` until its context shuts down; then destroy it and shut rclpy down."""
    executor = EventsExecutor(context=node.context)
    executor.add_node(node)
    try:
        while node.context.ok():
            executor.spin_once(timeout_sec=SPIN_SLICE_S)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if not _shutting_down(node):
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
