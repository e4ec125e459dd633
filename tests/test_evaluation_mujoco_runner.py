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
    return save_bundle(directory, layers, term_names=terms, metadata_extra={"task": "test"}, action_clip=10.0)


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
        a["result"]["outcome"] in ("success", "fell", "base_contact", "off_course", "stuck", "timeout")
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


# A flat start, then a 0.25 m riser at x = 1.5 m (a stairs segment of one 1 m tread): a wall
# higher than the standing base (~0.2 m).
WALL_COURSE = (
    "name: wall_ahead\ndescription: flat, then a 0.25 m riser\nwidth_m: 2.0\n"
    "start_pose: {x_m: 1.0, y_m: 0.0, yaw_rad: 0.0}\ngoal: {x_m: 2.5, y_m: 0.0, radius_m: 0.3}\n"
    "time_limit_s: 20.0\ncommand: {vx_mps: 0.3, vy_mps: 0.0, yaw_rate_radps: 0.0}\n"
    "segments:\n  - {type: flat, length_m: 1.5}\n"
    "  - {type: stairs, length_m: 1.5, step_height_m: 0.25, step_width_m: 1.0}\n"
)
BASE_HALF_LENGTH_M = 0.224  # the SOLO12 base is 0.45 m long (mesh and primitive box alike)


def test_base_contact_on_its_back_and_against_a_wall(still_bundle, tmp_path, monkeypatch):
    """Attempt 0 dropped on its back onto the ground, attempt 1 with its base against the riser."""
    from evaluation import mujoco_runner

    course_file = tmp_path / "wall.yaml"
    course_file.write_text(WALL_COURSE)
    course = load_course(course_file)
    original = mujoco_runner.start_states

    def placed(course, plans):
        qpos, qvel = original(course, plans)
        qpos[0, 3:7] = [0.0, 1.0, 0.0, 0.0]  # roll pi: legs (held at the nominal pose) up
        qpos[1, 0] = 1.5 - BASE_HALF_LENGTH_M + 0.01  # nose 1 cm into the riser
        qpos[1, 1] = 0.0
        qpos[1, 3:7] = [1.0, 0.0, 0.0, 0.0]
        return qpos, qvel

    monkeypatch.setattr(mujoco_runner, "start_states", placed)
    plans = plan_attempts(course, 2, seed=1)
    result = run_row_mujoco(load_bundle(still_bundle), course, plans, "wall_ahead", max_time_s=1.0)
    on_back, at_wall = (a.result for a in result.attempts)
    # On its back it tilts past the fall limit from the first sample: the fall comes first,
    # and the runner still reports the base landing on the ground (~0.2 s after the drop).
    assert on_back.outcome == "fell"
    assert on_back.base_contact_s is not None and 0.0 < on_back.base_contact_s < 0.5
    # Upright against the wall: nothing else happened, so base contact is the outcome.
    assert at_wall.outcome == "base_contact" and at_wall.base_contact_s == pytest.approx(0.0, abs=0.05)
    assert "base_contact=1" in result.line()


def test_table_iv_runs_a_user_course_file(still_bundle, tmp_path, capsys):
    course_file = tmp_path / "mine.yaml"
    course_file.write_text(
        "name: my_flat\ndescription: a user's course\nwidth_m: 2.0\n"
        "start_pose: {x_m: 1.0, y_m: 0.0, yaw_rad: 0.0}\ngoal: {x_m: 1.1, y_m: 0.0, radius_m: 0.5}\n"
        "time_limit_s: 20.0\ncommand: {vx_mps: 0.3, vy_mps: 0.0, yaw_rate_radps: 0.0}\n"
        "segments:\n  - {type: flat, length_m: 1.5}\n  - {type: incline, length_m: 1.0, slope: 0.1}\n"
    )
    out = tmp_path / "mine.json"
    argv = ["--policy", str(still_bundle), "--course", str(course_file), "--attempts", "2"]
    rc = table_iv.main(argv + ["--max-time-s", "1.5", "--json", str(out)])
    assert rc == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0].endswith(f"attempts=2 seed=7 course={course_file}")
    row_lines = [line for line in lines if line.startswith("row=")]
    # Only the user's course (no Table IV rows), named after the file's `name`; the still robot
    # stands inside the goal circle from the start (start jitter <= 0.1 m): success.
    assert len(row_lines) == 1 and row_lines[0].startswith("row=my_flat course=my_flat success=1.00 (2/2)")
    assert "base_contact=0" in row_lines[0]
    assert lines[-1] == (
        f"policy={still_bundle} sim=mujoco all_continuously_success=nan course=my_flat course_success=1.00"
    )
    saved = json.loads(out.read_text())
    assert saved["course"] == str(course_file) and [r["row"] for r in saved["rows"]] == ["my_flat"]


def test_table_iv_course_errors_are_one_line_naming_file_and_key(still_bundle, tmp_path, capsys):
    broken = tmp_path / "broken.yaml"
    broken.write_text("name: broken\ndescription: no goal\nwidth_m: 2.0\n")
    assert table_iv.main(["--policy", str(still_bundle), "--course", str(broken)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and str(broken) in err[0] and "missing key 'start_pose'" in err[0]
    not_yaml = tmp_path / "not_yaml.yaml"
    not_yaml.write_text("name: [unclosed\n")
    assert table_iv.main(["--policy", str(still_bundle), "--course", str(not_yaml)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(not_yaml) in err[0] and "not valid YAML" in err[0]
    assert table_iv.main(["--policy", str(still_bundle), "--course", str(tmp_path / "none.yaml")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_course_backend_is_the_training_collision_model_on_the_course_physics_ground():
    import mujoco
    from solo12_description.mujoco_model import FLOOR_GEOM, HFIELD_SOLREF

    from evaluation.mujoco_runner import ENV_DEFAULTS, TERRAIN_GEOM, build_course_backend

    assert ENV_DEFAULTS.collision_model == "primitives"
    for name, floor in (("planar", True), ("planar_obstacles", False), ("trench_bridge", False)):
        course = load_course(name)
        backend = build_course_backend(course, 1, nthread=1)
        try:
            model = backend.models[0]
        finally:
            backend.close()
        robot = model.geom_bodyid != 0
        assert not np.any(model.geom_type[robot] == mujoco.mjtGeom.mjGEOM_MESH)  # primitives
        names = [model.geom(g).name for g in np.flatnonzero(~robot)]
        assert (FLOOR_GEOM in names) == floor
        if not floor:
            boxes = [n for n in names if n.startswith(f"{TERRAIN_GEOM}_box_")]
            assert TERRAIN_GEOM in names and len(boxes) == len(course.boxes) > 0
            for geom in [TERRAIN_GEOM, *boxes]:
                assert model.geom(geom).priority[0] == 1
                np.testing.assert_allclose(model.geom(geom).solref, HFIELD_SOLREF)


def test_stand_s_runs_the_policy_at_a_zero_command_before_the_attempt_clock(random_bundle, monkeypatch):
    """--stand-s: the first stand_s / 10 ms policy steps get zero commands, then the row's own."""
    from evaluation import mujoco_runner

    commands = []
    real_policy_step = mujoco_runner.policy_step

    def recording_policy_step(bundle, res, cmd, last_actions, sampler):
        commands.append(np.array(cmd, dtype=np.float64))
        return real_policy_step(bundle, res, cmd, last_actions, sampler)

    monkeypatch.setattr(mujoco_runner, "policy_step", recording_policy_step)
    course = load_course("planar")
    plans = plan_attempts(course, 2, seed=3)
    mujoco_runner.run_row_mujoco(
        load_bundle(random_bundle), course, plans, "planar", nthread=1, max_time_s=0.05, stand_s=0.03
    )
    assert len(commands) == 3 + 5  # 3 standing steps, then the 5 steps of the attempt clock's 0.05 s
    for cmd in commands[:3]:
        np.testing.assert_array_equal(cmd, np.zeros((2, 3)))
    assert all(np.abs(cmd[:, 0]).min() > 0.1 for cmd in commands[3:])  # the course's forward command


@pytest.mark.parametrize(
    "extra", [["--stand-s", "-1"], ["--stand-s", "nan"], ["--stand-s", "1", "--sim", "pybullet-lockstep"]]
)
def test_table_iv_refuses_a_bad_stand_s(random_bundle, extra, capsys):
    rc = table_iv.main(["--policy", str(random_bundle), "--rows", "planar", *extra])
    assert rc == 2
    assert "--stand-s" in capsys.readouterr().err
