"""Reward terms on hand-computed states, scale tables, the adaptive switch, the penalty curriculum."""

import math

import numpy as np
import pytest
from solo12_description import constants as C
from solo12_terrain_classifier.classes import CLASS_ID, TRENCH
from solo12_terrain_classifier.classifier import make_classifier

from training import reward_terms as T
from training.rewards import DEFAULT_REWARDS_YAML, PenaltyCurriculum, RewardManager, load_scale_tables


def make_state(**kw) -> T.RewardState:
    """One env standing still at the nominal pose; keyword arguments replace fields (batch of 1)."""
    q0 = C.NOMINAL_JOINT_POS[None, :].copy()
    fields = dict(
        base_lin_vel_mps=np.zeros((1, 3)),
        base_ang_vel_radps=np.zeros((1, 3)),
        roll_rad=np.zeros(1),
        pitch_rad=np.zeros(1),
        base_height_m=np.full(1, C.NOMINAL_BASE_HEIGHT_M),
        commands=np.zeros((1, 3)),
        joint_pos_rad=q0.copy(),
        joint_vel_radps=np.zeros((1, 12)),
        torques_nm=np.zeros((1, 12)),
        q_target_rad=q0.copy(),
        last_q_target_rad=q0.copy(),
        last_last_q_target_rad=q0.copy(),
        foot_height_m=np.zeros((1, 4)),
        foot_vel_xy_world_mps=np.zeros((1, 4, 2)),
        foot_contact=np.zeros((1, 4), dtype=bool),
        thigh_contact=np.zeros((1, 4), dtype=bool),
        foot_stumble=np.zeros((1, 4), dtype=bool),
        terminated=np.zeros(1, dtype=bool),
        touchdown_air_time_s=np.zeros((1, 4)),
    )
    fields.update(kw)
    return T.RewardState(**fields)


def test_tracking_terms():
    # cmd vx 1, actual 0.5: error 0.25 (m/s)^2 / sigma 0.25 -> exp(-1); same for yaw 0.5 vs 0.
    s = make_state(commands=np.array([[1.0, 0.0, 0.5]]), base_lin_vel_mps=np.array([[0.5, 0.0, 0.0]]))
    assert T.reward_tracking_lin_vel(s)[0] == pytest.approx(math.exp(-1.0))
    assert T.reward_tracking_ang_vel(s)[0] == pytest.approx(math.exp(-1.0))
    # Perfect tracking gives 1.
    assert T.reward_tracking_lin_vel(make_state())[0] == pytest.approx(1.0)


def test_foot_terms():
    # Foot speeds 1 (0.6, 0.8) and 2 (0, 2) m/s, the others still.
    vel = np.zeros((1, 4, 2))
    vel[0, 0] = [0.6, 0.8]
    vel[0, 1] = [0.0, 2.0]
    heights = np.array([[0.08, 0.0, 0.08, 0.0]])
    contact = np.array([[True, True, False, False]])
    s = make_state(foot_vel_xy_world_mps=vel, foot_height_m=heights, foot_contact=contact)
    # clearance: foot 0 at target (0) * 1 + foot 1 (0.08^2 = 0.0064) * 2 = 0.0128
    assert T.cost_foot_clearance(s)[0] == pytest.approx(0.0128)
    assert T.cost_foot_clearance_tunnel_bridge(s)[0] == pytest.approx(0.0128)
    # slip: contact feet 0, 1 with speed^2 1 + 4 = 5
    assert T.cost_foot_slip(s)[0] == pytest.approx(5.0)


def test_attitude_and_velocity_terms():
    s = make_state(
        roll_rad=np.array([0.3]), pitch_rad=np.array([0.1]), base_lin_vel_mps=np.array([[0.5, 0.0, 0.5]])
    )
    assert T.cost_pitch(s)[0] == pytest.approx(0.01)
    assert T.cost_roll(s)[0] == pytest.approx(0.09)
    assert T.reward_roll_in_tunnel(s)[0] == pytest.approx(math.exp(-0.1))  # | |0.3| - 0.2 |
    assert T.reward_roll_in_tunnel(make_state(roll_rad=np.array([-0.2])))[0] == pytest.approx(1.0)
    # Paper code's exp(-|roll - 0.2|): 0.3 rad -> exp(-0.1); rolling far over pays ever less.
    assert T.reward_roll_on_bridge(s)[0] == pytest.approx(math.exp(-0.1))
    assert T.reward_roll_on_bridge(make_state(roll_rad=np.array([1.2])))[0] == pytest.approx(math.exp(-1.0))
    assert T.cost_vel_z(s)[0] == pytest.approx(0.25)
    assert T.reward_lin_vel_x_in_tunnel_bridge(s)[0] == pytest.approx(0.25)
    assert T.cost_base_height(make_state(base_height_m=np.array([0.195])))[0] == pytest.approx(0.0004)


def test_joint_and_action_terms():
    q = C.NOMINAL_JOINT_POS[None, :] + np.array([[0.1, 0.1] + [0.0] * 10])
    assert T.cost_joint_pose(make_state(joint_pos_rad=q))[0] == pytest.approx(0.02)
    q0 = C.NOMINAL_JOINT_POS[None, :]
    d = np.zeros((1, 12))
    d[0, 0] = 0.1
    s = make_state(q_target_rad=q0 + 3 * d, last_q_target_rad=q0 + d, last_last_q_target_rad=q0.copy())
    assert T.cost_smoothness_1(s)[0] == pytest.approx(0.04)  # (0.3 - 0.1)^2
    assert T.cost_smoothness_2(s)[0] == pytest.approx(0.01)  # (0.3 - 0.2 + 0)^2


def test_torque_and_power_terms():
    tau = np.zeros((1, 12))
    tau[0, :2] = [1.0, 2.0]
    assert T.cost_torques(make_state(torques_nm=tau))[0] == pytest.approx(5.0)
    tau_lim = np.zeros((1, 12))
    tau_lim[0, 0] = 1.9  # 1.9 - 0.85 * 1.9 = 0.285 above the soft limit
    assert T.cost_torque_limits(make_state(torques_nm=tau_lim))[0] == pytest.approx(math.exp(0.285) - 1.0)
    dq = np.zeros((1, 12))
    dq[0, 0] = 2.0
    tau_p = np.zeros((1, 12))
    tau_p[0, 0] = 1.0
    # tau_f = 0.0477 + 0.000135 * 2 = 0.04797; P = 0.04797 * 2 + (1 + 0.04797)^2 / 4.81
    expected = 0.04797 * 2.0 + 1.04797**2 / 4.81
    assert T.cost_power_loss(make_state(joint_vel_radps=dq, torques_nm=tau_p))[0] == pytest.approx(expected)


def test_contact_and_termination_terms():
    s = make_state(thigh_contact=np.array([[True, False, True, False]]), terminated=np.array([True]))
    assert T.cost_collision(s)[0] == 2.0
    assert T.cost_collision_tunnel(s)[0] == 2.0
    assert T.cost_termination(s)[0] == 1.0


def test_feet_air_time_capped_and_gated_by_command():
    air = np.array([[0.1, 0.4, 0.0, 0.0]])  # foot 0 swung 0.1 s, foot 1 0.4 s (capped at 0.25)
    moving = make_state(touchdown_air_time_s=air, commands=np.array([[0.5, 0.0, 0.0]]))
    assert T.reward_feet_air_time(moving)[0] == pytest.approx(0.35)
    standing = make_state(touchdown_air_time_s=air, commands=np.array([[0.05, 0.0, 0.3]]))
    assert T.reward_feet_air_time(standing)[0] == 0.0


def test_every_term_is_non_negative_on_random_states():
    rng = np.random.default_rng(0)
    n = 64
    s = T.RewardState(
        base_lin_vel_mps=rng.normal(size=(n, 3)),
        base_ang_vel_radps=rng.normal(size=(n, 3)),
        roll_rad=rng.normal(size=n),
        pitch_rad=rng.normal(size=n),
        base_height_m=rng.uniform(0, 0.3, n),
        commands=rng.normal(size=(n, 3)),
        joint_pos_rad=rng.normal(size=(n, 12)),
        joint_vel_radps=rng.normal(0, 10, (n, 12)),
        torques_nm=rng.uniform(-1.9, 1.9, (n, 12)),
        q_target_rad=rng.normal(size=(n, 12)),
        last_q_target_rad=rng.normal(size=(n, 12)),
        last_last_q_target_rad=rng.normal(size=(n, 12)),
        foot_height_m=rng.uniform(0, 0.2, (n, 4)),
        foot_vel_xy_world_mps=rng.normal(size=(n, 4, 2)),
        foot_contact=rng.random((n, 4)) < 0.5,
        thigh_contact=rng.random((n, 4)) < 0.5,
        foot_stumble=rng.random((n, 4)) < 0.5,
        terminated=rng.random(n) < 0.5,
        touchdown_air_time_s=rng.uniform(0, 0.5, (n, 4)),
    )
    for name, fn in T.REWARD_TERMS.items():
        value = fn(s)
        assert value.shape == (n,), name
        assert np.all(value >= 0.0), name


def test_penalty_curriculum_values():
    c = PenaltyCurriculum(start_iteration=500, ramp_iterations=4500)
    assert c.factor(0) == 0.0
    assert c.factor(500) == 0.0
    assert c.factor(2750) == pytest.approx((2250 / 4500) ** 1.5)  # 0.35355
    assert c.factor(2750) == pytest.approx(0.35355, abs=1e-5)
    assert c.factor(5000) == 1.0
    assert c.factor(9000) == 1.0


def test_every_term_has_a_scale_and_every_scale_a_term(tmp_path):
    tables = load_scale_tables()
    for table in tables.values():
        assert set(table) == set(T.REWARD_TERMS)
    bad = tmp_path / "rewards.yaml"
    text = DEFAULT_REWARDS_YAML.read_text()
    bad.write_text(text.replace("cost_foot_slip:", "cost_foot_slipp:"))
    with pytest.raises(KeyError, match="cost_foot_slipp"):
        load_scale_tables(bad)
    with pytest.raises(KeyError, match="cost_vel_zz"):
        load_scale_tables(overrides={"cost_vel_zz": -1.0})
    with pytest.raises(ValueError, match="cost_vel_z"):
        load_scale_tables(overrides={"cost_vel_z": 1.0})  # a cost with a positive scale


def _trench_map() -> np.ndarray:
    # Walls of 0.8 m at |y| >= 0.2 m, corridor floor at 0 in the middle.
    y = np.tile(C.HEIGHT_MAP_Y_M, len(C.HEIGHT_MAP_X_M))
    return np.where(np.abs(y) >= 0.2, 0.8, 0.0)[None, :]


def test_adaptive_switch_trench_vs_flat():
    maps = np.concatenate([_trench_map(), np.zeros((1, C.HEIGHT_MAP_SIZE))])
    class_ids = make_classifier("rule").classify(maps)
    assert class_ids.tolist() == [TRENCH, CLASS_ID["flat"]]
    tables = load_scale_tables()
    dt = 0.01
    manager = RewardManager(tables, dt, PenaltyCurriculum(0, 0), adaptive=True)
    s = make_state(foot_height_m=np.zeros((1, 4)), foot_vel_xy_world_mps=np.ones((1, 4, 2)))
    s2 = T.RewardState(**{k: np.concatenate([v, v]) for k, v in s.__dict__.items()})
    _, per_term = manager.compute(s2, class_ids)
    clearance = T.cost_foot_clearance(s)[0]
    # Trench env: foot_clearance off, the trench clearance at -5; flat env: default -25.
    assert per_term["cost_foot_clearance"][0] == 0.0
    assert per_term["cost_foot_clearance_tunnel_bridge"][0] == pytest.approx(-5.0 * clearance * dt)
    assert per_term["cost_foot_clearance"][1] == pytest.approx(-25.0 * clearance * dt)
    assert per_term["cost_foot_clearance_tunnel_bridge"][1] == 0.0
    # Without adaptive rewards both envs get the default table.
    plain = RewardManager(tables, dt, PenaltyCurriculum(0, 0), adaptive=False)
    _, per_term = plain.compute(s2, class_ids)
    assert per_term["cost_foot_clearance"][0] == pytest.approx(-25.0 * clearance * dt)


def test_class_overrides_change_only_the_named_classes():
    from training.tasks import get_task

    task = get_task("adaptive_clearance").env
    overrides = {cls: dict(diff) for cls, diff in task.class_reward_overrides}
    tables = load_scale_tables(class_overrides=overrides)
    plain = load_scale_tables()
    assert tables["rough"]["cost_foot_clearance"] == tables["stairs"]["cost_foot_clearance"] == -150.0
    for cls in ("flat", "slope", "trench", "bridge"):
        assert tables[cls] == plain[cls], cls
    # The file's own class diffs stay under an override of another term of the same class.
    both = load_scale_tables(class_overrides={"trench": {"cost_pitch": -1.0}})
    assert both["trench"]["cost_pitch"] == -1.0
    assert (
        both["trench"]["cost_foot_clearance_tunnel_bridge"]
        == plain["trench"]["cost_foot_clearance_tunnel_bridge"]
    )
    with pytest.raises(KeyError):
        load_scale_tables(class_overrides={"lava": {"cost_pitch": -1.0}})


def test_penalties_scaled_by_curriculum_rewards_not():
    tables = load_scale_tables()
    manager = RewardManager(tables, 0.01, PenaltyCurriculum(500, 4500), adaptive=False)
    s = make_state(commands=np.array([[1.0, 0.0, 0.0]]), base_lin_vel_mps=np.array([[0.5, 0.0, 0.5]]))
    flat = np.array([CLASS_ID["flat"]])
    manager.iteration = 0
    total0, per0 = manager.compute(s, flat)
    assert per0["cost_vel_z"][0] == 0.0
    assert per0["reward_tracking_lin_vel"][0] == pytest.approx(10.0 * math.exp(-1.0) * 0.01)
    manager.iteration = 2750
    _, per1 = manager.compute(s, flat)
    assert per1["cost_vel_z"][0] == pytest.approx(-2.0 * 0.25 * 0.01 * (0.5**1.5))
    assert total0 == pytest.approx(sum(v[0] for v in per0.values()))


def test_stumble_is_a_mostly_horizontal_foot_force_and_costs_per_foot():
    from training.backend import STUMBLE_FORCE_RATIO, stumbling

    forces = np.array(
        [
            [0.0, 0.0, -6.0],  # standing
            [7.5, 0.0, -6.0],  # slipping on ground at friction 1.25, the most training randomises
            [8.0, 3.0, -1.0],  # pushing into a face
            [1.5, 0.0, 0.0],  # grazing a face
            [0.0, 0.0, 0.0],  # in the air
        ]
    )
    assert stumbling(forces).tolist() == [False, False, True, False, False]
    assert 1.25 < STUMBLE_FORCE_RATIO
    s = make_state(foot_stumble=np.array([[True, False, True, False]]))
    assert T.cost_stumble(s)[0] == 2.0


def test_stumble_tasks_differ_from_their_task_by_the_stumble_cost_only():
    import dataclasses

    from training.tasks import STUMBLE_ON, get_task

    for name in ("adaptive", "heightmap", "baseline"):
        plain, stumble = get_task(name), get_task(name + "_stumble")
        assert stumble.name == name + "_stumble"
        assert stumble.env.reward_overrides == plain.env.reward_overrides + STUMBLE_ON
        assert dataclasses.replace(stumble.env, reward_overrides=plain.env.reward_overrides) == plain.env
        assert stumble.ppo == plain.ppo
        assert (
            load_scale_tables(overrides=dict(stumble.env.reward_overrides))["stairs"]["cost_stumble"] == -10.0
        )
