"""Shared fixtures. ROS fixtures live in ros_harness.py."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from ros_harness import ProbeNode, unique_domain_id  # noqa: E402


@pytest.fixture
def domain_id():
    """A ROS_DOMAIN_ID held by this test alone."""
    with unique_domain_id() as value:
        yield value


@pytest.fixture
def probe(domain_id):
    """A node in the test process on the test's domain, closed afterwards."""
    node = ProbeNode(domain_id)
    yield node
    node.close()
