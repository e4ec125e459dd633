"""stress.Stress.recover without DDS: how the run goes on after a fall (issue 14's `make stress`).

A robot that tipped over without a latch is reset on sim_node (the bridge refuses to stand up
beyond its tilt limit), and stays down on hardware_node, where only a person could right it:
the run goes on damped instead of failing (one CI run fell during the onlookers, rolled onto its
back and ended `stress failed: pd_bridge/stand_up refused ... roll +3.14 rad`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from solo12_sim.stress import Stress


@dataclass
class Base:
    roll_rad: float = 0.0
    pitch_rad: float = 0.0


@dataclass
class FakeClient:
    base: Base
    latched: bool = False
    calls: list[str] = field(default_factory=list)

    def call(self, service: str, timeout_s: float) -> tuple[bool, str]:
        self.calls.append(service)
        if service == "reset":
            self.latched = False
            self.base = Base()
        return True, "ok"

    def spin_for(self, seconds: float) -> None:
        pass

    def spin_until(self, done, timeout_s: float) -> bool:
        return done()

    def actuator_latched(self) -> bool:
        return self.latched


class FakeSession:
    def __init__(self, client: FakeClient) -> None:
        self.client = client
        self.stood_up = 0

    def require_client(self) -> FakeClient:
        return self.client

    def stand_up_and_walk(self) -> None:
        self.stood_up += 1


def stress(actuator: str, base: Base, latched: bool = False) -> tuple[Stress, FakeSession]:
    session = FakeSession(FakeClient(base, latched))
    return Stress(session, hostile=None, actuator=actuator), session


def test_sim_resets_a_robot_that_tipped_over_without_a_latch():
    s, session = stress("sim", Base(roll_rad=3.14))
    assert s.recover(reset=False) is True
    assert session.client.calls == ["damp", "reset"] and session.stood_up == 1 and s.upright


def test_sim_stands_an_upright_robot_up_without_a_reset():
    s, session = stress("sim", Base(pitch_rad=0.4))
    assert s.recover(reset=False) is True
    assert session.client.calls == ["damp"] and session.stood_up == 1


def test_hardware_leaves_a_tipped_robot_down_and_the_run_goes_on(capsys):
    s, session = stress("hardware", Base(roll_rad=-3.1))
    assert s.recover(reset=False) is False
    assert not s.upright and session.stood_up == 0 and "reset" not in session.client.calls
    assert "tipped over (roll -3.10 rad" in capsys.readouterr().out
    # Later recoveries do nothing: the robot stays down for the rest of the run.
    assert s.recover(reset=True) is False and session.client.calls == ["damp"]


def test_hardware_latched_safety_is_named_as_such(capsys):
    s, session = stress("hardware", Base(), latched=True)
    assert s.recover(reset=True) is False and session.stood_up == 0
    assert "latched safety" in capsys.readouterr().out


def test_hardware_stands_an_upright_unlatched_robot_up():
    s, session = stress("hardware", Base(roll_rad=0.6))
    assert s.recover(reset=False) is True and session.stood_up == 1 and s.upright
