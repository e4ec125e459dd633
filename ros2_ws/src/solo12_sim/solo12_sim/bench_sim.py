"""Benchmark sim_node alone: real-time factor, physics step time and the publish rates it reaches.

Starts sim_node from the colcon install on a ROS domain of its own, holds the robot
standing with a 100 Hz joint command (the contact load of normal use), reads the
node's 1 Hz diagnostics and counts what actually arrives at a subscriber in this
process. Prints one line per diagnostics second, then the summary line:

    real_time_factor=... step_time_us=... joint_states_hz=... imu_hz=... odom_hz=...
    received_joint_states_hz=... received_odom_hz=... lag_events=...
    joint_states_gap_p99_ms=... joint_states_gap_max_ms=...

Run: ./scripts/with_ros.sh .venv/bin/python -m solo12_sim.bench_sim [--duration 10] [--course flat]
"""

from __future__ import annotations

import argparse
import statistics
import time

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from solo12_description import constants as C
from solo12_node_kit.qos import topic_qos
from solo12_pd_bridge.joint_command_codec import JointCommand, encode
from trajectory_msgs.msg import JointTrajectory

from tests.ros_harness import NodeProcess, ProbeNode, unique_domain_id

WARMUP_S = 2.0  # start-up and the landing from the spawn height are not steady state


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10.0, help="measured seconds after warm-up")
    parser.add_argument("--course", default="flat")
    parser.add_argument("--joint-state-rate", type=float, default=500.0)
    parser.add_argument("--odom-rate", type=float, default=200.0)
    args = parser.parse_args()

    with unique_domain_id() as domain_id:
        probe = ProbeNode(domain_id, name="bench_sim")
        node = probe.node
        received = {"joint_states": 0, "odom": 0}
        arrivals_s: list[float] = []  # joint_states arrival times at this subscriber
        diagnostics: list[dict[str, str]] = []

        def count(key):
            return lambda _msg: received.__setitem__(key, received[key] + 1)

        def on_joint_states(_msg: JointState) -> None:
            received["joint_states"] += 1
            arrivals_s.append(time.monotonic())

        def on_diagnostics(msg: DiagnosticArray) -> None:
            for status in msg.status:
                if status.name == "sim":
                    diagnostics.append({kv.key: kv.value for kv in status.values})

        node.create_subscription(JointState, "joint_states", on_joint_states, topic_qos("joint_states"))
        node.create_subscription(Odometry, "odom", count("odom"), topic_qos("odom"))
        node.create_subscription(DiagnosticArray, "diagnostics", on_diagnostics, topic_qos("diagnostics"))
        command_pub = node.create_publisher(JointTrajectory, "joint_commands", topic_qos("joint_commands"))
        stand = encode(
            JointCommand.position(C.NOMINAL_JOINT_POS, C.STANDUP_KP_NM_PER_RAD, C.STANDUP_KD_NM_S_PER_RAD)
        )
        node.create_timer(0.01, lambda: command_pub.publish(stand))
        params = {
            "course": args.course,
            "joint_state_rate_hz": args.joint_state_rate,
            "odom_rate_hz": args.odom_rate,
            "command_publisher": "bench_sim",  # this probe stands in for the bridge (command_source)
        }
        with NodeProcess("solo12_sim", "sim_node", domain_id, params=params) as sim:
            if not probe.spin_until(lambda: received["joint_states"] > 0, 60.0):
                raise SystemExit(f"sim_node published nothing:\n{sim.output()}")
            probe.spin_for(WARMUP_S)
            received.update(joint_states=0, odom=0)
            arrivals_s.clear()
            first_diag = len(diagnostics)
            start_s = time.monotonic()
            probe.spin_for(args.duration)
            elapsed_s = time.monotonic() - start_s
        probe.close()

    window = diagnostics[first_diag:]
    if not window:
        raise SystemExit("no diagnostics from sim_node in the measured window")
    for d in window:
        print(
            f"rtf {d['real_time_factor']}  step {d['step_time_us']} us  "
            f"joint_states {d['joint_states_hz']} Hz  odom {d['odom_hz']} Hz  lag_events {d['lag_events']}"
        )

    def median(key: str) -> float:
        return statistics.median(float(d[key]) for d in window)

    summary = {
        "real_time_factor": f"{median('real_time_factor'):.3f}",
        "step_time_us": f"{median('step_time_us'):.0f}",
        "joint_states_hz": f"{median('joint_states_hz'):.0f}",
        "imu_hz": f"{median('imu_hz'):.0f}",
        "odom_hz": f"{median('odom_hz'):.0f}",
        "received_joint_states_hz": f"{received['joint_states'] / elapsed_s:.0f}",
        "received_odom_hz": f"{received['odom'] / elapsed_s:.0f}",
        "lag_events": str(sum(int(d["lag_events"]) for d in window)),
        **_gap_stats_ms(arrivals_s),
    }
    print(" ".join(f"{k}={v}" for k, v in summary.items()))


def _gap_stats_ms(arrivals_s: list[float]) -> dict[str, str]:
    """p99 and max gap between joint_states arrivals: what the bridge's 20 ms watchdog sees."""
    gaps_ms = sorted(1000.0 * (b - a) for a, b in zip(arrivals_s, arrivals_s[1:], strict=False))
    if not gaps_ms:
        return {"joint_states_gap_p99_ms": "nan", "joint_states_gap_max_ms": "nan"}
    p99 = gaps_ms[min(len(gaps_ms) - 1, int(0.99 * len(gaps_ms)))]
    return {"joint_states_gap_p99_ms": f"{p99:.1f}", "joint_states_gap_max_ms": f"{gaps_ms[-1]:.1f}"}


if __name__ == "__main__":
    main()
