"""`make bench-loop`: the policy node's 100 Hz loop while the whole stack runs and walks.

    python -m solo12_sim.bench_loop [--duration S] [--policy DIR] [--realtime-priority N] [--param N.K=V]

Starts the five nodes headless (stack_session), stands up, walks forward at
0.3 m/s for --duration s (default 20) and reads the policy node's own
measurements from its diagnostics, whose window is sized to cover the walk
(stats_window_ticks = 100 x duration):

- period error: |t_k - t_{k-1} - 10 ms| between successive loop ticks (monotonic clock);
- latency: joint state received (the policy node's callback) -> joint targets published.

For comparison it also prints the inter-arrival jitter of joint_targets as this
process receives them (includes DDS delivery). The machine's load average is
printed first: on a shared 2-core machine the figures depend on it. Last line:

    period_err_p99_ms=... period_err_max_ms=... latency_p99_ms=...
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

from solo12_sim.stack_session import StackError, StackSession, parse_params

WALK_VX_MPS = 0.3
CMD_PERIOD_S = 0.05


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="solo12_sim.bench_loop", description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=20.0, help="walking time measured (s)")
    parser.add_argument("--policy", default=None, help="policy bundle dir (default: the shipped one)")
    parser.add_argument(
        "--realtime-priority",
        type=int,
        default=None,
        help="policy_node realtime_priority (SCHED_FIFO; 0: off; default: the node's, 20)",
    )
    parser.add_argument("--log-dir", type=Path, default=None, help="node logs (default: a temp dir)")
    parser.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NODE.NAME=VALUE",
        help="extra node parameter, as for bringup (repeatable; the figures of record use none)",
    )
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if not args.duration > 1.0:
        print("--duration must be > 1 s", file=sys.stderr)
        return 2
    ticks = int(round(100 * args.duration))
    log_dir = args.log_dir or Path(tempfile.mkdtemp(prefix="solo12_bench_loop_"))
    try:
        node_params = parse_params(args.param)
    except ValueError as exc:
        print(exc, file=sys.stderr)
        return 2
    node_params.setdefault("sim_node", {})["gui"] = False
    node_params.setdefault("policy_node", {})["stats_window_ticks"] = ticks
    if args.realtime_priority is not None:
        node_params["policy_node"]["realtime_priority"] = args.realtime_priority
    if args.param:
        print(f"extra node parameters: {' '.join(args.param)}")
    print(
        f"load average before start: {' '.join(f'{x:.2f}' for x in os.getloadavg())} ({os.cpu_count()} CPUs)"
    )
    session = StackSession(
        log_dir,
        policy_dir=args.policy,
        node_params=node_params,
    )
    print(f"ROS_DOMAIN_ID={session.domain_id}; node logs in {log_dir}", flush=True)
    try:
        session.start()
        session.stand_up_and_walk()
        client = session.require_client()
        walk_start = len(client.watch.joint_target_times_s)
        print(f"walking at {WALK_VX_MPS} m/s for {args.duration:.0f} s ...", flush=True)
        steps = int(round(args.duration / CMD_PERIOD_S))
        for _ in range(steps):
            client.send_cmd_vel(WALK_VX_MPS)
            client.spin_for(CMD_PERIOD_S)
            session.check_alive()
        # The diagnostics after the walk cover its last `ticks` ticks.
        previous = client.policy_diagnostics()
        client.spin_until(lambda: client.policy_diagnostics() is not previous, 2.0)
        diag = client.policy_diagnostics()
        arrivals = np.array(client.watch.joint_target_times_s[walk_start:])
        state = client.bridge_state
        load = os.getloadavg()
    except StackError as exc:
        print(f"bench-loop failed: {exc}", file=sys.stderr)
        return 1
    finally:
        session.stop()
    if not diag:
        print("bench-loop failed: no diagnostics from policy_node", file=sys.stderr)
        return 1
    inter_arrival_err_ms = np.abs(np.diff(arrivals) - 0.01) * 1e3 if len(arrivals) > 2 else np.array([np.nan])
    print(f"bridge state at the end: {state}; load average at the end: {' '.join(f'{x:.2f}' for x in load)}")
    print(
        f"policy loop ({diag.get('period_err_count', '?')} periods): loop_hz={diag.get('loop_hz')} "
        f"skipped_ticks={diag.get('skipped_ticks')} realtime={diag.get('realtime')} "
        f"period_err_ms median={diag.get('period_err_ms_median')} p99={diag.get('period_err_ms_p99')} "
        f"max={diag.get('period_err_ms_max')}"
    )
    print(
        f"latency joint state received -> targets published (ms): median={diag.get('latency_ms_median')} "
        f"p99={diag.get('latency_ms_p99')} max={diag.get('latency_ms_max')}"
    )
    for key, label in (
        ("state_age", "joint state age at the tick"),
        ("publish", "publish call"),
        ("joint_gap", "between joint-state callbacks"),
    ):
        print(
            f"{label} (ms): median={diag.get(f'{key}_ms_median')} p99={diag.get(f'{key}_ms_p99')} "
            f"max={diag.get(f'{key}_ms_max')}"
        )
    print(
        f"input trigger: waited_ticks={diag.get('joint_waited_ticks')} "
        f"timeouts={diag.get('joint_wait_timeouts')} wait_ms median={diag.get('joint_wait_ms_median')} "
        f"p99={diag.get('joint_wait_ms_p99')} max={diag.get('joint_wait_ms_max')}"
    )
    print(
        f"inference (ms): median={diag.get('inference_ms_median')} p99={diag.get('inference_ms_p99')} "
        f"max={diag.get('inference_ms_max')}"
    )
    print(
        f"joint_targets as received here ({len(arrivals)} msgs, incl. DDS): inter-arrival error ms "
        f"p99={np.percentile(inter_arrival_err_ms, 99):.3f} max={np.max(inter_arrival_err_ms):.3f}"
    )
    print(
        f"period_err_p99_ms={float(diag['period_err_ms_p99']):.3f} "
        f"period_err_max_ms={float(diag['period_err_ms_max']):.3f} "
        f"latency_p99_ms={float(diag['latency_ms_p99']):.3f}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
