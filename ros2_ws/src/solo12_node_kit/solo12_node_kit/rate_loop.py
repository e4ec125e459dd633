"""A fixed-rate loop on its own thread, paced by absolute deadlines on the monotonic clock.

Why not an rclpy timer: on a loaded 2-core machine the executor also serves
every subscription callback (joint states at 1 kHz from the sim), so a timer
callback waits behind them and the period jitters by milliseconds. A thread
that sleeps until an absolute deadline (deadline += period, never "sleep
period") does not accumulate drift, and wakes as soon as the OS lets it; the
executor releases the GIL while it waits for messages.

Optionally the thread asks for SCHED_FIFO at `realtime_priority` (Linux; needs
root or CAP_SYS_NICE / an rtprio limit): the loop then preempts the ordinary
load of a shared machine. It costs little (one step of ~0.1-0.5 ms per 10 ms)
and the kernel's RT throttling still bounds it. Without permission the loop
runs at normal priority and says so (`realtime` stays False). Measured with
`make bench-loop` on the loaded 2-core machine (load average ~9), SCHED_FIFO 20
vs normal: loop rate 97.7 vs 85.7 Hz and 95.2 vs 91.9 Hz, period error median
0.13 vs 0.94 ms and 0.17 vs 1.05 ms; the worst stalls (the whole machine) remain.

Phase lock (optional): `step` may return a phase error in seconds (positive: this
tick came later than the step would like, e.g. long after the sensor message it
uses arrived). The next deadline then moves by -gain x error, clamped to
+-max_phase_shift_s (0.1 ms, 1 % of a 10 ms period), so the grid slides slowly
into phase with the sensor stream without ever making one period visibly short
or long. Returning None leaves the grid alone.

Input trigger (optional, `ready` and `max_wait_s`): at a deadline the loop asks
`ready(now_s)` whether the input the step uses is fresh; if not, it waits for
`notify()` (the input's callback calls it when a new sample is stored) at most
`max_wait_s`, then ticks. The tick then comes right after a late sample rather
than just before it, so the step's input is fresh without the grid ever moving
by more than max_wait_s; a sample later than that leaves the tick on the grid
with the older input (`waited_ticks`, `wait_timeouts`, `wait_ms`).

If a tick is late by more than `max_lag_periods` periods (default 1: the machine
stalled), the missed ticks are dropped rather than run in a burst (`skipped_ticks`,
`schedule_resets`): a burst of policy steps would send the bridge stale-looking
targets in a row for nothing. The 1 kHz hardware loop allows 10: a few late cycles
are caught up, so its rate stays 1 kHz through the millisecond-scale wake-up jitter
of a normal kernel, and only a real stall restarts the schedule.

`on_stop(error)` runs in the loop's thread after its last step (error: what the step
raised, or None after stop()), for what must follow the last cycle at once and in
that thread: the hardware loop damps the legs there before the drivers time out.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

from solo12_node_kit.loop_stats import RollingStats
from solo12_node_kit.realtime import set_thread_fifo


class RateLoop:
    """Calls `step(now_s)` every `period_s`; records period error and lateness (ms)."""

    PHASE_GAIN = 0.2
    MAX_PHASE_SHIFT_S = 1e-4

    def __init__(
        self,
        period_s: float,
        step: Callable[[float], float | None],
        stats_capacity: int = 2000,
        clock: Callable[[], float] = time.monotonic,
        name: str = "rate_loop",
        realtime_priority: int = 0,
        max_lag_periods: float = 1.0,
        on_stop: Callable[[BaseException | None], None] | None = None,
        ready: Callable[[float], bool] | None = None,
        max_wait_s: float = 0.0,
    ) -> None:
        if not period_s > 0.0:
            raise ValueError(f"period must be > 0 s, got {period_s}")
        if not 0.0 <= max_wait_s < period_s:
            raise ValueError(f"max_wait_s must be in [0, period), got {max_wait_s}")
        if not max_lag_periods >= 1.0:
            raise ValueError(f"max_lag_periods must be >= 1, got {max_lag_periods}")
        self.period_s = float(period_s)
        self._step = step
        self._clock = clock
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self.period_error_ms = RollingStats(stats_capacity)  # |actual period - nominal|
        self.period_ms = RollingStats(stats_capacity)
        self.lateness_ms = RollingStats(stats_capacity)  # wake time - deadline
        self.max_lag_s = float(max_lag_periods) * self.period_s
        self._on_stop = on_stop
        self._ready = ready
        self.max_wait_s = float(max_wait_s)
        self._input_arrived = threading.Event()
        self.wait_ms = RollingStats(stats_capacity)  # per waited tick: deadline -> input arrived
        self.waited_ticks = 0
        self.wait_timeouts = 0  # waited max_wait_s and ticked with the older input
        self.skipped_ticks = 0
        self.schedule_resets = 0  # times more than max_lag_s behind: the missed ticks dropped
        self.ticks = 0
        self.error: BaseException | None = None
        self.realtime_priority = int(realtime_priority)
        self.realtime = False
        self.realtime_error = ""
        self._started = threading.Event()

    def start(self) -> None:
        """Start the thread; returns once it has set its scheduling (see `realtime`)."""
        self._thread.start()
        self._started.wait(timeout=1.0)

    def _set_scheduling(self) -> None:
        if self.realtime_priority <= 0:
            return
        self.realtime_error = set_thread_fifo(self.realtime_priority)
        self.realtime = not self.realtime_error

    def notify(self) -> None:
        """A new input sample is stored (any thread): a tick waiting for one goes now."""
        self._input_arrived.set()

    def _wait_for_input(self) -> float:
        """Wait for a fresh input at most max_wait_s; returns the time waited (s)."""
        # Clear before asking: a sample stored between the question and the wait sets the event.
        self._input_arrived.clear()
        waited_from = self._clock()
        if self._ready(waited_from):
            return 0.0
        self.waited_ticks += 1
        if not self._input_arrived.wait(self.max_wait_s):
            self.wait_timeouts += 1
        waited_s = self._clock() - waited_from
        self.wait_ms.add(waited_s * 1e3)
        return waited_s

    def stop(self, timeout_s: float = 1.0) -> None:
        self._stop.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout=timeout_s)

    def is_running(self) -> bool:
        return self._thread.is_alive()

    def _run(self) -> None:
        self._set_scheduling()
        self._started.set()
        try:
            self._run_ticks()
        finally:
            if self._on_stop is not None:
                self._on_stop(self.error)

    def _run_ticks(self) -> None:
        deadline = self._clock() + self.period_s
        last_start: float | None = None
        while not self._stop.is_set():
            delay = deadline - self._clock()
            if delay > 0.0 and self._stop.wait(delay):
                break
            waited_s = 0.0
            if self._ready is not None and self.max_wait_s > 0.0:
                waited_s = self._wait_for_input()
            start = self._clock()
            if last_start is not None:
                period = start - last_start
                self.period_ms.add(period * 1e3)
                self.period_error_ms.add(abs(period - self.period_s) * 1e3)
            self.lateness_ms.add((start - deadline) * 1e3)
            last_start = start
            try:
                phase_error_s = self._step(start)
            except BaseException as exc:  # the owner decides what a failed step means
                self.error = exc
                self._stop.set()
                break
            self.ticks += 1
            deadline += self.period_s
            if phase_error_s is not None and phase_error_s == phase_error_s:  # not NaN
                # The step measured its phase at `start`; the grid's is `waited_s` earlier. Without
                # this the grid would settle max_wait_s before the input, every tick waiting for it.
                phase_error_s -= waited_s
                shift = max(
                    -self.MAX_PHASE_SHIFT_S, min(self.MAX_PHASE_SHIFT_S, self.PHASE_GAIN * phase_error_s)
                )
                deadline -= shift
            now = self._clock()
            if now - deadline > self.max_lag_s:
                missed = int((now - deadline) / self.period_s)
                self.skipped_ticks += missed
                self.schedule_resets += 1
                deadline += missed * self.period_s
