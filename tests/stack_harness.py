"""What the whole-stack tests share: the policy they run, holding a command, a walking session."""

from __future__ import annotations

import math
import os
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from ros_harness import REPO
from solo12_sim.stack_session import StackSession

# The shipped policy; SOLO12_STACK_TEST_POLICY points the tests at another bundle (a new export).
SHIPPED_POLICY = Path(os.environ.get("SOLO12_STACK_TEST_POLICY", REPO / "policies" / "solo12_flat"))


def hold(
    session: StackSession, cmd: tuple[float, float, float], seconds: float, period_s: float = 0.05
) -> None:
    """Publish cmd at 20 Hz for `seconds`, checking that every node is alive."""
    client = session.require_client()
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        client.send_cmd_vel(*cmd)
        client.spin_for(period_s)
        session.check_alive()


# The actuator nodes' diagnostics (1 Hz) that carry `sim_time_s`, their simulated clock.
SIM_NODE_STATUS = "sim"
DIAGNOSTICS_WAIT_S = 10.0  # ten periods: a loaded host can hold a node's timer back seconds


def fresh_sim_time_s(session: StackSession, status_name: str, cmd: tuple[float, float, float]) -> float:
    """The `sim_time_s` of the next `status_name` diagnostics to arrive, holding `cmd` meanwhile:
    a fresh reading, at most one 50 ms spin old."""
    client = session.require_client()
    asked_s = time.monotonic()
    while time.monotonic() - asked_s < DIAGNOSTICS_WAIT_S:
        hold(session, cmd, 0.05)
        sim_s = client.diagnostics_max(status_name, "sim_time_s", asked_s)  # the clock only grows
        if math.isfinite(sim_s):
            return sim_s
    latest = client.watch.diagnostics.get(status_name, {}).get("sim_time_s")
    raise AssertionError(
        f"no '{status_name}' diagnostics with sim_time_s in {DIAGNOSTICS_WAIT_S} s (the last said {latest})"
    )


class SimulatedHold:
    """Hold a command for a span of *simulated* time, as the actuator node's clock counts it.

    Under host stalls the simulators drop the time they owe the wall clock (sim_node re-anchors,
    the hardware adapter drops lag beyond its bound), so a wall-clock window holds less physics on
    a loaded machine: a CI run dropped 2.7 s of 10. Distances and angles are measured over this.
    `ticks()` yields once when the window opens (the starting clock reading), then after every
    50 ms spin; afterwards `sim_s` and `wall_s` say what the hold took.
    While it waits for the starting clock reading (up to a diagnostics period) it holds
    `lead_in_cmd`: zero from rest, or `cmd` itself to measure a motion already under way.
    """

    def __init__(
        self,
        session: StackSession,
        cmd: tuple[float, float, float],
        sim_seconds: float,
        status_name: str = SIM_NODE_STATUS,
        wall_cap_factor: float = 4.0,
        lead_in_cmd: tuple[float, float, float] = (0.0, 0.0, 0.0),
    ) -> None:
        self.session, self.cmd, self.sim_seconds, self.status_name = session, cmd, sim_seconds, status_name
        self.lead_in_cmd = lead_in_cmd
        self.wall_cap_s = wall_cap_factor * sim_seconds  # gives up if the clock crawls slower than this
        self.sim_s = self.wall_s = 0.0

    def ticks(self) -> Iterator[None]:
        diagnostics = self.session.require_client().watch.diagnostics
        started_sim_s = fresh_sim_time_s(self.session, self.status_name, self.lead_in_cmd)
        started_wall_s = time.monotonic()
        yield
        while self.sim_s < self.sim_seconds and self.wall_s < self.wall_cap_s:
            hold(self.session, self.cmd, 0.05)
            latest_s = diagnostics.get(self.status_name, {}).get("sim_time_s")
            if latest_s is not None and float(latest_s) - started_sim_s >= self.sim_seconds - 1.0:
                # Within a diagnostics period of the end: read the clock fresh.
                self.sim_s = fresh_sim_time_s(self.session, self.status_name, self.cmd) - started_sim_s
            self.wall_s = time.monotonic() - started_wall_s
            yield
        assert self.sim_s >= self.sim_seconds, (
            f"{self.sim_s:.2f} of {self.sim_seconds:g} simulated s in {self.wall_s:.1f} wall s"
        )


def ground_distance_m(
    session: StackSession, cmd: tuple[float, float, float], sim_seconds: float
) -> tuple[float, float]:
    """Hold `cmd` (already under way) for `sim_seconds` of simulated time: the straight-line
    ground distance the base covered, from odom, and the simulated seconds it took."""
    client = session.require_client()
    held = SimulatedHold(session, cmd, sim_seconds, lead_in_cmd=cmd)
    ticks = held.ticks()
    next(ticks)  # the window opens
    x0, y0 = client.base.x_m, client.base.y_m
    for _ in ticks:
        pass
    return math.hypot(client.base.x_m - x0, client.base.y_m - y0), held.sim_s


@contextmanager
def walking(session: StackSession) -> Iterator[StackSession]:
    """Start the session, stand up, walk (bridge `walking`) 1 s with a zero command; afterwards
    check that joint commands flowed and none (nor any joint target) was non-finite; always stop."""
    try:
        session.start()
        session.stand_up_and_walk()
        hold(session, (0.0, 0.0, 0.0), 1.0)
        yield session
        client = session.require_client()
        assert client.watch.joint_commands_received > 100
        assert client.watch.non_finite_joint_commands == 0, "a non-finite joint command was published"
        assert client.watch.non_finite_joint_targets == 0, "a non-finite joint target was published"
    finally:
        session.stop()
