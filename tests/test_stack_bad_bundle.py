"""The whole stack with an unusable policy bundle: policy_node exits 1 with a one-line reason.

Needs no trained policy: the bundles are written here (random weights, then damaged).
"""

import json

import numpy as np
import pytest
from solo12_policy.bundle import save_bundle
from solo12_sim.stack_session import StackError, StackSession

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def _bundle(tmp_path, damage: str):
    rng = np.random.default_rng(2)
    layers = [(rng.normal(0, 0.05, (741, 16)), np.zeros(16)), (rng.normal(0, 0.05, (16, 12)), np.zeros(12))]
    path = save_bundle(tmp_path / damage, layers, action_clip=10.0)
    if damage == "corrupt":
        weights = path / "policy.npz"
        weights.write_bytes(b"\0" * 64 + weights.read_bytes()[64:])
    elif damage == "mismatched_joint_order":
        meta = json.loads((path / "metadata.json").read_text())
        names = meta["action"]["joint_names"]
        names[0], names[3] = names[3], names[0]  # FL_HAA <-> FR_HAA
        (path / "metadata.json").write_text(json.dumps(meta))
    return path


@pytest.mark.parametrize(
    "damage, reason",
    [("corrupt", "sha256 mismatch"), ("mismatched_joint_order", "joint order ['FR_HAA', 'FL_HFE'")],
)
def test_stack_refuses_an_unusable_bundle(domain_id, tmp_path, damage, reason):
    session = StackSession(tmp_path / "logs", domain_id=domain_id, policy_dir=str(_bundle(tmp_path, damage)))
    try:
        with pytest.raises(StackError) as error:
            session.start(timeout_s=60.0)
        # StackError names the node, its exit code and the end of its log.
        assert "policy_node exited with code 1" in str(error.value)
        log_lines = session.supervisor["policy_node"].output().strip().splitlines()
        assert len(log_lines) == 1, log_lines
        assert "cannot run policy bundle" in log_lines[0] and reason in log_lines[0]
        assert "Traceback" not in log_lines[0]
    finally:
        codes = session.stop()
    # Every node ended on SIGINT: exit 0, or -2 for one still importing when SIGINT came (Python's
    # KeyboardInterrupt exit); -9 would mean it needed SIGKILL. None is left behind.
    assert all(p.returncode() is not None for p in session.supervisor.processes.values())
    others = {k: v for k, v in codes.items() if k != "policy_node"}
    assert sorted(others) == ["classifier_node", "heightmap_node", "pd_bridge_node", "sim_node"]
    assert all(code in (0, -2) for code in others.values()), others
