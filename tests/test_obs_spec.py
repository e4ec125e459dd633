"""The observation spec: layout, scales, clips, noise vector, projected gravity (hand-computed)."""

import numpy as np
import pytest
from solo12_description import constants as C
from solo12_policy import obs_spec as S


def standing_state(batch: tuple[int, ...] = ()) -> S.RobotState:
    """The robot standing still, upright, at the nominal height above z = 0."""
    return S.RobotState(
        base_pos_m=np.broadcast_to([0.0, 0.0, C.NOMINAL_BASE_HEIGHT_M], batch + (3,)).copy(),
        base_quat_xyzw=np.broadcast_to([0.0, 0.0, 0.0, 1.0], batch + (4,)).copy(),
        base_lin_vel_body_mps=np.zeros(batch + (3,)),
        base_ang_vel_body_radps=np.zeros(batch + (3,)),
        joint_pos_rad=np.broadcast_to(C.NOMINAL_JOINT_POS, batch + (12,)).copy(),
        joint_vel_radps=np.zeros(batch + (12,)),
    )


def build(state, command=(0.0, 0.0, 0.0), action=None, heights=None, terms=S.FULL_OBS_TERMS):
    batch = np.shape(state.base_pos_m)[:-1]
    command = np.broadcast_to(command, batch + (3,))
    action = np.zeros(batch + (12,)) if action is None else action
    if heights is None and "heights" in terms:
        heights = np.zeros(batch + (C.HEIGHT_MAP_SIZE,))
    return S.build_observation(state, command, action, heights, terms)


def test_layout_is_741_values_in_table_ii_order():
    assert S.obs_size() == 3 + 3 + 3 + 3 + 12 + 12 + 12 + 33 * 21 == 741
    assert S.FULL_OBS_TERMS == (
        "base_lin_vel",
        "base_ang_vel",
        "projected_gravity",
        "commands",
        "joint_pos",
        "joint_vel",
        "actions",
        "heights",
    )
    slices = S.term_slices()
    assert slices["commands"] == slice(9, 12)
    assert slices["actions"] == slice(36, 48)
    assert slices["heights"] == slice(48, 741)
    assert build(standing_state()).shape == (741,)
    assert build(standing_state()).dtype == np.float32


def test_baseline_layout_is_the_48_proprioceptive_values():
    assert S.obs_size(S.BASELINE_OBS_TERMS) == 48
    state = standing_state()
    state.base_lin_vel_body_mps = np.array([0.3, -0.1, 0.05])
    baseline = S.build_observation(state, np.zeros(3), np.zeros(12), None, S.BASELINE_OBS_TERMS)
    np.testing.assert_array_equal(baseline, build(state)[:48])


def test_projected_gravity_known_orientations():
    # Upright: gravity straight down the base z axis.
    np.testing.assert_allclose(S.projected_gravity(np.array([0.0, 0.0, 0.0, 1.0])), [0, 0, -1], atol=1e-12)
    # Yaw does not change it; a non-unit quaternion is normalised.
    yaw = np.array([0.0, 0.0, np.sin(0.6), np.cos(0.6)])
    np.testing.assert_allclose(S.projected_gravity(3.0 * yaw), [0, 0, -1], atol=1e-12)
    # 90 deg roll about x: the base y axis points up, so gravity is along -y in the base.
    s = np.sqrt(0.5)
    np.testing.assert_allclose(S.projected_gravity(np.array([s, 0.0, 0.0, s])), [0, -1, 0], atol=1e-12)
    # 30 deg pitch about y (nose down): g = (sin 30, 0, -cos 30) = (0.5, 0, -0.8660254).
    half = np.radians(30.0) / 2
    g = S.projected_gravity(np.array([0.0, np.sin(half), 0.0, np.cos(half)]))
    np.testing.assert_allclose(g, [0.5, 0.0, -0.8660254037844386], atol=1e-12)
    # Batched: (2, 4) -> (2, 3).
    both = S.projected_gravity(np.array([[0.0, 0.0, 0.0, 1.0], [s, 0.0, 0.0, s]]))
    np.testing.assert_allclose(both, [[0, 0, -1], [0, -1, 0]], atol=1e-12)


def test_projected_gravity_rejects_bad_quaternions():
    with pytest.raises(ValueError, match="zero length"):
        S.projected_gravity(np.zeros(4))
    with pytest.raises(ValueError, match="expected \\(..., 4\\)"):
        S.projected_gravity(np.zeros(3))


def test_each_term_is_scaled_by_the_spec():
    state = standing_state()
    state.base_pos_m = np.array([1.0, 2.0, C.NOMINAL_BASE_HEIGHT_M + 0.1])
    state.base_lin_vel_body_mps = np.array([0.5, -0.25, 0.1])
    state.base_ang_vel_body_radps = np.array([1.0, 2.0, -4.0])
    state.joint_pos_rad = C.NOMINAL_JOINT_POS + 0.1
    state.joint_vel_radps = np.full(12, 10.0)
    action = np.linspace(-1.0, 1.0, 12)
    obs = build(state, command=(0.5, 0.3, 0.4), action=action)
    part = {name: obs[sl] for name, sl in S.term_slices().items()}
    np.testing.assert_allclose(part["base_lin_vel"], [1.0, -0.5, 0.2], rtol=1e-6)  # x 2.0
    np.testing.assert_allclose(part["base_ang_vel"], [0.25, 0.5, -1.0], rtol=1e-6)  # x 0.25
    np.testing.assert_allclose(part["projected_gravity"], [0.0, 0.0, -1.0], atol=1e-7)  # x 1.0
    np.testing.assert_allclose(part["commands"], [1.0, 0.6, 0.1], rtol=1e-6)  # x (2, 2, 0.25)
    np.testing.assert_allclose(part["joint_pos"], np.full(12, 0.1), rtol=1e-5)  # q - q_nominal
    np.testing.assert_allclose(part["joint_vel"], np.full(12, 0.5), rtol=1e-6)  # x 0.05
    np.testing.assert_allclose(part["actions"], action, rtol=1e-6)  # unscaled
    # Base 0.1 m above nominal over flat ground at z = 0: 5 * clip(0.1) = 0.5 everywhere.
    np.testing.assert_allclose(part["heights"], np.full(693, 0.5), rtol=1e-6)


def test_heights_are_clipped_to_a_quarter_metre():
    heights = np.zeros(C.HEIGHT_MAP_SIZE)
    pit, block, step = 0, 1, 2
    heights[pit] = -1.0  # 1 m pit: base_z - 0.215 - (-1) = +1 -> clip +0.25 -> +1.25
    heights[block] = 1.0  # 1 m block: 0 - 1 = -1 -> clip -0.25 -> -1.25
    heights[step] = 0.1  # 10 cm step, inside the clip: -0.1 * 5 = -0.5
    obs = build(standing_state(), heights=heights)[S.term_slices()["heights"]]
    np.testing.assert_allclose(obs[[pit, block, step]], [1.25, -1.25, -0.5], rtol=1e-6)
    assert np.all(obs[3:] == 0.0)


def test_whole_vector_is_clipped_to_100():
    state = standing_state()
    state.joint_vel_radps = np.full(12, 5000.0)  # x 0.05 = 250 -> 100
    state.base_lin_vel_body_mps = np.array([-80.0, 0.0, 0.0])  # x 2 = -160 -> -100
    obs = build(state)
    assert np.all(obs[S.term_slices()["joint_vel"]] == 100.0)
    assert obs[0] == -100.0


def test_noise_vector_matches_the_spec_term_by_term():
    # noise (physical units) x scale: legged_gym's noise_scale_vec.
    expected = {
        "base_lin_vel": [0.1 * 2.0] * 3,
        "base_ang_vel": [0.2 * 0.25] * 3,
        "projected_gravity": [0.05] * 3,
        "commands": [0.0] * 3,
        "joint_pos": [0.01] * 12,
        "joint_vel": [1.5 * 0.05] * 12,
        "actions": [0.0] * 12,
        "heights": [0.1 * 5.0] * 693,
    }
    noise = S.noise_vector()
    assert noise.shape == (741,)
    for name, sl in S.term_slices().items():
        np.testing.assert_allclose(noise[sl], expected[name], rtol=1e-12, err_msg=name)
        term = S.TERMS_BY_NAME[name]
        np.testing.assert_allclose(noise[sl], term.noise * term.scale_vector(), err_msg=name)
    np.testing.assert_allclose(S.noise_vector(noise_level=0.5), 0.5 * noise)
    assert S.noise_vector(S.BASELINE_OBS_TERMS).shape == (48,)
    with pytest.raises(ValueError, match="noise_level"):
        S.noise_vector(noise_level=-1.0)


def test_add_noise_stays_within_the_noise_vector():
    obs = np.repeat(build(standing_state())[None], 64, axis=0)
    noisy = S.add_noise(obs, np.random.default_rng(0))
    amplitude = S.noise_vector()
    assert np.all(np.abs(noisy - obs) <= amplitude + 1e-6)
    assert np.any(np.abs(noisy - obs) > 0.5 * amplitude)  # it does add noise
    sl = S.term_slices()
    np.testing.assert_array_equal(noisy[:, sl["commands"]], obs[:, sl["commands"]])
    np.testing.assert_array_equal(noisy[:, sl["actions"]], obs[:, sl["actions"]])


def test_batch_equals_one_robot_at_a_time():
    rng = np.random.default_rng(3)
    batch = standing_state((3,))
    batch.base_quat_xyzw = rng.normal(size=(3, 4))
    batch.joint_vel_radps = rng.normal(size=(3, 12))
    command, action = rng.normal(size=(3, 3)), rng.normal(size=(3, 12))
    heights = rng.normal(0.0, 0.2, (3, C.HEIGHT_MAP_SIZE))
    together = S.build_observation(batch, command, action, heights)
    for i in range(3):
        one = S.RobotState(**{name: value[i] for name, value in vars(batch).items()})
        np.testing.assert_array_equal(
            together[i], S.build_observation(one, command[i], action[i], heights[i])
        )


def test_bad_inputs_raise_clear_errors():
    state = standing_state()
    with pytest.raises(ValueError, match="command has shape \\(2,\\), expected \\(3,\\)"):
        S.build_observation(state, np.zeros(2), np.zeros(12), np.zeros(693))
    with pytest.raises(ValueError, match="terrain_heights_m has shape \\(600,\\), expected \\(693,\\)"):
        S.build_observation(state, np.zeros(3), np.zeros(12), np.zeros(600))
    with pytest.raises(ValueError, match="no terrain_heights_m"):
        S.build_observation(state, np.zeros(3), np.zeros(12), None)
    with pytest.raises(ValueError, match="unknown observation term.*foot_contacts"):
        S.obs_size(("base_lin_vel", "foot_contacts"))
    with pytest.raises(ValueError, match="not in the spec's order"):
        S.term_slices(("commands", "base_lin_vel"))
    with pytest.raises(ValueError, match="repeat"):
        S.obs_size(("actions", "actions"))
    state.joint_vel_radps = np.full(12, np.nan)
    with pytest.raises(ValueError, match="state.joint_vel_radps contains non-finite"):
        build(state)


@pytest.mark.parametrize("field", ["base_quat_xyzw", "base_lin_vel_body_mps", "joint_pos_rad"])
def test_non_finite_inputs_are_named(field):
    state = standing_state()
    getattr(state, field)[0] = np.inf
    with pytest.raises(ValueError, match=f"state.{field} contains non-finite"):
        build(state)


def test_non_finite_terrain_is_named_and_ignored_without_heights():
    heights = np.zeros(C.HEIGHT_MAP_SIZE)
    heights[10] = np.nan
    with pytest.raises(ValueError, match="terrain_heights_m contains non-finite"):
        build(standing_state(), heights=heights)
    # The baseline never reads the height map, so a broken one doesn't matter to it.
    obs = S.build_observation(standing_state(), np.zeros(3), np.zeros(12), heights, S.BASELINE_OBS_TERMS)
    assert obs.shape == (48,)
