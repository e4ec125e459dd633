"""SIGINT and SIGTERM as a stop request, whatever signal dispositions the process inherited (ROS-free).

Why explicit handlers: a process started from a script with `&` (or by nohup, or by any
parent that ignores SIGINT) inherits SIGINT as *ignored*. Python then installs no
KeyboardInterrupt handler, and a Ctrl-C or a supervisor's SIGINT is dropped by the kernel
until some handler is installed (rclpy's comes with rclpy.init, ours in spin_until_shutdown:
both after the node's imports and constructor). So every node (executor.run_node) and
every stack supervisor (solo12_sim.bringup, StackSession) installs StopSignals first thing,
and a supervisor gives its children the default dispositions back between fork and exec
(`reset_in_child`), so they never inherit an ignored SIGINT at all. A signal that arrives
before the first handler (interpreter start-up and imports, about 1-2 s here) under an
inherited SIG_IGN is lost: no code runs yet that could see it.

Why a flag: a handler that raises KeyboardInterrupt raises it wherever the main thread is,
also inside rclpy's C++ message conversion (a subscription's take calls the message's Python
constructor), where pybind11 swallows it and raises "RuntimeError: Unable to convert call
argument '0' to Python object" instead (measured: 7 of 20 SIGINTs to a loop of publish +
spin_once). The handler therefore only sets a flag that loops poll between spins (`check`),
except while `interrupting` (a constructor, which has no loop to poll: it is aborted at once,
and whatever error the abort causes counts as the stop). The first signal also restores the
default dispositions, so a second Ctrl-C ends a clean stop that hangs.
"""

from __future__ import annotations

import signal
import threading

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopSignals:
    """Set by SIGINT/SIGTERM once install()ed (main thread), or by stop()."""

    def __init__(self, interrupting: bool = False) -> None:
        self._event = threading.Event()
        self.signal_name = ""  # 'SIGINT' or 'SIGTERM' once a signal came; '' for stop() or none
        # True: the handler also raises KeyboardInterrupt (for code without a loop to poll).
        self.interrupting = interrupting
        self._previous: dict[int, object] = {}

    def install(self) -> bool:
        """Own handlers for SIGINT and SIGTERM; False (nothing done) outside the main thread."""
        if threading.current_thread() is not threading.main_thread():
            return False
        for sig in STOP_SIGNALS:
            self._previous[sig] = signal.signal(sig, self._on_signal)
        return True

    def uninstall(self) -> None:
        """The handlers that were there before install() (SIG_IGN included)."""
        for sig, previous in self._previous.items():
            signal.signal(sig, previous if previous is not None else signal.SIG_DFL)
        self._previous.clear()

    def _on_signal(self, signum, _frame) -> None:
        self.signal_name = signal.Signals(signum).name
        self._event.set()
        for sig in STOP_SIGNALS:  # a second signal forces the exit, should the clean stop hang
            signal.signal(sig, signal.SIG_DFL)
        if self.interrupting:
            raise KeyboardInterrupt(self.signal_name)

    def stop(self) -> None:
        self._event.set()

    def is_set(self) -> bool:
        return self._event.is_set()

    def check(self) -> None:
        """Raise KeyboardInterrupt if a stop was requested: call it between spins, never inside one."""
        if self._event.is_set():
            raise KeyboardInterrupt(self.signal_name or "stop requested")

    def __enter__(self) -> StopSignals:
        self.install()
        return self

    def __exit__(self, *exc: object) -> None:
        self.uninstall()


def reset_in_child() -> None:
    """Default SIGINT/SIGTERM dispositions: for a child between fork and exec (a preexec_fn).

    An ignored disposition survives exec; a handler does not. Without this, every child of a
    supervisor started with `&` or nohup ignores the SIGINT it is stopped with until its own
    handlers are up, and ignores the death signal of a supervisor killed while it imports.
    """
    for sig in STOP_SIGNALS:
        signal.signal(sig, signal.SIG_DFL)
