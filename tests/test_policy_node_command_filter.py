"""The policy's velocity command: Table V clipping, NaN rejection, 0.5 s silence -> zero."""

import numpy as np
import pytest
from solo12_policy.command_filter import CommandFilter, CommandLimits


def test_no_message_yet_means_zero_command():
    assert np.array_equal(CommandFilter().command(now_s=0.0), np.zeros(3))


def test_in_range_command_passes_unchanged():
    f = CommandFilter()
    update = f.update(0.4, -0.2, 0.3, now_s=10.0)
    assert update.accepted and update.clipped_axes == () and update.reason == ""
    assert np.allclose(f.command(10.1), [0.4, -0.2, 0.3])


def test_out_of_range_is_clipped_per_axis_to_table_v():
    f = CommandFilter()
    # Table V: vx +-1.0, vy +-0.8, yaw +-0.65. 3.0 -> 1.0, -2.0 -> -0.8, 0.5 stays.
    update = f.update(3.0, -2.0, 0.5, now_s=0.0)
    assert update.accepted
    assert update.clipped_axes == ("vx_mps", "vy_mps")
    assert "vx_mps=3.000->1.000" in update.reason and "vy_mps=-2.000->-0.800" in update.reason
    assert np.allclose(f.command(0.0), [1.0, -0.8, 0.5])


def test_non_finite_is_rejected_and_previous_command_kept():
    f = CommandFilter()
    f.update(0.3, 0.0, 0.0, now_s=0.0)
    update = f.update(float("nan"), 0.0, float("inf"), now_s=0.2)
    assert not update.accepted
    assert "vx_mps=nan" in update.reason and "yaw_rate_radps=inf" in update.reason
    assert np.allclose(f.command(0.3), [0.3, 0.0, 0.0])
    # The rejected message does not refresh the age: 0.5 s after the last good one -> zero.
    assert np.array_equal(f.command(0.51), np.zeros(3))


def test_silence_zeroes_the_command_after_timeout():
    f = CommandFilter(timeout_s=0.5)
    f.update(0.4, 0.0, 0.0, now_s=1.0)
    assert np.allclose(f.command(1.5), [0.4, 0, 0])  # exactly 0.5 s: still valid
    assert not f.is_timed_out(1.5)
    assert np.array_equal(f.command(1.5001), np.zeros(3))
    assert f.is_timed_out(1.5001)
    f.update(0.1, 0.0, 0.0, now_s=2.0)  # a new message revives it
    assert np.allclose(f.command(2.1), [0.1, 0, 0])


def test_custom_limits_and_bad_timeout():
    f = CommandFilter(CommandLimits(vx_max_mps=0.5, vy_max_mps=0.1, yaw_rate_max_radps=0.2))
    f.update(-0.9, 0.05, -1.0, now_s=0.0)
    assert np.allclose(f.command(0.0), [-0.5, 0.05, -0.2])
    with pytest.raises(ValueError):
        CommandFilter(timeout_s=0.0)
