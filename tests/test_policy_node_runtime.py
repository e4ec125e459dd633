"""The policy node's ROS-free core: input checks, freshness, height-map fallback, targets."""

import numpy as np
import pytest
from solo12_description import constants as C
from solo12_policy import obs_spec
from solo12_policy.policy_runtime import JOINT_PHASE_TARGET_S, InputRejected, PolicyRuntime

CLIP = 10.0  # the training env's bound on the raw action (EnvConfig.clip_actions)


class RecordingPolicy:
    """Returns a fixed action and keeps the observations it was given."""

    def __init__(self, action: np.ndarray) -> None:
        self.action = np.asarray(action, dtype=np.float64)
        self.observations: list[np.ndarray] = []

    def act(self, obs: np.ndarray) -> np.ndarray:
        self.observations.append(np.array(obs))
        return self.action


IDENTITY_QUAT = (0.0, 0.0, 0.0, 1.0)


def feed(rt: PolicyRuntime, now_s: float, names=C.JOINT_NAMES, q=None, heights=True) -> None:
    q = C.NOMINAL_JOINT_POS if q is None else q
    rt.on_joint_state(names, q, np.zeros(12), stamp=("stamp", now_s), now_s=now_s)
    rt.on_imu(IDENTITY_QUAT, (0.0, 0.0, 0.0), now_s)
    rt.on_odom((1.0, 2.0, 0.25), (0.1, 0.0, 0.0), now_s)
    if heights:
        rt.on_height_map(np.full(C.HEIGHT_MAP_SIZE, 0.01), now_s)


def test_targets_are_nominal_plus_scaled_action_and_stamp_passes_through():
    action = np.linspace(-1.0, 1.0, 12)
    rt = PolicyRuntime(RecordingPolicy(action), obs_spec.FULL_OBS_TERMS, action_clip=CLIP)
    feed(rt, now_s=1.0)
    result = rt.step(1.005)
    assert result.reason == ""
    assert np.allclose(result.q_target_rad, C.NOMINAL_JOINT_POS + C.ACTION_SCALE_RAD * action)
    assert result.joint_stamp == ("stamp", 1.0) and result.joint_received_s == 1.0
    assert not result.height_map_stale
    # The next observation carries this action as "actions".
    feed(rt, now_s=1.01)
    rt.step(1.012)
    obs = rt.policy.observations[-1]
    assert obs.shape == (741,)
    assert np.allclose(obs[obs_spec.term_slices()["actions"]], action)


def test_joint_states_are_mapped_by_name():
    rt = PolicyRuntime(RecordingPolicy(np.zeros(12)), obs_spec.BASELINE_OBS_TERMS, action_clip=CLIP)
    reversed_names = tuple(reversed(C.JOINT_NAMES))
    q = C.NOMINAL_JOINT_POS + 0.01 * np.arange(12)  # in constants order
    feed(rt, 0.0, names=reversed_names, q=q[::-1], heights=False)
    rt.step(0.001)
    joint_pos = rt.policy.observations[-1][obs_spec.term_slices(obs_spec.BASELINE_OBS_TERMS)["joint_pos"]]
    assert np.allclose(joint_pos, 0.01 * np.arange(12))  # back in constants order, minus nominal


@pytest.mark.parametrize(
    "names, position, match",
    [
        (C.JOINT_NAMES, [float("nan")] + [0.0] * 11, "non-finite value for \\['FL_HAA'\\]"),
        (("X",) + C.JOINT_NAMES[1:], [0.0] * 12, "unknown joint name"),
        (C.JOINT_NAMES + ("EXTRA",), [0.0] * 13, "expected 12 joint names, got 13"),
        (C.JOINT_NAMES, [0.0] * 11, "expected 12 values, got 11"),
    ],
)
def test_bad_joint_states_are_rejected_and_previous_kept(names, position, match):
    rt = PolicyRuntime(RecordingPolicy(np.zeros(12)), obs_spec.BASELINE_OBS_TERMS, action_clip=CLIP)
    feed(rt, 0.0, heights=False)
    with pytest.raises(InputRejected, match=match):
        rt.on_joint_state(names, position, [0.0] * len(position), stamp="bad", now_s=0.01)
    result = rt.step(0.02)
    assert result.q_target_rad is not None and result.joint_stamp == ("stamp", 0.0)


def test_stale_or_missing_inputs_publish_nothing():
    rt = PolicyRuntime(RecordingPolicy(np.zeros(12)), obs_spec.FULL_OBS_TERMS, action_clip=CLIP)
    assert "joint_states never received" in rt.step(0.0).reason
    feed(rt, 0.0)
    assert rt.step(0.05).q_target_rad is not None  # 50 ms: still fresh
    result = rt.step(0.051)
    assert result.q_target_rad is None
    assert "joint_states 51 ms old (> 50 ms)" in result.reason and "imu 51 ms old" in result.reason
    assert "odom" not in result.reason  # odom has 100 ms


def test_stale_height_map_falls_back_to_flat_ground_under_the_base():
    rt = PolicyRuntime(RecordingPolicy(np.zeros(12)), obs_spec.FULL_OBS_TERMS, action_clip=CLIP)
    feed(rt, 0.0)
    feed(rt, 0.15, heights=False)  # height map now 150 ms old
    result = rt.step(0.16)
    assert result.height_map_stale and result.height_map_age_s == pytest.approx(0.16)
    heights = rt.policy.observations[-1][obs_spec.term_slices()["heights"]]
    # h = base_z - 0.215 everywhere: the term base_z - 0.215 - h is 0.
    assert np.allclose(heights, 0.0)
    # A fresh map is used as is: 5 * clip(0.25 - 0.215 - 0.01) = 5 * 0.025 = 0.125.
    feed(rt, 0.2)
    rt.step(0.201)
    assert np.allclose(rt.policy.observations[-1][obs_spec.term_slices()["heights"]], 0.125)


def test_non_finite_policy_output_publishes_nothing_and_resets_last_action():
    rt = PolicyRuntime(RecordingPolicy(np.full(12, np.nan)), obs_spec.BASELINE_OBS_TERMS, action_clip=CLIP)
    feed(rt, 0.0, heights=False)
    rt.last_action = np.ones(12)
    result = rt.step(0.001)
    assert result.q_target_rad is None and "not 12 finite values" in result.reason
    assert np.array_equal(rt.last_action, np.zeros(12))


def test_bad_imu_odom_height_map_are_rejected():
    rt = PolicyRuntime(RecordingPolicy(np.zeros(12)), obs_spec.FULL_OBS_TERMS, action_clip=CLIP)
    with pytest.raises(InputRejected, match="not a unit quaternion"):
        rt.on_imu((0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0)
    with pytest.raises(InputRejected, match="imu.angular_velocity: non-finite"):
        rt.on_imu(IDENTITY_QUAT, (0.0, float("inf"), 0.0), 0.0)
    with pytest.raises(InputRejected, match="odom.twist.linear"):
        rt.on_odom((0.0, 0.0, 0.2), (float("nan"), 0.0, 0.0), 0.0)
    with pytest.raises(InputRejected, match="expected 693 heights, got 10"):
        rt.on_height_map(np.zeros(10), 0.0)


@pytest.mark.parametrize(
    "position, velocity, match",
    [
        ((1e9, 0.0, 0.25), (0.0, 0.0, 0.0), r"odom: position \(1e\+09, 0, 0.25\) m beyond"),
        ((0.0, -1500.0, 0.25), (0.0, 0.0, 0.0), "beyond"),
        ((0.0, 0.0, 1e3), (0.0, 0.0, 0.0), "beyond"),
        ((0.0, 0.0, 0.25), (4.0, 4.0, 0.0), "odom: speed 5.657 m/s beyond 5 m/s"),
    ],
)
def test_finite_but_unphysical_odom_is_rejected_and_ages_out(position, velocity, match):
    rt = PolicyRuntime(RecordingPolicy(np.zeros(12)), obs_spec.FULL_OBS_TERMS, action_clip=CLIP)
    feed(rt, 0.0)
    with pytest.raises(InputRejected, match=match):
        rt.on_odom(position, velocity, 0.05)
    # The rejected odom left the last good one in place, which goes stale as if odom had stopped.
    rt.on_joint_state(C.JOINT_NAMES, C.NOMINAL_JOINT_POS, np.zeros(12), stamp=None, now_s=0.1)
    rt.on_imu(IDENTITY_QUAT, (0.0, 0.0, 0.0), 0.1)
    result = rt.step(0.11)
    assert result.q_target_rad is None and "odom 110 ms old" in result.reason


def test_odom_at_the_edge_of_the_bounds_is_a_measurement():
    rt = PolicyRuntime(RecordingPolicy(np.zeros(12)), obs_spec.FULL_OBS_TERMS, action_clip=CLIP)
    rt.on_odom((999.0, -999.0, 0.25), (3.0, 0.0, -3.0), 0.0)  # a fast fall: 4.2 m/s
    rt.on_odom((0.0, 0.0, -0.5), (0.0, 0.0, 0.0), 0.0)  # in a trench


def test_unphysical_height_maps_are_rejected_and_the_flat_fallback_follows():
    rt = PolicyRuntime(RecordingPolicy(np.zeros(12)), obs_spec.FULL_OBS_TERMS, action_clip=CLIP)
    with pytest.raises(InputRejected, match=r"693 heights beyond \+-100 m \(first 1e\+09 m at index 0\)"):
        rt.on_height_map(np.full(C.HEIGHT_MAP_SIZE, 1e9), 0.0)  # no odom yet: the absolute bound
    feed(rt, 0.0)  # base at z = 0.25 m, terrain at 0.01 m
    spike = np.full(C.HEIGHT_MAP_SIZE, 0.01)
    spike[100] = 6.0  # 5.75 m above the base, inside a 1.6 m x 1.0 m map
    with pytest.raises(InputRejected, match=r"1 heights more than 5 m from the base height 0.25 m"):
        rt.on_height_map(spike, 0.05)
    cliff = np.full(C.HEIGHT_MAP_SIZE, 0.01)
    cliff[:300] = -2.0  # the 2 m drop beside a bridge is real terrain
    rt.on_height_map(cliff, 0.06)
    with pytest.raises(InputRejected):
        rt.on_height_map(np.full(C.HEIGHT_MAP_SIZE, 1e9), 0.1)
    feed(rt, 0.2, heights=False)  # the good map of t = 0.06 is 140 ms old now: flat-ground fallback
    assert rt.step(0.2).height_map_stale


def test_cmd_vel_goes_through_the_filter():
    rt = PolicyRuntime(RecordingPolicy(np.zeros(12)), obs_spec.BASELINE_OBS_TERMS, action_clip=CLIP)
    update = rt.on_cmd_vel(5.0, 0.0, 0.0, now_s=0.0)
    assert update.clipped_axes == ("vx_mps",)
    feed(rt, 0.0, heights=False)
    rt.step(0.01)
    commands = rt.policy.observations[-1][obs_spec.term_slices(obs_spec.BASELINE_OBS_TERMS)["commands"]]
    assert np.allclose(commands, [2.0 * 1.0, 0.0, 0.0])  # clipped to 1.0 m/s, obs scale 2


def test_with_a_real_bundle_of_random_weights(tmp_path):
    from solo12_policy.bundle import load_bundle, save_bundle

    rng = np.random.default_rng(0)
    sizes = [741, 32, 12]
    layers = [(rng.normal(0, 0.1, (a, b)), np.zeros(b)) for a, b in zip(sizes[:-1], sizes[1:], strict=True)]
    bundle = load_bundle(save_bundle(tmp_path / "b", layers, action_clip=CLIP))
    rt = PolicyRuntime(bundle, bundle.term_names, action_clip=bundle.action_clip)
    feed(rt, 0.0)
    result = rt.step(0.001)
    # The same state built by the spec directly (first step: previous action zero, command zero).
    state = obs_spec.RobotState(
        base_pos_m=np.array([1.0, 2.0, 0.25]),
        base_quat_xyzw=np.array(IDENTITY_QUAT),
        base_lin_vel_body_mps=np.array([0.1, 0.0, 0.0]),
        base_ang_vel_body_radps=np.zeros(3),
        joint_pos_rad=C.NOMINAL_JOINT_POS,
        joint_vel_radps=np.zeros(12),
    )
    obs = obs_spec.build_observation(state, np.zeros(3), np.zeros(12), np.full(693, 0.01), bundle.term_names)
    expected = C.NOMINAL_JOINT_POS + C.ACTION_SCALE_RAD * np.clip(bundle.act(obs), -CLIP, CLIP)
    assert np.allclose(result.q_target_rad, expected, atol=1e-6)
    assert result.inference_s >= 0.0


def test_phase_error_wraps_into_half_a_joint_period():
    rt = PolicyRuntime(RecordingPolicy(np.zeros(12)), obs_spec.BASELINE_OBS_TERMS, action_clip=CLIP)
    assert rt.phase_error_s(0.001) is None  # no period estimate yet
    for k in range(5):  # joint states every 2 ms
        rt.on_joint_state(C.JOINT_NAMES, C.NOMINAL_JOINT_POS, np.zeros(12), stamp=k, now_s=0.002 * k)
    assert rt.joint_period_s == pytest.approx(0.002)
    assert JOINT_PHASE_TARGET_S == pytest.approx(0.0005)
    # Target 0.5 ms after an arrival: age 0.8 ms -> 0.3 ms late; age 1.9 ms -> the next arrival is
    # 0.1 ms away, i.e. 0.6 ms early (-0.6 ms); age 5 ms (a message lost twice over) -> None.
    assert rt.phase_error_s(0.0008) == pytest.approx(0.0003)
    assert rt.phase_error_s(0.0019) == pytest.approx(-0.0006)
    assert rt.phase_error_s(0.005) is None


def test_a_joint_state_older_than_half_its_period_is_not_fresh():
    # The loop's input trigger asks this at each deadline: not fresh -> wait briefly for the next.
    rt = PolicyRuntime(RecordingPolicy(np.zeros(12)), obs_spec.BASELINE_OBS_TERMS, action_clip=CLIP)
    assert rt.joint_state_fresh(0.0)  # nothing received: nothing to wait for
    rt.on_joint_state(C.JOINT_NAMES, C.NOMINAL_JOINT_POS, np.zeros(12), stamp=0, now_s=0.0)
    assert rt.joint_state_fresh(0.004)  # no period known yet
    for k in range(1, 5):  # joint states every 5 ms (the sim's 200 Hz)
        rt.on_joint_state(C.JOINT_NAMES, C.NOMINAL_JOINT_POS, np.zeros(12), stamp=k, now_s=0.005 * k)
    assert rt.joint_state_fresh(0.020 + 0.0024)
    assert not rt.joint_state_fresh(0.020 + 0.0026)


def test_actions_are_clipped_as_in_training():
    action = np.full(12, 25.0)
    rt = PolicyRuntime(RecordingPolicy(action), obs_spec.BASELINE_OBS_TERMS, action_clip=CLIP)
    feed(rt, 0.0, heights=False)
    result = rt.step(0.001)
    # 25 -> 10: q* = nominal + 0.3 * 10; the next observation sees 10 as the previous action.
    assert np.allclose(result.q_target_rad, C.NOMINAL_JOINT_POS + 3.0)
    assert np.allclose(rt.last_action, 10.0)


def test_the_clip_is_required_and_checked():
    with pytest.raises(TypeError, match="action_clip"):
        PolicyRuntime(RecordingPolicy(np.zeros(12)), obs_spec.BASELINE_OBS_TERMS)  # no silent "unclipped"
    for bad in (0.0, -1.0, float("inf"), float("nan"), None):
        with pytest.raises(ValueError, match="action clip must be"):
            PolicyRuntime(RecordingPolicy(np.zeros(12)), obs_spec.BASELINE_OBS_TERMS, action_clip=bad)
