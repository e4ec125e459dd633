"""`make bench-host`: the timing floor of this machine for the policy loop, without ROS or a policy.

Runs the policy node's own RateLoop (100 Hz, SCHED_FIFO at the node's default
priority when permitted) with a step that does nothing, for --duration s, and
reads the hypervisor's steal time from /proc/stat over the same span. Whatever
period error this loop shows, `make bench-loop` (the same loop inside the whole
stack) cannot beat: it says how much of bench-loop's figure is the host.

Last line: `host_period_err_p99_ms=... host_period_err_max_ms=... steal_pct=... realtime=...`
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from solo12_node_kit.rate_loop import RateLoop

DEFAULT_PRIORITY = 20  # policy_node's realtime_priority default


def read_cpu_jiffies() -> tuple[int, int]:
    """(total, steal) jiffies of all CPUs since boot; (0, 0) where /proc/stat is unavailable."""
    try:
        with open("/proc/stat") as f:
            fields = f.readline().split()
    except OSError:
        return 0, 0
    values = [int(v) for v in fields[1:]]
    steal = values[7] if len(values) > 7 else 0
    # guest and guest_nice (fields 9, 10) are already counted in user and nice.
    return sum(values[:8]), steal


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--duration", type=float, default=30.0, help="seconds measured")
    parser.add_argument("--rate", type=float, default=100.0, help="loop rate (Hz)")
    parser.add_argument("--realtime-priority", type=int, default=DEFAULT_PRIORITY, help="SCHED_FIFO; 0: off")
    args = parser.parse_args(argv)

    ticks = int(args.duration * args.rate)
    loop = RateLoop(
        1.0 / args.rate,
        lambda _now: None,
        stats_capacity=ticks + 10,
        name="bench_host",
        realtime_priority=args.realtime_priority,
    )
    total0, steal0 = read_cpu_jiffies()
    loop.start()
    time.sleep(args.duration)
    loop.stop()
    total1, steal1 = read_cpu_jiffies()

    err = loop.period_error_ms.values()
    if err.size == 0:
        print("no ticks measured")
        return 1
    steal_pct = 100.0 * (steal1 - steal0) / max(1, total1 - total0)
    p99, worst = float(np.percentile(err, 99)), float(err.max())
    print(
        f"rate {args.rate:g} Hz for {args.duration:g} s: {loop.ticks} ticks, {loop.skipped_ticks} skipped; "
        f"SCHED_FIFO {'on' if loop.realtime else 'off (' + (loop.realtime_error or 'priority 0') + ')'}"
    )
    print(
        f"period error (ms): median={np.median(err):.3f} p99={p99:.3f} max={worst:.3f}; "
        f"ticks > 1 ms off: {int(np.sum(err > 1.0))}, > 5 ms: {int(np.sum(err > 5.0))}"
    )
    print(f"steal time (hypervisor) over the run: {steal_pct:.2f} % of CPU time")
    print(
        f"host_period_err_p99_ms={p99:.3f} host_period_err_max_ms={worst:.3f} "
        f"steal_pct={steal_pct:.2f} realtime={int(loop.realtime)}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
