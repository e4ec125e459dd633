"""Only the bridge's node drives the actuator (solo12_pd_bridge.command_source): the rule, and
sim_node refusing joint_commands while a foreign publisher exists, over real DDS.

The Fast DDS of the ROS wheels has no DDS Security (docs/real_robot.md), so this is the graph
check, not authentication: the "bridge" here is a test node that calls itself pd_bridge."""

from __future__ import annotations

from types import SimpleNamespace

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from ros_harness import NodeProcess, ProbeNode
from solo12_description import constants as C
from solo12_pd_bridge.command_acceptance import CommandAcceptance, CommandBounds
from solo12_pd_bridge.command_source import CommandSource, resolve_node_name
from solo12_pd_bridge.joint_command_codec import JointCommand, encode
from trajectory_msgs.msg import JointTrajectory


def pub(name: str, namespace: str = "/", gid: tuple = (1, 2, 3)) -> SimpleNamespace:
    return SimpleNamespace(node_name=name, node_namespace=namespace, endpoint_gid=list(gid))


def test_only_one_publisher_of_the_expected_node_passes():
    source = CommandSource("/pd_bridge")
    assert source.check([pub("pd_bridge")]) == ""
    assert "discovery" in source.check([])
    both = [pub("pd_bridge"), pub("intruder")]
    assert "foreign publisher on joint_commands: /intruder" in source.check(both)
    assert "/robot/pd_bridge" in source.check([pub("pd_bridge", "/robot")])  # another namespace is foreign
    unknown = pub("_NODE_NAME_UNKNOWN_", "_NODE_NAMESPACE_UNKNOWN_")  # announced later
    assert "not yet known" in source.check([pub("pd_bridge"), unknown])
    assert "2 publishers" in source.check([pub("pd_bridge"), pub("pd_bridge")])  # a namesake beside it
    assert CommandSource("").check([pub("anyone"), pub("else")]) == ""  # check off


def test_a_sample_numbered_out_of_the_bridges_sequence_is_from_another_writer():
    # Every DDS writer numbers its samples from 1: the bridge's are far along when an intruder's
    # first sample arrives ahead of its endpoint (the graph still shows the bridge alone).
    source = CommandSource("/pd_bridge")
    bridge = [pub("pd_bridge", gid=(7, 7))]
    assert source.check(bridge, 4000) == "" and source.check(bridge, 4002) == ""  # gaps are fine
    refusal = source.check(bridge, 1)
    assert "sample 1 after 4002" in refusal and "another writer" in refusal
    assert source.check(bridge, 4002) != ""  # a repeat too
    assert source.check(bridge, 4003) == ""  # the bridge's next one still passes
    # The bridge restarted: a new endpoint GID, its count starts again at 1.
    restarted = [pub("pd_bridge", gid=(8, 8))]
    assert source.check(restarted, 1) == "" and source.check(restarted, 2) == ""
    assert source.check(restarted, None) == ""  # number unknown: the graph alone decides
    # A refusal by the graph does not move the count.
    assert "foreign" in source.check([*restarted, pub("intruder")], 50)
    assert source.check(restarted, 3) == ""


def test_relative_names_resolve_in_the_actuators_namespace():
    assert resolve_node_name("pd_bridge", "/") == "/pd_bridge"
    assert resolve_node_name("pd_bridge", "/robot") == "/robot/pd_bridge"
    assert resolve_node_name("/x/pd_bridge", "/robot") == "/x/pd_bridge"
    assert resolve_node_name("", "/robot") == ""


def test_a_source_refusal_is_counted_as_its_own_kind():
    acceptance = CommandAcceptance(CommandBounds.for_robot())
    assert acceptance.accept(encode(STAND), "foreign publisher on joint_commands: /x") is None
    values = acceptance.diagnostic_values()
    assert values["commands_rejected_source"] == "1" and values["commands_rejected_malformed"] == "0"
    assert acceptance.accept(encode(STAND)) is not None


STAND = JointCommand.position(C.NOMINAL_JOINT_POS, C.STANDUP_KP_NM_PER_RAD, C.STANDUP_KD_NM_S_PER_RAD)


@pytest.mark.ros
def test_sim_node_refuses_joint_commands_while_a_foreign_publisher_exists(domain_id):
    bridge = ProbeNode(domain_id, name="pd_bridge")  # stands in for pd_bridge_node
    # The intruder's node is built now: building a participant blocks this thread (and so the
    # bridge's timer) for 0.1-0.3 s, which later would be a silence the 0.25 s command
    # timeout latches on before any refusal. Only its publisher, created later, is foreign.
    intruder = None
    try:
        intruder = ProbeNode(domain_id, name="intruder")
        diagnostics: list[DiagnosticArray] = []
        bridge.node.create_subscription(DiagnosticArray, "diagnostics", diagnostics.append, 10)

        def diagnostic(key: str) -> str:
            for array in reversed(diagnostics):
                for kv in array.status[0].values:
                    if kv.key == key:
                        return kv.value
            return ""

        bridge_pub = bridge.node.create_publisher(JointTrajectory, "joint_commands", 1)
        foreign = {"pub": None}
        hold = encode(STAND)

        def tick() -> None:
            bridge_pub.publish(hold)
            if foreign["pub"] is not None:
                foreign["pub"].publish(hold)  # plausible, in bounds: only its sender is wrong

        bridge.node.create_timer(0.01, tick)
        with NodeProcess("solo12_sim", "sim_node", domain_id) as sim:  # default command_publisher
            assert bridge.spin_until(lambda: diagnostic("actuator") == "active", 30.0), sim.output()
            assert diagnostic("command_publisher") == "/pd_bridge"
            # At most the bridge's first commands, sent before its node was known: none foreign.
            assert "foreign" not in sim.output(), sim.output()

            foreign["pub"] = intruder.node.create_publisher(JointTrajectory, "joint_commands", 1)
            refused = "foreign publisher on joint_commands: /intruder"
            assert bridge.spin_until(lambda: refused in sim.output(), 10.0), sim.output()
            # The bridge's commands are refused too while the intruder exists: damping latches.
            latched = "joints damping (latched until sim/reset)"
            assert bridge.spin_until(lambda: latched in sim.output(), 5.0), sim.output()
            assert bridge.spin_until(lambda: diagnostic("actuator") == "damping", 5.0), sim.output()
            assert int(diagnostic("commands_rejected_source")) > 0
            # The latch names the last refusal before it: the intruder's, by name, or (when its
            # node's announcement came later than its endpoint, >0.25 s on a loaded machine) the
            # same publisher while its node was not yet known. Both are the source check.
            reason = diagnostic("damping_reason")
            assert "last rejected joint_commands: " in reason, reason
            assert "foreign publisher" in reason or "of a node not yet known" in reason, reason
    finally:
        if intruder is not None:
            intruder.close()
        bridge.close()
