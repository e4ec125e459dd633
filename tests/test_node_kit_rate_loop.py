"""The node kit's rolling timing statistics and absolute-deadline rate loop (policy and hardware loops)."""

import threading

import numpy as np
import pytest
from solo12_node_kit.loop_stats import RollingStats
from solo12_node_kit.rate_loop import RateLoop


def test_rolling_stats_hand_computed():
    s = RollingStats(capacity=4)
    assert s.summary().count == 0 and np.isnan(s.summary().median)
    for v in (1.0, 2.0, 3.0, float("nan"), 10.0):  # NaN is ignored
        s.add(v)
    summary = s.summary()
    # Samples 1, 2, 3, 10: median (2 + 3) / 2 = 2.5, max 10, mean 4.
    assert summary.count == 4 and summary.median == 2.5 and summary.max == 10.0 and summary.mean == 4.0
    # p99 by linear interpolation between 3 and 10 at 0.99 * 3 = 2.97: 3 + 0.97 * 7 = 9.79.
    assert summary.p99 == pytest.approx(9.79)
    s.add(4.0)  # ring full: 1 drops out
    assert list(s.values()) == [2.0, 3.0, 10.0, 4.0]
    assert s.summary().as_dict("inference", "ms")["inference_ms_max"] == "10.000"


def test_rate_loop_keeps_absolute_deadlines_and_drops_missed_ticks():
    starts: list[float] = []
    done = threading.Event()
    clock = {"t": 0.0}

    def fake_clock() -> float:
        return clock["t"]

    loop = RateLoop(0.01, lambda now: None, clock=fake_clock)

    def step(now: float) -> None:
        starts.append(now)
        # The third step stalls for 35 ms: ticks at 0.04, 0.05 are missed, next at 0.06.
        clock["t"] += 0.035 if len(starts) == 3 else 0.001
        if len(starts) == 5:
            loop.stop()
            done.set()

    loop._step = step
    # Event.wait with a fake clock would really sleep; make "sleep" advance the fake clock instead.
    loop._stop.wait = lambda delay: (clock.__setitem__("t", clock["t"] + delay), loop._stop.is_set())[1]
    loop._run()
    assert done.is_set()
    # Deadlines 0.01, 0.02, 0.03; the third step ends at 0.065, 0.025 s past the next deadline 0.04:
    # int(0.025 / 0.01) = 2 whole periods are dropped (0.04, 0.05), the next deadline is 0.06.
    assert starts[:3] == pytest.approx([0.01, 0.02, 0.03])
    assert loop.skipped_ticks == 2 and loop.schedule_resets == 1
    assert starts[3] == pytest.approx(0.065)  # runs immediately (deadline 0.06 already passed)
    assert starts[4] == pytest.approx(0.07)  # and is back on the 10 ms grid
    assert loop.period_error_ms.summary().max == pytest.approx(25.0)


def _run_on_fake_clock(loop: RateLoop, clock: dict[str, float]) -> None:
    """Run the loop in this thread; its "sleep" advances the fake clock instead of sleeping."""
    loop._stop.wait = lambda delay: (clock.__setitem__("t", clock["t"] + delay), loop._stop.is_set())[1]
    loop._run()


def test_a_loop_allowed_to_lag_catches_up_in_a_burst_and_resets_only_beyond():
    # The hardware loop's rule: up to max_lag_periods behind, the missed cycles run at once.
    clock = {"t": 0.0}
    starts: list[float] = []
    loop = RateLoop(0.001, lambda now: None, clock=lambda: clock["t"], max_lag_periods=10)

    def step(now: float) -> None:
        starts.append(now)
        # Step 2 stalls 3.5 ms (caught up); step 8 stalls 15.5 ms (beyond 10 periods: reset).
        clock["t"] += {2: 0.0035, 8: 0.0155}.get(len(starts), 0.0)
        if len(starts) == 14:
            loop.stop()

    loop._step = step
    _run_on_fake_clock(loop, clock)
    # Deadlines 1, 2 ms; step 2 ends at 5.5 ms: deadlines 3, 4, 5 run at once, then 6 ms on the grid.
    assert starts[:8] == pytest.approx([0.001, 0.002, 0.0055, 0.0055, 0.0055, 0.006, 0.007, 0.008])
    # Step 8 ends at 23.5 ms, 14.5 ms past the next deadline (9 ms): 14 whole ticks dropped (the
    # only reset), the next deadline 23 ms runs at once, then the grid again.
    assert loop.schedule_resets == 1 and loop.skipped_ticks == 14
    assert starts[8:10] == pytest.approx([0.0235, 0.024])


@pytest.mark.parametrize("fails", [False, True])
def test_on_stop_runs_in_the_loop_thread_after_the_last_step(fails):
    seen: list[tuple[str, BaseException | None]] = []
    ended = threading.Event()

    def step(now: float) -> None:
        if fails:
            raise RuntimeError("driver gone")

    def on_stop(error: BaseException | None) -> None:
        seen.append((threading.current_thread().name, error))
        ended.set()

    loop = RateLoop(0.001, step, name="cycles", on_stop=on_stop)
    loop.start()
    if not fails:
        loop.stop(timeout_s=2.0)
    assert ended.wait(timeout=2.0)
    ((thread_name, error),) = seen
    assert thread_name == "cycles"
    assert (type(error), str(error)) == ((RuntimeError, "driver gone") if fails else (type(None), "None"))


def test_rate_loop_reports_a_failing_step_and_stops():
    def step(now: float) -> None:
        raise RuntimeError("boom")

    loop = RateLoop(0.001, step)
    loop.start()
    loop._thread.join(timeout=2.0)
    assert not loop.is_running()
    assert isinstance(loop.error, RuntimeError)


def test_phase_lock_shifts_deadlines_by_a_clamped_fraction():
    clock = {"t": 0.0}
    starts: list[float] = []
    errors = iter([0.0002, 0.01, -0.01, None, 0.0])  # s; the second and third are clamped to 0.1 ms
    loop = RateLoop(0.01, lambda now: None, clock=lambda: clock["t"])

    def step(now: float):
        starts.append(now)
        if len(starts) == 5:
            loop.stop()
        return next(errors)

    loop._step = step
    loop._stop.wait = lambda delay: (clock.__setitem__("t", clock["t"] + delay), loop._stop.is_set())[1]
    loop._run()
    # Deadlines: 0.01; then +10 ms - 0.2 * 0.2 ms = 0.01996; - 0.1 ms (clamped) -> 0.02986;
    # + 0.1 ms (clamped) -> 0.03996; None: no shift -> 0.04996.
    assert starts == pytest.approx([0.01, 0.01996, 0.02986, 0.03996, 0.04996])


def _fake_input_wait(loop: RateLoop, clock: dict[str, float], arrivals_after_s: list[float | None]):
    """Replace the loop's wait for notify(): the n-th wait sees an input arrive after
    arrivals_after_s[n] (None: none within max_wait_s), advancing the fake clock as it goes."""
    arrivals = iter(arrivals_after_s)

    def wait(timeout: float) -> bool:
        after = next(arrivals)
        if after is None or after > timeout:
            clock["t"] += timeout
            return False
        clock["t"] += after
        return True

    loop._input_arrived.wait = wait


def test_input_trigger_waits_for_a_late_input_at_most_max_wait():
    clock = {"t": 0.0}
    starts: list[float] = []
    fresh = iter([True, False, False, True])  # ready() at the four deadlines
    loop = RateLoop(
        0.01, lambda now: None, clock=lambda: clock["t"], ready=lambda now: next(fresh), max_wait_s=0.001
    )

    def step(now: float) -> None:
        starts.append(now)
        if len(starts) == 4:
            loop.stop()

    loop._step = step
    # Tick 2: the input comes 0.3 ms after the deadline; tick 3: none within the 1 ms bound.
    _fake_input_wait(loop, clock, [0.0003, None])
    _run_on_fake_clock(loop, clock)
    assert starts == pytest.approx([0.01, 0.0203, 0.031, 0.04])  # the grid itself does not move
    assert loop.waited_ticks == 2 and loop.wait_timeouts == 1
    assert list(loop.wait_ms.values()) == pytest.approx([0.3, 1.0])
    # Periods 10, 10.3, 10.7, 9 ms: a wait costs the period at most max_wait_s either side.
    assert loop.period_error_ms.summary().max == pytest.approx(1.0)


def test_phase_lock_counts_from_the_deadline_after_a_wait():
    # The step measures its phase at its start; after a wait the grid's phase is earlier by the
    # wait. A step that finds itself exactly in phase after waiting 0.5 ms must still move the
    # grid later (by the clamped 0.1 ms), or the grid would settle where every tick waits.
    clock = {"t": 0.0}
    starts: list[float] = []
    fresh = iter([False, True, True])
    loop = RateLoop(
        0.01, lambda now: None, clock=lambda: clock["t"], ready=lambda now: next(fresh), max_wait_s=0.001
    )

    def step(now: float):
        starts.append(now)
        if len(starts) == 3:
            loop.stop()
        return 0.0

    loop._step = step
    _fake_input_wait(loop, clock, [0.0005])
    _run_on_fake_clock(loop, clock)
    # Deadline 0.01, tick after the 0.5 ms wait; error 0 - 0.5 ms -> shift -0.1 ms (clamped):
    # next deadline 0.0201; then in phase, no shift.
    assert starts == pytest.approx([0.0105, 0.0201, 0.0301])


def test_max_wait_must_be_shorter_than_the_period():
    with pytest.raises(ValueError, match="max_wait_s"):
        RateLoop(0.01, lambda now: None, ready=lambda now: True, max_wait_s=0.01)
