"""Evaluation courses: every shipped course loads and makes sense; bad YAML names the bad key."""

import numpy as np
import pytest
import yaml
from solo12_terrain_classifier.classes import CLASS_ID
from solo12_terrain_classifier.courses import COMMAND_LIMITS, COURSES_DIR, list_courses, load_course
from solo12_terrain_classifier.solids import near_faces, surface_height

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


def _segment(course, kind, sign=None):
    return next(
        s
        for s in course.segments
        if s.type == kind and (sign is None or np.sign(s.params["step_height_m"]) == sign)
    )


def _physics(course, x, y):
    """max(physics_field, boxes) at points: the surface the engines load."""
    x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    return surface_height(course.physics_field.height_at(x, y), x, y, course.boxes)


def test_trench_has_032_m_of_floor_and_bridge_a_042_m_top_over_a_2_m_drop():
    course = load_course("trench_bridge")
    trench, bridge = _segment(course, "trench"), _segment(course, "bridge")
    x_trench = 0.5 * (trench.x_start_m + trench.x_end_m)
    x_bridge = 0.5 * (bridge.x_start_m + bridge.x_end_m)
    field = course.field
    # Sampling field: the paper's code's trench on its grid, 7 floor vertices (|y| <= 0.15 m),
    # wall vertices from 0.20 m; a one-cell ramp between them.
    assert field.height_at(x_trench, 0.15) == 0.0 and field.height_at(x_trench, 0.2) == pytest.approx(0.8)
    assert field.height_at(x_trench, 0.5) == pytest.approx(0.8)
    assert field.label_at(x_trench, 0.0) == CLASS_ID["trench"]
    assert field.height_at(x_bridge, 0.2) == 0.0 and field.height_at(x_bridge, 0.25) == pytest.approx(-2.0)
    assert field.label_at(x_bridge, 0.0) == CLASS_ID["bridge"]
    # Physics: vertical wall faces 0.32 m apart, deck faces 0.42 m apart, along the whole segment.
    for x in np.linspace(trench.x_start_m + 1e-3, trench.x_end_m - 1e-3, 7):
        for side in (-1.0, 1.0):
            assert _physics(course, x, side * 0.159) == pytest.approx(0.0, abs=1e-6)
            assert _physics(course, x, side * 0.161) == pytest.approx(0.8)
    # (the drop's far face is the field's last cell of the segment: a 2 m ramp 5 cm long)
    for x in np.linspace(bridge.x_start_m + 1e-3, bridge.x_end_m - field.cell_size_m - 1e-3, 7):
        for side in (-1.0, 1.0):
            assert _physics(course, x, side * 0.209) == pytest.approx(0.0, abs=1e-6)
            assert _physics(course, x, side * 0.211) == pytest.approx(-2.0)
    # The walls begin and end with the trench (vertical faces); beside the deck the drop's faces
    # are the field's cells at the ends of the segment (a 2 m ramp 5 cm long).
    assert _physics(course, trench.x_start_m - 1e-3, 0.5) == pytest.approx(0.0, abs=1e-6)
    assert _physics(course, trench.x_start_m + 1e-3, 0.5) == pytest.approx(0.8)
    assert _physics(course, trench.x_end_m + 1e-3, 0.5) == pytest.approx(0.0, abs=1e-6)
    cell = field.cell_size_m
    assert _physics(course, bridge.x_start_m - cell - 1e-3, 0.5) == pytest.approx(0.0, abs=1e-6)
    assert _physics(course, bridge.x_start_m + 1e-3, 0.5) == pytest.approx(-2.0)


@pytest.mark.parametrize("name", ["trench_bridge", "all", "all_but_inclines"])
def test_narrow_passages_are_the_same_in_every_table_iv_course(name):
    course = load_course(name)
    trench, bridge = _segment(course, "trench"), _segment(course, "bridge")
    assert trench.params["width_m"] == 0.32 and bridge.params["width_m"] == 0.42
    # Floor / deck between the faces, walls / drop beyond them, in the engines' ground.
    for segment, inside, outside in ((trench, 0.159, 0.161), (bridge, 0.209, 0.211)):
        x = 0.5 * (segment.x_start_m + segment.x_end_m)
        z = float(course.field.height_at(x, 0.0))
        beyond = z + (0.8 if segment.type == "trench" else -2.0)
        np.testing.assert_allclose(_physics(course, x, [-inside, inside]), z, atol=1e-6)
        np.testing.assert_allclose(_physics(course, x, [-outside, outside]), beyond, atol=1e-6)


@pytest.mark.parametrize("name", sorted(set(TABLE_IV) | {"flat"}))
def test_every_course_is_on_the_training_grid(name):
    assert load_course(name).field.cell_size_m == 0.05
    assert load_course(name).physics_field.cell_size_m == 0.05


@pytest.mark.parametrize("name", sorted(set(TABLE_IV) | {"flat"}))
def test_physics_ground_equals_the_sampling_field_away_from_vertical_faces(name):
    """solids.py's invariant: max(physics_field, boxes) == field at every vertex farther than one
    cell (Chebyshev) from a box's side face."""
    course = load_course(name)
    field, physics = course.field, course.physics_field
    assert physics.shape == field.shape and physics.origin_xy_m == field.origin_xy_m
    np.testing.assert_array_equal(physics.labels, field.labels)
    ix, iy = np.meshgrid(*(np.arange(n) for n in field.shape), indexing="ij")
    x, y = field.vertex_xy(ix, iy)
    far = ~near_faces(course.boxes, x, y, field.cell_size_m)
    surface = surface_height(physics.heights_m, x, y, course.boxes)
    np.testing.assert_allclose(surface[far], field.heights_m[far], atol=1e-6)
    assert far.mean() > 0.85  # most of every course is checked
    # Without boxes the physics field is the sampling field itself.
    if not course.boxes:
        np.testing.assert_array_equal(physics.heights_m, field.heights_m)


def test_stair_risers_stand_exactly_at_the_tread_boundaries():
    course = load_course("inclines_stairs")
    for sign in (1, -1):
        stairs = _segment(course, "stairs", sign)
        step, width = stairs.params["step_height_m"], stairs.params["step_width_m"]
        z0 = float(course.field.height_at(stairs.x_start_m - 0.2, 0.0))
        boundaries = stairs.x_start_m + width * np.arange(5)  # 5 treads of 0.3 m in 1.5 m
        for k, x in enumerate(boundaries):
            for y in (-1.9, 0.0, 1.3):
                assert _physics(course, x - 1e-3, y) == pytest.approx(z0 + k * step, abs=1e-6)
                assert _physics(course, x + 1e-3, y) == pytest.approx(z0 + (k + 1) * step, abs=1e-6)
        # Mid-tread the surface is level at the tread's height; past the flight, the landing.
        mid = boundaries + width / 2
        np.testing.assert_allclose(_physics(course, mid, 0.7), z0 + step * np.arange(1, 6), atol=1e-6)
        after = stairs.x_end_m + 1e-3
        assert _physics(course, after, 0.0) == pytest.approx(z0 + 5 * step, abs=1e-6)
        # One box per tread; the descending flight also has its landing box over the last cell
        # before it (where the physics field drops to the flight's base).
        in_flight = [
            b
            for b in course.boxes
            if stairs.x_start_m - 1e-9 <= b.center_m[0] - b.half_size_m[0] < stairs.x_end_m - 1e-9
        ]
        assert len(in_flight) == 5
        tread_edges = sorted(b.center_m[0] - b.half_size_m[0] for b in in_flight)
        np.testing.assert_allclose(tread_edges, boundaries, atol=1e-9)


def test_descending_stairs_leave_no_groove_at_their_first_riser():
    course = load_course("inclines_stairs")
    stairs = _segment(course, "stairs", -1)
    x = np.linspace(stairs.x_start_m - 0.1, stairs.x_start_m - 1e-4, 50)
    z0 = float(course.field.height_at(stairs.x_start_m - 0.2, 0.0))
    np.testing.assert_allclose(_physics(course, x, 0.3), z0, atol=1e-6)  # level up to the riser


def test_obstacles_are_boxes_at_the_sampled_heights():
    course = load_course("planar_obstacles")
    segment = _segment(course, "obstacles")
    assert len(course.boxes) > 10
    for box in course.boxes:
        x, (hx, _, _) = box.center_m[0], box.half_size_m
        assert segment.x_start_m - 1e-9 <= x - hx and x + hx <= segment.x_end_m + 1e-9
        assert 0.025 - 1e-9 <= box.top_m <= 0.05 + 1e-9  # 0.5-1 x max_height_m
    # The physics field under them is level: the boxes are the obstacles.
    assert course.physics_field.height_range_m == (0.0, 0.0)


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


CUSTOM = """\
name: custom
description: user course
width_m: 2.0
start_pose: {x_m: 0.5, y_m: 0.0, yaw_rad: 0.0}
goal: {x_m: 5.5, y_m: 0.0, radius_m: 0.3}
time_limit_s: 20.0
command: {vx_mps: 0.5, vy_mps: 0.0, yaw_rate_radps: 0.0}
segments:
"""


def test_a_passage_as_wide_as_the_strip_names_the_key(tmp_path):
    path = tmp_path / "wide.yaml"
    path.write_text(
        CUSTOM + "  - {type: flat, length_m: 1.0}\n  - {type: trench, length_m: 2.0, width_m: 2.0}\n"
        "  - {type: flat, length_m: 3.0}\n"
    )
    with pytest.raises(ValueError, match=r"segments\[1\]\.width_m") as error:
        load_course(path)
    assert str(path) in str(error.value)


def test_default_grid_is_the_training_grid_and_descending_stairs_beside_a_drop_get_no_ledge(tmp_path):
    path = tmp_path / "bridge_then_down.yaml"
    path.write_text(
        CUSTOM + "  - {type: flat, length_m: 1.0}\n  - {type: bridge, length_m: 2.0, width_m: 0.5}\n"
        "  - {type: stairs, length_m: 0.6, step_height_m: -0.05}\n  - {type: flat, length_m: 2.4}\n"
    )
    course = load_course(path)
    assert course.field.cell_size_m == 0.05
    # Off the deck the drop runs up to the flight's first vertex (x = 3 m; the field's last cell
    # climbs its face): no landing box at the start height over the drop ...
    assert _physics(course, 2.9, 0.6) == pytest.approx(-2.0)
    assert _physics(course, 2.96, 0.6) < -1.0
    # ... and the deck meets the first tread with a clean 5 cm riser at x = 3 m.
    assert _physics(course, 2.98, 0.0) == pytest.approx(0.0, abs=1e-6)
    assert _physics(course, 3.02, 0.6) == pytest.approx(-0.05, abs=1e-6)
    # The deck reaches back over the approach's last cell, where the field drops.
    np.testing.assert_allclose(_physics(course, np.linspace(0.9, 1.1, 21), 0.2), 0.0, atol=1e-6)
