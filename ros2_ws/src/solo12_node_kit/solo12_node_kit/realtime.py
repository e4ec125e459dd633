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


def raise_ros_threads_below(loop_priority: int) -> str:
    """Called from the thread that spins the executor, once a real-time loop runs at
    `loop_priority`: that thread goes one step below the loop, every other thread still at normal
    scheduling (Fast DDS's reception and event threads) two below. '' on success, else why the
    middleware threads stayed at normal priority, for the log.

    The executor thread holds the GIL while it runs a callback: descheduled at normal priority on
    a loaded machine, it would stall the loop behind it (priority inversion through the GIL). The
    middleware threads hand the executor its input: at normal priority they wait behind ordinary
    load first, and the loop's inputs look stale.
    """
    if loop_priority <= 1:
        return ""
    set_thread_fifo(loop_priority - 1)
    if loop_priority <= 2:
        return ""
    return raise_other_threads_fifo(loop_priority - 2)
