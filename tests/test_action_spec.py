"""The action contract: action -> clipped action and joint targets, and the clip bound's checks."""

import numpy as np
import pytest
from solo12_description import constants as C
from solo12_policy.action_spec import check_action_clip, targets_from_action


def test_targets_are_nominal_plus_scaled_clipped_action():
    action = np.array([0.0, 1.0, -1.0, 2.5, -2.5, 0.3] * 2)
    clipped, q_target = targets_from_action(action, 2.0)
    np.testing.assert_array_equal(clipped, [0.0, 1.0, -1.0, 2.0, -2.0, 0.3] * 2)
    # FL: nominal (0.3, 0.9, -1.64) rad + 0.3 rad x (0, 1, -1).
    np.testing.assert_allclose(q_target[:3], [0.3, 1.2, -1.94])
    np.testing.assert_allclose(q_target, C.NOMINAL_JOINT_POS + 0.3 * clipped)
    assert clipped.dtype == q_target.dtype == np.float64


def test_batches_keep_their_shape():
    actions = np.random.default_rng(0).normal(0.0, 3.0, (5, 12)).astype(np.float32)
    clipped, q_target = targets_from_action(actions, 1.0)
    assert clipped.shape == q_target.shape == (5, 12)
    assert np.all(np.abs(clipped) <= 1.0)
    np.testing.assert_allclose(q_target, C.NOMINAL_JOINT_POS + C.ACTION_SCALE_RAD * clipped)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("inf"), float("nan"), None, True, "10"])
def test_a_clip_that_is_not_a_positive_finite_number_is_refused(bad):
    with pytest.raises(ValueError, match="action clip must be"):
        check_action_clip(bad)


def test_a_good_clip_comes_back_as_float():
    assert check_action_clip(10) == 10.0 and isinstance(check_action_clip(np.float32(0.5)), float)
