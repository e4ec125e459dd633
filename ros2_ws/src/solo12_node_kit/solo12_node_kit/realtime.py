"""Real-time scheduling for the control threads of the nodes (policy loop, hardware loop)."""

from __future__ import annotations

import os


def set_thread_fifo(priority: int) -> str:
    """SCHED_FIFO at `priority` for the calling thread (Linux); '' on success, else why not.

    pid 0 is the calling thread on Linux, so only that thread becomes real time. Needs root,
    CAP_SYS_NICE or an rtprio limit; the kernel's RT throttling still bounds the thread.
    """
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(priority)))
        return ""
    except (AttributeError, OSError, ValueError) as error:
        return str(error) or type(error).__name__
