"""The QoS of every topic, defined once (solo12_node_kit.qos) and equal to docs/interfaces.md's table.

Both ways: every topic of the docs' table has its profile in TOPIC_QOS with the reliability,
durability and depth the QoS column says, and TOPIC_QOS names no topic the docs do not. And
no module of the stack builds a QoS profile of its own (the copies this replaced drifted: the
policy subscribed its sensors with rclpy's sensor-data profile, depth 5, where the docs say 1).
"""

from __future__ import annotations

import re

from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from ros_harness import REPO
from solo12_node_kit.qos import TOPIC_QOS, observer_qos, topic_qos

DOCS = REPO / "docs" / "interfaces.md"
SRC = REPO / "ros2_ws" / "src"
# A QoS built in place: a profile or one of rclpy's presets ...
OWN_PROFILE = re.compile(r"QoSProfile\(|qos_profile_\w+")
# ... or a bare depth as the last argument of a publisher or subscription (one level of calls inside).
CALL = re.compile(r"create_(?:publisher|subscription)\(((?:[^()]|\([^()]*\))*)\)")
BARE_DEPTH = re.compile(r",\s*\d+\s*,?\s*$")


def docs_topics() -> dict[str, str]:
    """topic -> its QoS column, from the first table of the docs' "Topics" section."""
    section = DOCS.read_text().split("## Topics", 1)[1].split("\n## ", 1)[0]
    rows = [line for line in section.splitlines() if line.startswith("| `")]
    topics = {}
    for row in rows:
        cells = [cell.strip() for cell in row.strip("|").split("|")]
        topics[cells[0].strip("`")] = cells[2]
    return topics


def described(profile) -> str:
    words = ["reliable" if profile.reliability == ReliabilityPolicy.RELIABLE else "best effort"]
    if profile.durability == DurabilityPolicy.TRANSIENT_LOCAL:
        words.append("transient local")
    return ", ".join([*words, f"depth {profile.depth}"])


def test_every_documented_topic_has_the_documented_qos_and_no_other_topic_is_listed():
    documented = docs_topics()
    assert len(documented) >= 13, documented  # the table was found
    assert {topic: described(topic_qos(topic)) for topic in documented} == documented
    assert set(TOPIC_QOS) == set(documented)


def test_an_observer_subscribes_deeper_with_the_same_policies():
    for topic in ("joint_targets", "sim/base_contact", "odom"):
        contract, observer = topic_qos(topic), observer_qos(topic, 50)
        assert observer.depth == 50
        assert (observer.reliability, observer.durability) == (contract.reliability, contract.durability)


def test_no_module_of_the_stack_builds_its_own_qos():
    offenders = []
    for path in sorted(SRC.glob("*/*/*.py")):
        if path == SRC / "solo12_node_kit" / "solo12_node_kit" / "qos.py":
            continue
        text = path.read_text()
        found = [m.group(0) for m in OWN_PROFILE.finditer(text)]
        found += [m.group(0) for m in CALL.finditer(text) if BARE_DEPTH.search(m.group(1))]
        offenders += [f"{path.relative_to(REPO)}: {' '.join(f.split())}" for f in found]
    assert not offenders, "QoS outside solo12_node_kit.qos:\n" + "\n".join(offenders)
