"""Rolling timing statistics and the absolute-deadline rate loop."""

import threading

import numpy as np
import pytest
from solo12_policy.loop_stats import RollingStats
from solo12_policy.rate_loop import RateLoop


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
    assert loop.skipped_ticks == 2
    assert starts[3] == pytest.approx(0.065)  # runs immediately (deadline 0.06 already passed)
    assert starts[4] == pytest.approx(0.07)  # and is back on the 10 ms grid
    assert loop.period_error_ms.summary().max == pytest.approx(25.0)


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
