"""The bar of `make sim` + `make teleop`: the drive check (solo12_sim.drive_check) on the test's domain.

`make sim`'s program (bringup --commands external, headless) and the teleop in a pseudo-terminal,
both from the colcon install: w held 10 s as a desktop's autorepeat sends it, then let go; w
again and the teleop frozen (the publisher goes quiet); q. Thresholds are the check's own:
more than 3 m, no fall, the zero within the cmd_vel timeout, the robot standing within
STOP_LIMIT_S, the teleop and the sim ending with exit code 0.
"""

from __future__ import annotations

import pytest
from solo12_sim import drive_check
from stack_harness import SHIPPED_POLICY

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def test_teleop_drives_the_sim_and_release_stops_it(domain_id, tmp_path):
    args = drive_check.parse_args(["--policy", str(SHIPPED_POLICY)])
    result = drive_check.run_check(args, domain_id, tmp_path)
    print(result.line())
    assert not result.error, result.error
    assert result.distance_m > drive_check.MIN_DISTANCE_M and result.falls == 0, result.line()
    assert result.release_zero_cmd_s <= result.cmd_vel_timeout_s, result.line()
    assert result.release_stop_s <= drive_check.STOP_LIMIT_S, result.line()
    assert result.quiet_stop_s <= drive_check.STOP_LIMIT_S, result.line()
    assert result.q_sent_zero and result.teleop_rc == 0, result.line()
    assert result.sim_rc == 0 and result.sim_summary.startswith("distance_m="), result.line()
    assert result.ok
    log = (tmp_path / "bringup.log").read_text()
    assert "cmd_vel messages received: 0" not in log and (tmp_path / "tracking.png").is_file()
