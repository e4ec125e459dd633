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


def raise_other_threads_fifo(priority: int) -> str:
    """SCHED_FIFO at `priority` for every thread of this process that is still at normal scheduling
    (threads already real time keep theirs); '' on success, else the first refusal (Linux).

    For the threads a library starts and does not expose, the middleware's message reception
    among them: they hand the control loop its input, so they must not wait behind ordinary load.
    """
    try:
        tids = [int(tid) for tid in os.listdir("/proc/self/task")]
    except OSError as error:
        return str(error)
    for tid in tids:
        try:
            if os.sched_getscheduler(tid) != os.SCHED_OTHER:
                continue
            os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(int(priority)))
        except ProcessLookupError:
            continue  # the thread ended meanwhile
        except (AttributeError, OSError, ValueError) as error:
            return str(error) or type(error).__name__
    return ""
