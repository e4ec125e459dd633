"""Yaw (and roll, pitch) from a quaternion: known rotations in both storage orders, and its users."""

import numpy as np
import pytest
from solo12_description.orientation import roll_pitch_yaw, yaw_from_quaternion


def axis_angle_wxyz(axis, angle_rad):
    axis = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    return np.concatenate([[np.cos(angle_rad / 2)], np.sin(angle_rad / 2) * axis])


def hamilton(a, b):
    """Product a * b of w x y z quaternions (rotation b first, then a)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ]
    )


def to_xyzw(q_wxyz):
    return np.roll(q_wxyz, -1, axis=-1)


Z = (0.0, 0.0, 1.0)


@pytest.mark.parametrize("yaw_deg", [0.0, 30.0, 90.0, -135.0, 179.0, 180.0])
def test_a_turn_about_z_is_its_yaw_in_both_orders(yaw_deg):
    q = axis_angle_wxyz(Z, np.radians(yaw_deg))
    expected = np.radians(yaw_deg)
    assert yaw_from_quaternion(q, "wxyz") == pytest.approx(expected, abs=1e-12)
    assert yaw_from_quaternion(to_xyzw(q), "xyzw") == pytest.approx(expected, abs=1e-12)


def test_roll_and_pitch_do_not_change_the_zyx_yaw():
    # ZYX Euler: R = Rz(yaw) Ry(pitch) Rx(roll), as the robot's IMU reports a tilted, turned base.
    roll, pitch, yaw = np.radians([10.0, -20.0, 30.0])
    q = hamilton(
        axis_angle_wxyz(Z, yaw), hamilton(axis_angle_wxyz((0, 1, 0), pitch), axis_angle_wxyz((1, 0, 0), roll))
    )
    assert yaw_from_quaternion(q, "wxyz") == pytest.approx(yaw, abs=1e-12)
    assert yaw_from_quaternion(to_xyzw(q), "xyzw") == pytest.approx(yaw, abs=1e-12)
    # A pure roll or pitch has no yaw.
    assert yaw_from_quaternion(axis_angle_wxyz((1, 0, 0), 0.7), "wxyz") == pytest.approx(0.0, abs=1e-12)
    assert yaw_from_quaternion(axis_angle_wxyz((0, 1, 0), -0.7), "wxyz") == pytest.approx(0.0, abs=1e-12)


def test_batches_and_quaternions_off_unit_length():
    yaws = np.linspace(-3.0, 3.0, 6)
    q = np.stack([axis_angle_wxyz(Z, a) for a in yaws]).reshape(2, 3, 4)
    np.testing.assert_allclose(yaw_from_quaternion(q, "wxyz"), yaws.reshape(2, 3), atol=1e-12)
    # An IMU quaternion drifted to length 0.9 or 1.1 gives the same yaw.
    np.testing.assert_allclose(yaw_from_quaternion(1.1 * to_xyzw(q), "xyzw"), yaws.reshape(2, 3), atol=1e-12)
    np.testing.assert_allclose(yaw_from_quaternion(0.9 * q, "wxyz"), yaws.reshape(2, 3), atol=1e-12)


def test_the_order_is_explicit_and_matters():
    q = axis_angle_wxyz(Z, np.pi / 2)
    # Read in the wrong order the same numbers are a 90-degree roll: no yaw at all.
    assert yaw_from_quaternion(q, "xyzw") == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(ValueError, match="quaternion order 'zyxw'"):
        yaw_from_quaternion(q, "zyxw")
    with pytest.raises(ValueError, match="expected \\(..., 4\\)"):
        yaw_from_quaternion(q[:3], "wxyz")


def test_training_and_the_sampler_use_it():
    from solo12_terrain_classifier.heightfield import HeightField
    from solo12_terrain_classifier.heightmap import HeightMapSampler

    from training.kinematics import quat_wxyz_to_rpy

    rng = np.random.default_rng(0)
    q = rng.normal(size=(50, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    np.testing.assert_array_equal(quat_wxyz_to_rpy(q)[:, 2], yaw_from_quaternion(q, "wxyz"))
    # The sampler turns its grid with that yaw, whichever order the caller holds.
    heights = rng.uniform(0.0, 0.3, (81, 81))
    sampler = HeightMapSampler(HeightField(heights, 0.05, (-2.0, -2.0), np.zeros((81, 81))))
    base = rng.uniform(-0.5, 0.5, (50, 2))
    by_yaw = sampler.sample(base, yaw_from_quaternion(q, "wxyz"))
    np.testing.assert_array_equal(sampler.sample_around(base, q, quat_order="wxyz"), by_yaw)
    np.testing.assert_array_equal(sampler.sample_around(base, to_xyzw(q), quat_order="xyzw"), by_yaw)


def test_roll_pitch_yaw_of_a_zyx_rotation_in_both_orders():
    roll, pitch, yaw = 0.3, -0.4, 2.5
    q = hamilton(
        axis_angle_wxyz([0, 0, 1], yaw),
        hamilton(axis_angle_wxyz([0, 1, 0], pitch), axis_angle_wxyz([1, 0, 0], roll)),
    )
    assert roll_pitch_yaw(q, "wxyz") == pytest.approx([roll, pitch, yaw])
    assert roll_pitch_yaw(to_xyzw(q), "xyzw") == pytest.approx([roll, pitch, yaw])
    batch = roll_pitch_yaw(np.stack([q, axis_angle_wxyz([1, 0, 0], -0.7)]), "wxyz")
    assert batch.shape == (2, 3) and batch[1] == pytest.approx([-0.7, 0.0, 0.0])
