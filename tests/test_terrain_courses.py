"""Evaluation courses: every shipped course loads and makes sense; bad YAML names the bad key."""

import numpy as np
import pytest
import yaml
from solo12_terrain_classifier.classes import CLASS_ID
from solo12_terrain_classifier.courses import COMMAND_LIMITS, COURSES_DIR, list_courses, load_course

TABLE_IV = ("planar", "planar_obstacles", "inclines_stairs", "trench_bridge", "all_but_inclines", "all")


def test_one_course_per_table_iv_row_and_the_demo_course():
    assert set(TABLE_IV) | {"flat"} <= set(list_courses())


@pytest.mark.parametrize("name", sorted(set(TABLE_IV) | {"flat"}))
def test_course_loads_with_walkable_start_and_goal_inside(name):
    course = load_course(name)
    field = course.field
    x, y, yaw = course.start_pose
    assert field.contains(x, y) and field.contains(*course.goal_xy)
    # Walkable start: level flat ground under a SOLO12 footprint (0.4 m x 0.3 m) around the start.
    fx, fy = np.meshgrid(x + np.linspace(-0.2, 0.2, 9), y + np.linspace(-0.15, 0.15, 7))
    assert np.ptp(field.height_at(fx, fy)) < 1e-6
    assert np.all(field.label_at(fx, fy) == CLASS_ID["flat"])
    assert course.goal_radius_m > 0 and course.goal_xy[0] > x
    assert course.reached_goal(np.array(course.goal_xy)) and not course.reached_goal(np.array([x, y]))
    for key, limit in COMMAND_LIMITS.items():
        assert abs(getattr(course.command, key)) <= limit
    # Paper protocol: 20 s per obstacle, 2 min for the continuous courses.
    expected_s = {"all": 120.0, "all_but_inclines": 120.0, "inclines_stairs": 40.0, "trench_bridge": 40.0}
    if name in expected_s:
        assert course.time_limit_s == expected_s[name]
    # Driving the reference command straight ahead reaches the goal within the time limit.
    assert (
        np.hypot(course.goal_xy[0] - x, course.goal_xy[1] - y) < course.command.vx_mps * course.time_limit_s
    )


def test_trench_is_022_m_wide_and_bridge_has_a_2_m_drop():
    course = load_course("trench_bridge")
    trench = next(s for s in course.segments if s.type == "trench")
    bridge = next(s for s in course.segments if s.type == "bridge")
    x_trench = 0.5 * (trench.x_start_m + trench.x_end_m)
    x_bridge = 0.5 * (bridge.x_start_m + bridge.x_end_m)
    field = course.field
    # Wall faces at half height (0.4 m) lie at y = +-0.11 m: 0.22 m apart.
    y = np.linspace(-0.3, 0.3, 6001)
    profile = field.height_at(x_trench, y)
    half = y[np.abs(profile - 0.4) < 2e-3]
    assert half.min() == pytest.approx(-0.11, abs=1e-3) and half.max() == pytest.approx(0.11, abs=1e-3)
    assert field.height_at(x_trench, 0.0) == 0.0 and field.height_at(x_trench, 0.5) == pytest.approx(0.8)
    assert field.label_at(x_trench, 0.0) == CLASS_ID["trench"]
    assert field.height_at(x_bridge, 0.0) == 0.0 and field.height_at(x_bridge, 0.5) == pytest.approx(-2.0)
    assert field.label_at(x_bridge, 0.0) == CLASS_ID["bridge"]


def test_inclines_stairs_climbs_and_comes_back_down():
    course = load_course("inclines_stairs")
    stairs_up = next(s for s in course.segments if s.type == "stairs" and s.params["step_height_m"] > 0)
    # 1.5 m of 0.3 m treads = 5 steps of 0.05 m: the landing after them is 0.25 m up.
    assert course.field.height_at(stairs_up.x_end_m + 0.5, 0.0) == pytest.approx(0.25)
    assert course.field.height_at(course.goal_xy[0], 0.0) == pytest.approx(0.0)


def write_course(tmp_path, **changes):
    data = yaml.safe_load((COURSES_DIR / "planar_obstacles.yaml").read_text())
    for dotted, value in changes.items():
        target = data
        *parents, last = dotted.split("__")
        for parent in parents:
            target = target[int(parent)] if isinstance(target, list) else target[parent]
        if value is KeyError:
            del target[last]
        else:
            target[last] = value
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize(
    "changes, key",
    [
        ({"colour": "red"}, "colour"),
        ({"goal__radius": 1.0}, "goal.radius"),
        ({"segments__1__max_heigth_m": 0.05}, "segments[1].max_heigth_m"),
        ({"width_m": "wide"}, "width_m"),
        ({"time_limit_s": True}, "time_limit_s"),
        ({"seed": 1.5}, "seed"),
        ({"start_pose__yaw_rad": KeyError}, "start_pose.yaw_rad"),
        ({"segments__1__max_height_m": KeyError}, "segments[1].max_height_m"),
        ({"segments__0__type": "lava"}, "segments[0].type"),
        ({"command__vx_mps": 1.5}, "command.vx_mps"),
        ({"segments__2__length_m": -1.0}, "segments[2].length_m"),
        ({"goal__x_m": 50.0}, "goal"),
        ({"start_pose__x_m": 4.0}, "start_pose"),  # on the obstacles, not level ground
    ],
)
def test_bad_course_yaml_names_the_key_and_the_file(tmp_path, changes, key):
    path = write_course(tmp_path, **changes)
    with pytest.raises(ValueError) as error:
        load_course(path)
    assert key in str(error.value) and str(path) in str(error.value)


def test_unknown_course_name_lists_the_available_ones():
    with pytest.raises(ValueError, match="planar_obstacles"):
        load_course("no_such_course")
