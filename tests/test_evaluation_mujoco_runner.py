"""The MuJoCo Table IV runner end to end on small bundles made with save_bundle (no training)."""

import json

import numpy as np
import pytest
from solo12_policy import obs_spec
from solo12_policy.bundle import load_bundle, save_bundle
from solo12_terrain_classifier.courses import load_course

from evaluation import table_iv
from evaluation.mujoco_runner import run_row_mujoco
from evaluation.protocol import plan_attempts

HIDDEN = 16


def _bundle(directory, terms, weight_scale, seed=0):
    """A shape-correct MLP obs -> 16 -> 12; weight_scale 0 gives action 0 (the nominal pose) always."""
    rng = np.random.default_rng(seed)
    n = obs_spec.obs_size(terms)
    layers = [
        (weight_scale * rng.normal(0.0, 1.0 / np.sqrt(n), (n, HIDDEN)), np.zeros(HIDDEN)),
        (weight_scale * rng.normal(0.0, 1.0 / np.sqrt(HIDDEN), (HIDDEN, 12)), np.zeros(12)),
    ]
    return save_bundle(directory, layers, term_names=terms, metadata_extra={"task": "test"})


@pytest.fixture(scope="module")
def random_bundle(tmp_path_factory):
    return _bundle(tmp_path_factory.mktemp("random") / "bundle", obs_spec.FULL_OBS_TERMS, 1.0)


@pytest.fixture(scope="module")
def still_bundle(tmp_path_factory):
    return _bundle(tmp_path_factory.mktemp("still") / "bundle", obs_spec.BASELINE_OBS_TERMS, 0.0)


def test_table_iv_runs_one_row_end_to_end_and_prints_it(random_bundle, tmp_path, capsys):
    out = tmp_path / "planar.json"
    argv = ["--policy", str(random_bundle), "--sim", "mujoco", "--attempts", "2", "--rows", "planar"]
    rc = table_iv.main(argv + ["--max-time-s", "8", "--seed", "5", "--json", str(out)])
    assert rc == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0].startswith(f"Table IV: policy={random_bundle} sim=mujoco attempts=2 seed=5")
    row_lines = [line for line in lines if line.startswith("row=")]
    assert len(row_lines) == 1 and row_lines[0].startswith("row=planar course=planar success=")
    assert lines[-1] == f"policy={random_bundle} sim=mujoco all_continuously_success=nan"
    saved = json.loads(out.read_text())
    assert saved["seed"] == 5
    assert len(saved["rows"][0]["attempts"]) == 2
    assert all(
        a["result"]["outcome"] in ("success", "fell", "stuck", "timeout")
        for a in saved["rows"][0]["attempts"]
    )


def test_a_policy_that_never_moves_is_stuck(still_bundle):
    course = load_course("planar")
    plans = plan_attempts(course, 2, seed=1)
    result = run_row_mujoco(load_bundle(still_bundle), course, plans, "planar", max_time_s=8.0)
    assert [a.outcome for a in result.attempts] == ["stuck", "stuck"]
    assert result.success_rate == 0.0
    for attempt in result.attempts:
        # Standing at the start, 6 m from the goal centre (start jitter <= 0.1 m each way).
        start_to_goal = np.hypot(course.goal_xy[0] - attempt.plan.start_pose[0], attempt.plan.start_pose[1])
        assert attempt.result.final_distance_to_goal_m == pytest.approx(start_to_goal, abs=0.05)


def test_standing_still_is_success_where_the_start_lies_in_the_goal(still_bundle, tmp_path):
    course_file = tmp_path / "at_goal.yaml"
    course_file.write_text(
        "name: at_goal\ndescription: start inside the goal circle\nwidth_m: 2.0\n"
        "start_pose: {x_m: 1.0, y_m: 0.0, yaw_rad: 0.0}\ngoal: {x_m: 1.2, y_m: 0.0, radius_m: 0.5}\n"
        "time_limit_s: 20.0\ncommand: {vx_mps: 0.0, vy_mps: 0.0, yaw_rate_radps: 0.0}\n"
        "segments:\n  - {type: flat, length_m: 3.0}\n"
    )
    course = load_course(course_file)
    plans = plan_attempts(course, 1, seed=1)
    result = run_row_mujoco(load_bundle(still_bundle), course, plans, "at_goal", max_time_s=2.0)
    assert result.attempts[0].outcome == "success"
    assert result.attempts[0].result.time_to_goal_s == 0.0


def test_make_tables_writes_the_table_with_missing_bundles_as_not_trained(still_bundle, tmp_path, capsys):
    from evaluation import make_tables

    out = tmp_path / "reports"
    rc = make_tables.main(
        [
            "--adaptive",
            str(still_bundle),
            "--baseline",
            str(tmp_path / "nope"),
            "--heightmap",
            str(tmp_path / "no"),
        ]
        + ["--sims", "mujoco", "--rows", "planar", "--attempts", "1", "--no-extras", "--out", str(out)]
    )
    assert rc == 0
    table = (out / "table_iv.md").read_text()
    planar = next(line for line in table.splitlines() if line.startswith("| Planar Terrain"))
    # baseline and +height map missing; the never-moving "ours" bundle is stuck: 0 of 1.
    assert planar.count("not trained") == 2 and "0% (0/1)" in planar
    readme = (out / "README.md").read_text()
    assert (
        "`python -m evaluation.make_tables --adaptive" in readme
        and "seed 7" in readme
        and "<!-- section:table_iv -->" in readme
    )
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last.startswith("sims=mujoco baseline=not_trained heightmap=not_trained adaptive=ok")


def test_level_courses_get_the_training_floor_plane_others_their_heightfield():
    from evaluation.mujoco_runner import is_level_at_zero

    assert is_level_at_zero(load_course("planar"))
    assert not is_level_at_zero(load_course("planar_obstacles"))
    assert not is_level_at_zero(load_course("trench_bridge"))
