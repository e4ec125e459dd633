"""What the whole-stack tests share: the policy they run, holding a command, a walking session."""

from __future__ import annotations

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
