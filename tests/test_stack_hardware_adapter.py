"""The whole stack on hardware_node (adapter=pybullet) in place of sim_node: it must walk (issue 6).

The same five-node StackSession as tests/test_stack_sim_in_the_loop.py, from the colcon install,
with the shipped flat policy; only the node that owns the actuators changes: hardware_node runs
its 1 kHz HardwareLoop (motor mapping, limits, command watchdog) against the PyBullet SOLO12,
whose simulated drivers keep wall time (pybullet_robot_adapter). The robot stands up, walks at
vx 0.3 m/s for 10 s of simulated time and must cover >= 2 m along its heading without falling;
every node is ended by the session (SIGINT, then SIGKILL).

The walk is timed by the simulated drivers' own clock (hardware_node's `sim_time_s` diagnostic),
not the wall: under host stalls the adapter drops the time it owes (as sim_node does), and a CI
run with 2.7 s of 10 dropped covered 1.89 m in 10 wall seconds at an honest 0.26 m/s.

Watchdogs as in the sim session, for this VM's host stalls (sim_stack.SIM_WATCHDOG_S): the
bridge and policy run 0.25 s joint-state/IMU/target timeouts, and hardware_node's command timeout
(50 ms on the robot) is 0.25 s through a copy of the shipped config. No wall-clock assertions.
"""

from __future__ import annotations

import math

import pytest
from solo12_sim.hardware_actuator import DIAGNOSTICS_NAME, hardware_actuator
from solo12_sim.stack_session import StackSession
from solo12_sim.world import FALL_BASE_HEIGHT_M, FALL_TILT_RAD
from stack_harness import SHIPPED_POLICY, SimulatedHold, walking

pytestmark = [pytest.mark.ros, pytest.mark.slow]

COMMAND_TIMEOUT_S = 0.25  # hardware_node's /joint_commands watchdog in this session (robot: 0.05)
WALK_VX_MPS = 0.3
WALK_S = 10.0  # simulated seconds
# Upright at the end, as the sim test's upright(): tilt under 0.5 rad, base above 9 cm.
UPRIGHT_TILT_RAD = 0.5
UPRIGHT_BASE_HEIGHT_M = 0.09


@pytest.fixture
def walking_stack(domain_id, tmp_path):
    """The stack on hardware_node, standing, then walking (bridge `walking`) with a zero command."""
    session = StackSession(
        tmp_path / "logs",
        domain_id=domain_id,
        policy_dir=str(SHIPPED_POLICY),
        actuator=hardware_actuator(tmp_path, COMMAND_TIMEOUT_S),
    )
    with walking(session) as s:
        yield s


def hardware_diagnostics(session: StackSession) -> dict[str, str]:
    return session.require_client().watch.diagnostics.get(DIAGNOSTICS_NAME, {})


def test_stack_walks_forward_on_hardware_node(walking_stack):
    s = walking_stack
    c = s.require_client()
    forward_m = 0.0
    lowest_m, worst_tilt_rad = math.inf, 0.0
    walk = SimulatedHold(s, (WALK_VX_MPS, 0.0, 0.0), WALK_S, DIAGNOSTICS_NAME)
    last = c.base
    for _ in walk.ticks():  # 0.3 m/s for 10 s of simulated time is 3 m
        now = c.base
        dx, dy = now.x_m - last.x_m, now.y_m - last.y_m
        # Along the heading, which may wander a little (yaw-rate tracking error), as the sim test.
        forward_m += dx * math.cos(now.yaw_rad) + dy * math.sin(now.yaw_rad)
        lowest_m = min(lowest_m, c.height_above_ground_m())
        worst_tilt_rad = max(worst_tilt_rad, abs(now.roll_rad), abs(now.pitch_rad))
        last = now
    diag = hardware_diagnostics(s)
    print(
        f"hardware_node stack: {forward_m:.2f} m forward in {walk.sim_s:.2f} simulated s "
        f"({walk.wall_s:.2f} wall s) at {WALK_VX_MPS} m/s, "
        f"lowest base {lowest_m:.3f} m, worst tilt {worst_tilt_rad:.3f} rad; hardware_node: "
        f"loop {diag.get('loop_hz')} Hz, sim real-time factor {diag.get('sim_real_time_factor')}, "
        f"sim dropped {diag.get('sim_dropped_s')} s in {diag.get('sim_lag_events')} stalls, "
        f"{diag.get('loop_stalls')} loop stalls > 20 ms"
    )
    hw_log = s.supervisor["hardware_node"].output()
    bridge_log = s.supervisor["pd_bridge_node"].output()
    # 3 m commanded; the first second is acceleration: at least 2 m (issue 6).
    assert forward_m >= 2.0, (forward_m, c.base, bridge_log[-500:])
    # No fall at any odom sample, by the simulator's definition (world.py: tilt past 1 rad or the
    # base under 8 cm), and upright at the end as the sim test asks.
    assert lowest_m > FALL_BASE_HEIGHT_M and worst_tilt_rad < FALL_TILT_RAD, (lowest_m, worst_tilt_rad)
    end_tilt_rad = max(abs(c.base.roll_rad), abs(c.base.pitch_rad))
    assert end_tilt_rad < UPRIGHT_TILT_RAD and c.height_above_ground_m() > UPRIGHT_BASE_HEIGHT_M, c.base
    assert c.bridge_state == "walking", (c.bridge_state, bridge_log[-500:])
    assert "safety mode" not in hw_log, hw_log[-500:]
    assert diag.get("state") == "active", diag
