"""Stack supervision (issue 14, item 6): essential and non-essential nodes, damping on the way out.

The sim stack from the colcon install (stack_session, as `make demo`), each test on its own
ROS_DOMAIN_ID with localhost discovery, every process ended by the session or the test:

- a non-essential node (classifier_node) killed mid-walk is reported and the walk goes on;
- an essential one (policy_node) killed: the bridge is damping within 200 ms of the kill;
- a clean SIGINT of bringup: the bridge damps before it exits, and the last command the
  actuator (sim_node) accepted is damping (kp 0, kd > 0), sim_node stopped after the bridge.
"""

from __future__ import annotations

import re
import time

import pytest
from ros_harness import NodeProcess
from solo12_sim.stack_session import StackError, StackSession
from stack_harness import SHIPPED_POLICY, ground_distance_m, hold, walking

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def upright(session: StackSession) -> bool:
    c = session.require_client()
    return abs(c.base.roll_rad) < 0.5 and abs(c.base.pitch_rad) < 0.5 and c.height_above_ground_m() > 0.09


def test_losing_the_classifier_is_reported_and_walking_goes_on(domain_id, tmp_path, capsys):
    session = StackSession(tmp_path / "logs", domain_id=domain_id, policy_dir=str(SHIPPED_POLICY))
    with walking(session) as s:
        c = s.require_client()
        hold(s, (0.3, 0.0, 0.0), 1.0)
        s.supervisor["classifier_node"].kill()
        # 3 simulated s (a host stall makes sim_node drop time); check_alive at 20 Hz all along:
        # it reports the loss, it does not raise.
        walked_m, walked_s = ground_distance_m(s, (0.3, 0.0, 0.0), 3.0)
        assert s.lost == ["classifier_node (rc=-9)"]
        # Over 3 wall s, so that one host stall does not read as a stopped policy.
        assert c.target_rate_hz(3.0) > 50.0, "the policy stopped publishing targets"
        assert c.bridge_state == "walking" and upright(s), (c.bridge_state, c.base)
        assert walked_m > 0.4, f"{walked_m:.2f} m in {walked_s:.2f} simulated s at 0.3 m/s"
    reports = [line for line in capsys.readouterr().out.splitlines() if "lost non-essential" in line]
    assert len(reports) == 1 and reports[0].startswith("lost non-essential classifier_node exited"), reports


def test_losing_the_policy_damps_within_200_ms(domain_id, tmp_path):
    session = StackSession(tmp_path / "logs", domain_id=domain_id, policy_dir=str(SHIPPED_POLICY))
    with walking(session) as s:
        c = s.require_client()
        seen = len(c.watch.bridge_states)
        killed_s = time.monotonic()
        s.supervisor["policy_node"].kill()
        with pytest.raises(StackError) as raised:
            hold(s, (0.0, 0.0, 0.0), 3.0)  # as the demo's drive loop: cmd_vel, spin, check_alive
        damped = [t for t, state in c.watch.bridge_states[seen:] if state == "damping"]
        assert damped, c.watch.bridge_states[seen:]
        latency_ms = 1e3 * (damped[0] - killed_s)
        print(f"policy killed -> bridge damping (state received): {latency_ms:.0f} ms; {raised.value}")
        assert latency_ms < 200.0, f"{latency_ms:.0f} ms"
        assert "policy_node exited with code -9" in str(raised.value)
        assert "bridge damping" in str(raised.value)


def test_sigint_of_bringup_ends_in_damping(domain_id, tmp_path):
    out = tmp_path / "demo"
    args = ["--headless", "--duration", "60", "--out", str(out)]
    with NodeProcess("solo12_sim", "bringup", domain_id, args=args) as bringup:
        assert bringup.wait_for_output("walking: cmd_vel script", 90.0), bringup.output()[-2000:]
        time.sleep(1.5)
        assert bringup.stop(timeout_s=30.0) == 0, bringup.output()[-2000:]
        output = bringup.output()
    ended = next(line for line in output.splitlines() if line.startswith("nodes ended: "))
    order = [item.split(" rc=")[0] for item in ended.removeprefix("nodes ended: ").split(", ")]
    assert order.index("policy_node") < order.index("pd_bridge_node") < order.index("sim_node"), ended
    assert all(item.endswith(" rc=0") for item in ended.removeprefix("nodes ended: ").split(", ")), ended
    bridge = (out / "logs" / "pd_bridge_node.log").read_text()
    sim = (out / "logs" / "sim_node.log").read_text()
    # Damping before the bridge exits: its target watchdog (policy stopped first: 0.25 s in the
    # sim, 50 ms on the robot) or its own shutdown, whichever comes first; then 10 damping commands.
    transitions = re.findall(r"-> (\w+): (.+)", bridge)
    assert transitions and transitions[-1][0] == "damping", transitions
    assert "shutdown: 10 damping commands" in bridge, bridge[-1500:]
    print(f"bridge: last transition -> damping: {transitions[-1][1]}")
    last = re.search(r"last accepted joint_commands (.+?), (\d+) ms ago", sim)
    assert last, sim[-1500:]
    print(f"sim_node's last accepted command: {last.group(1)}, {last.group(2)} ms before it stopped")
    # The bridge's damping mode: kp 0, kd = constants.SAFETY_KD_NM_S_PER_RAD (0.2 N m s/rad).
    assert last.group(1) == "damping (kp 0, kd 0.2)", last.group(0)
    assert output.strip().splitlines()[-1].endswith("lost_nodes=none"), output[-500:]
