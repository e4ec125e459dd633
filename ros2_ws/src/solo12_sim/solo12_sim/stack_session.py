"""Bring the whole stack up to walking and down again: shared by bringup, bench_loop and the tests.

`StackSession` = the process supervisor (the nodes of the stack description,
solo12_sim.sim_stack, from the colcon install, one log file each) + a
`StackClient` on the same domain. `start()` waits until every node is up (odom,
height map, terrain class, bridge state and policy targets all arriving),
`stand_up_and_walk()` calls pd_bridge/stand_up, waits for `standing`, calls
pd_bridge/walk and waits for `walking`. Failures raise
`StackError` with a one-line reason naming the node and the tail of its log.

SIGINT/SIGTERM while a session runs (from start() to stop()) are a flag that its client
checks between spins and raises there as KeyboardInterrupt, whatever dispositions the
process inherited (solo12_node_kit.stop_signals): a tool started with `&` still stops,
and the interrupt never lands inside rclpy's message conversion, where it surfaced as
"RuntimeError: Unable to convert call argument" (pybullet runner, fig5). The caller's
`finally: session.stop()` then ends the nodes (SIGINT, wait, SIGKILL).
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from collections.abc import Mapping
from pathlib import Path

from solo12_node_kit.stop_signals import StopSignals

from solo12_sim.sim_stack import SESSION_NODES
from solo12_sim.stack_client import StackClient
from solo12_sim.stack_supervisor import (
    DomainClaim,
    NodeSpec,
    StackSupervisor,
    ros_environment,
    stack_nodes,
)

SETTLE_AFTER_START_S = 2.0


class StackError(RuntimeError):
    """The stack did not come up or stopped working; str() says what and where."""


class StackSession:
    def __init__(
        self,
        log_dir: Path,
        domain_id: int | None = None,
        policy_dir: str | None = None,
        course: str | None = None,
        node_params: Mapping[str, Mapping[str, object]] | None = None,
        env: Mapping[str, str] | None = None,
        actuator: NodeSpec | None = None,
        stop: StopSignals | None = None,
        gui: bool | None = None,
    ) -> None:
        """The nodes and their parameters: the stack description (sim_stack, the launch file's too),
        with course, policy_dir and gui (None: the node's default) as its arguments.

        node_params: extra parameters by executable name, e.g. {"pd_bridge_node": {"imu_timeout_s": 0.1}};
        they override the description's (the simulation's watchdog values).

        actuator: the node that owns the actuators in place of sim_node (e.g. hardware_node);
        every other node runs unchanged, which is the point of the topic contract.

        Domain: domain_id if given, else ROS_DOMAIN_ID of env (or os.environ), else a free one
        of DEFAULT_DOMAIN_IDS, held until stop() so two demos on one machine never meet.

        stop: the caller's installed StopSignals (bringup holds one for its whole run); without
        one, start() installs its own (main thread only) and stop() takes it out again.
        """
        base = dict(os.environ if env is None else env)
        self._claim: DomainClaim | None = None
        if domain_id is None and "ROS_DOMAIN_ID" not in base:
            self._claim = DomainClaim()
            domain_id = self._claim.domain_id
        self.env = ros_environment(domain_id, base=base)
        self.domain_id = int(self.env["ROS_DOMAIN_ID"])
        specs = stack_nodes(policy_dir, course, node_params, gui=gui)
        if actuator is not None:
            # The actuator's place in the supervision: essential, stopped last (sim_stack).
            placed = dataclasses.replace(actuator, essential=True, stop_rank=specs[0].stop_rank)
            specs = [placed if spec.executable == "sim_node" else spec for spec in specs]
        self.supervisor = StackSupervisor(specs, Path(log_dir), self.env)
        self.client: StackClient | None = None
        self.stop_signals = stop
        self._own_stop: StopSignals | None = None
        # Non-essential nodes that exited while the stack walked on: 'classifier_node (rc=-9)'.
        self.lost: list[str] = []

    # --- lifecycle -------------------------------------------------------------------------------
    def start(self, timeout_s: float = 90.0) -> None:
        """Start every node and wait until the stack publishes what walking needs."""
        if self.stop_signals is None:
            self._own_stop = StopSignals()
            if self._own_stop.install():
                self.stop_signals = self._own_stop
        self.supervisor.start()
        self.client = StackClient(self.domain_id, name="stack_operator", stop=self.stop_signals)
        checks = {
            "odom": lambda c: c.odom_age_s() < 0.5,
            "height_map": lambda c: math.isfinite(c.ground_height_m),
            "terrain_type": lambda c: bool(c.terrain_class),
            "pd_bridge/state": lambda c: bool(c.bridge_state),
            "joint_targets": lambda c: c.target_rate_hz(0.5) > 20.0,
        }
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self.check_alive(strict=True)
            self.client.spin_for(0.1)
            if all(check(self.client) for check in checks.values()):
                # Let start-up transients (imports, first allocations in every node) pass before
                # the bridge's 20 ms joint-state watchdog matters.
                self.client.spin_for(SETTLE_AFTER_START_S)
                self.check_alive(strict=True)
                return
        missing = [name for name, check in checks.items() if not check(self.client)]
        raise StackError(f"stack not up after {timeout_s:.0f} s: nothing on {', '.join(missing)}")

    def stand_up_and_walk(self, standing_timeout_s: float = 10.0, attempts: int = 2) -> None:
        """stand_up, wait for `standing`, walk, wait for `walking`.

        A stand-up the bridge aborts to damping (a watchdog tripping on a loaded machine) is
        retried from damping, as an operator would, up to `attempts` times in all; each abort
        is printed with the bridge's reason.
        """
        client = self.require_client()
        for attempt in range(1, attempts + 1):
            seen = len(client.watch.bridge_states)
            self._request_until_accepted("stand_up", timeout_s=standing_timeout_s)

            def settled(seen: int = seen) -> bool:
                # A state message after the request: the old 'damping' must not count.
                return any(state in ("standing", "damping") for _, state in client.watch.bridge_states[seen:])

            client.spin_until(settled, standing_timeout_s)
            if client.bridge_state == "standing":
                break
            reason = self.last_bridge_fault()
            if attempt == attempts or client.bridge_state != "damping":
                raise StackError(f"bridge did not reach 'standing' (state {client.bridge_state!r}: {reason})")
            print(f"stand-up aborted ({reason}); retrying", flush=True)
        self._request("walk")
        if not client.spin_until(lambda: client.bridge_state == "walking", 2.0):
            raise StackError(f"bridge did not reach 'walking' (state {client.bridge_state!r})")

    def last_bridge_fault(self) -> str:
        """The bridge's last '-> damping' log line, or '' ."""
        if "pd_bridge_node" not in self.supervisor.processes:
            return ""
        lines = [
            line for line in self.supervisor["pd_bridge_node"].output().splitlines() if "-> damping" in line
        ]
        return lines[-1].split("]: ", 1)[-1] if lines else ""

    def _request_until_accepted(self, service: str, timeout_s: float) -> None:
        """Call until the bridge accepts: just after start it may not have its first joint state yet."""
        client = self.require_client()
        deadline = time.monotonic() + timeout_s
        while True:
            ok, message = client.call(service)
            if ok:
                return
            if time.monotonic() > deadline:
                raise StackError(f"pd_bridge/{service} refused for {timeout_s:.0f} s: {message}")
            self.check_alive()
            client.spin_for(0.5)

    def _request(self, service: str) -> None:
        ok, message = self.require_client().call(service)
        if not ok:
            raise StackError(f"pd_bridge/{service} refused: {message}")

    def check_alive(self, strict: bool = False) -> None:
        """Supervision: what an exited node means (sim_stack's essential or not).

        A non-essential node that exited is reported once (one line, kept in `lost` for the
        summary) and walking goes on. An essential one ends in damping first: with the bridge
        alive it is asked to damp at once (its own target watchdog is the backstop), with the
        bridge gone the actuator's command watchdog latches damping on its own; then StackError
        says which node exited, with the end of its log and how the damping was seen. strict
        (start-up): any exit is a StackError, as a stack that never came up.
        """
        for label, process in self.supervisor.processes.items():
            if process.alive() or f"{label} (rc={process.returncode()})" in self.lost:
                continue
            tail = self.supervisor.last_lines(label, 3).replace("\n", " | ")
            what = f"{label} exited with code {process.returncode()}: {tail}"
            if strict:
                raise StackError(what)
            if not process.spec.essential:
                self.lost.append(f"{label} (rc={process.returncode()})")
                print(f"lost non-essential {what[:300]}; walking goes on", flush=True)
                continue
            raise StackError(f"{what}; {self.damp_after_loss(label)}")

    def damp_after_loss(self, label: str, timeout_s: float = 1.5) -> str:
        """After essential node `label` exited: make sure the robot ends in damping; says how."""
        client = self.client
        if client is None:
            return "no client to confirm damping"
        bridge = self.supervisor.processes.get("pd_bridge_node")
        start = time.monotonic()
        if bridge is not None and bridge.alive():
            if client.bridge_state != "damping":
                ok, message = client.call("damp", timeout_s=timeout_s)
                if not ok:
                    return f"damp request failed: {message}"
            if client.spin_until(lambda: client.bridge_state == "damping", timeout_s):
                return f"bridge damping {1e3 * (time.monotonic() - start):.0f} ms after the exit was seen"
            return f"bridge not damping after {timeout_s:g} s (state {client.bridge_state!r})"

        # The actuator's command watchdog latches damping on its own; sim/state (hardware/state) says so.
        if client.spin_until(client.actuator_latched, timeout_s):
            return "actuator latched damping (command watchdog)"
        return f"actuator damping not confirmed within {timeout_s:g} s"

    def require_client(self) -> StackClient:
        if self.client is None:
            raise StackError("stack not started")
        return self.client

    def stop(self, sigint_timeout_s: float = 5.0) -> dict[str, int | None]:
        """Zero command, ask a running bridge to damp, close the client, end every node (SIGINT,
        then SIGKILL). The damp request makes a clean shutdown the bridge's quiet "damp requested"
        rather than its target watchdog's error once the policy is stopped first."""
        if self.client is not None:
            try:
                self.client.send_cmd_vel(0.0, 0.0, 0.0)
                bridge = self.supervisor.processes.get("pd_bridge_node")
                if bridge is not None and bridge.alive() and self.client.bridge_state not in ("", "damping"):
                    # The stop that brought us here (a Ctrl-C's flag) must not interrupt it: bounded (2 s).
                    self.client.stop = None
                    self.client.call("damp", timeout_s=1.0)  # never raises; the bridge damps on exit anyway
            finally:
                self.client.close()
                self.client = None
        codes = self.supervisor.stop_all(sigint_timeout_s)
        if self._claim is not None:
            self._claim.release()
        if self._own_stop is not None:  # after the nodes ended: a second Ctrl-C meanwhile forces the exit
            self._own_stop.uninstall()
            self.stop_signals = self._own_stop = None
        return codes

    def __enter__(self) -> StackSession:
        try:
            self.start()
        except BaseException:
            self.stop()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def parse_params(items: list[str]) -> dict[str, dict[str, object]]:
    """['pd_bridge_node.imu_timeout_s=0.1'] -> {'pd_bridge_node': {'imu_timeout_s': 0.1}}.

    Values: true/false -> bool, then int, then float, else the text. ValueError for a bad item.
    """
    nodes = [node.executable for node in SESSION_NODES]
    params: dict[str, dict[str, object]] = {}
    for item in items:
        key, sep, text = item.partition("=")
        node, dot, name = key.partition(".")
        if not (sep and dot and name) or node not in nodes:
            raise ValueError(
                f"--param {item!r}: expected NODE.NAME=VALUE with NODE one of {', '.join(nodes)}"
            )
        value: object = text
        if text in ("true", "false"):
            value = text == "true"
        else:
            for kind in (int, float):
                try:
                    value = kind(text)
                    break
                except ValueError:
                    continue
        params.setdefault(node, {})[name] = value
    return params
