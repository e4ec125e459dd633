"""The process supervisor: ros2-run lookup, parameters on the command line, environment, shutdown."""

import signal

import pytest
from solo12_sim.sim_stack import SIM_WATCHDOG_S
from solo12_sim.stack_session import StackSession, parse_params
from solo12_sim.stack_supervisor import (
    DEFAULT_DOMAIN_ID,
    DEFAULT_DOMAIN_IDS,
    DomainClaim,
    NodeSpec,
    StackSupervisor,
    executable_path,
    node_command,
    ros_environment,
    stack_nodes,
)

pytestmark = pytest.mark.ros  # needs the colcon install (ament index) sourced


def test_stack_nodes_in_start_order_with_the_arguments_and_the_sim_watchdogs():
    specs = stack_nodes("/tmp/bundle", course="trench", gui=False)
    assert [s.executable for s in specs] == [
        "sim_node",
        "heightmap_node",
        "classifier_node",
        "policy_node",
        "pd_bridge_node",
    ]
    policy_watchdogs = dict.fromkeys(
        ("joint_state_timeout_s", "imu_timeout_s", "odom_timeout_s"), SIM_WATCHDOG_S
    )
    bridge_watchdogs = dict.fromkeys(
        ("joint_state_timeout_s", "imu_timeout_s", "target_timeout_s"), SIM_WATCHDOG_S
    )
    assert specs[3].params == {**policy_watchdogs, "policy": "/tmp/bundle"}
    # The sim and the height-map sampler must build the same course.
    sim_watchdog = {"command_timeout_s": SIM_WATCHDOG_S}
    assert specs[0].params == {**sim_watchdog, "course": "trench", "gui": False}
    assert specs[1].params == {"course": "trench"}
    # No arguments: the description's fixed parameters only (the simulation's watchdogs).
    assert {s.executable: s.params for s in stack_nodes()} == {
        "sim_node": sim_watchdog,
        "heightmap_node": {},
        "classifier_node": {},
        "policy_node": policy_watchdogs,
        "pd_bridge_node": bridge_watchdogs,
    }
    # A caller's own parameters come last: they override the description's.
    bridge = stack_nodes(node_params={"pd_bridge_node": {"imu_timeout_s": 0.1}})[4]
    assert bridge.params == {**bridge_watchdogs, "imu_timeout_s": 0.1}
    with pytest.raises(ValueError, match="unknown node"):
        stack_nodes(node_params={"sim": {}})


def test_node_command_is_the_ros2_run_executable_with_ros_args():
    cmd = node_command(NodeSpec("solo12_sim", "sim_node", {"gui": False, "course": "flat", "rate": 1.5}))
    assert cmd[0] == str(executable_path("solo12_sim", "sim_node"))
    assert cmd[0].endswith("lib/solo12_sim/sim_node")
    assert cmd[1:] == ["--ros-args", "-p", "gui:=false", "-p", "course:=flat", "-p", "rate:=1.5"]
    with pytest.raises(FileNotFoundError, match="not in the ament index"):
        executable_path("no_such_package", "x")
    with pytest.raises(FileNotFoundError, match="no executable"):
        executable_path("solo12_sim", "no_such_node")


def test_environment_domain_precedence():
    assert ros_environment(None, base={})["ROS_DOMAIN_ID"] == str(DEFAULT_DOMAIN_ID)
    assert ros_environment(None, base={"ROS_DOMAIN_ID": "7"})["ROS_DOMAIN_ID"] == "7"
    env = ros_environment(12, base={"ROS_DOMAIN_ID": "7"})
    assert env["ROS_DOMAIN_ID"] == "12"
    assert not 1 <= DEFAULT_DOMAIN_ID <= 100  # the tests' range (ros_harness)


def test_concurrent_sessions_claim_different_domains(tmp_path, monkeypatch):
    monkeypatch.delenv("ROS_DOMAIN_ID", raising=False)
    first, second = DomainClaim(), DomainClaim()
    try:
        assert first.domain_id != second.domain_id
        assert {first.domain_id, second.domain_id} <= set(DEFAULT_DOMAIN_IDS)
        session = StackSession(tmp_path, env={})  # no ROS_DOMAIN_ID anywhere: a free claimed one
        assert session.domain_id in DEFAULT_DOMAIN_IDS
        assert session.domain_id not in (first.domain_id, second.domain_id)
        session.stop()  # never started: releases the claim only
        assert StackSession(tmp_path, env={"ROS_DOMAIN_ID": "33"}).domain_id == 33
    finally:
        first.release()
        second.release()


@pytest.fixture(params=["sigint_default", "sigint_ignored"])
def inherited_sigint(request):
    """Run the test as from a terminal, and as from a script's `&` or nohup: SIGINT ignored in
    this process, so every child it starts inherits SIG_IGN unless the supervisor resets it."""
    if request.param == "sigint_default":
        yield request.param
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield request.param
    finally:
        signal.signal(signal.SIGINT, previous)


def test_nodes_end_on_sigint_and_a_failed_start_leaves_none(domain_id, tmp_path, inherited_sigint):
    # The SIGINT comes while the node still imports: ignored, it needed SIGKILL (rc -9).
    env = ros_environment(domain_id)
    supervisor = StackSupervisor([NodeSpec("solo12_terrain_classifier", "heightmap_node")], tmp_path, env)
    with supervisor:
        process = supervisor["heightmap_node"]
        assert process.alive() and supervisor.dead() == []
        assert process.log_path == tmp_path / "heightmap_node.log"
    assert process.returncode() is not None and process.returncode() != -9  # SIGINT sufficed
    # A spec that can't start: the ones already started are ended before the error propagates.
    broken = StackSupervisor(
        [NodeSpec("solo12_terrain_classifier", "heightmap_node"), NodeSpec("solo12_sim", "no_such_node")],
        tmp_path / "broken",
        env,
    )
    with pytest.raises(FileNotFoundError):
        broken.start()
    assert all(p.returncode() is not None for p in broken.processes.values())


def test_parse_params_types_and_errors():
    params = parse_params(
        ["sim_node.gui=true", "sim_node.seed=3", "pd_bridge_node.imu_timeout_s=0.1", "sim_node.course=x"]
    )
    assert params == {
        "sim_node": {"gui": True, "seed": 3, "course": "x"},
        "pd_bridge_node": {"imu_timeout_s": 0.1},
    }
    for bad in ("sim_node.gui", "gui=true", "sim.gui=true"):
        with pytest.raises(ValueError, match="expected NODE.NAME=VALUE"):
            parse_params([bad])


def _gone(pid: int) -> bool:
    """No such process, or a zombie waiting for its new parent to reap it."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] == "Z"
    except FileNotFoundError:
        return True


def test_a_killed_supervisor_takes_its_children_down(inherited_sigint):
    import subprocess
    import sys
    import textwrap
    import time

    # A supervisor process starts a child the way ManagedProcess does, then dies by SIGKILL
    # (no chance to clean up): the child must get its SIGINT from the kernel and end, also when
    # the supervisor was started with SIGINT ignored (the child then inherited SIG_IGN).
    supervisor = textwrap.dedent(
        """
        import subprocess, sys, time
        from solo12_sim.stack_supervisor import _interrupt_when_parent_dies
        child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"],
                                 start_new_session=True, preexec_fn=_interrupt_when_parent_dies)
        print(child.pid, flush=True)
        time.sleep(60)
        """
    )
    parent = subprocess.Popen([sys.executable, "-c", supervisor], stdout=subprocess.PIPE, text=True)
    try:
        child_pid = int(parent.stdout.readline())
        assert not _gone(child_pid)
        parent.kill()
        parent.wait()
        deadline = time.monotonic() + 10.0
        while not _gone(child_pid) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert _gone(child_pid), "the child outlived its killed supervisor"
    finally:
        if parent.poll() is None:
            parent.kill()
