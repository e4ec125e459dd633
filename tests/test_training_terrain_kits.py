"""Per-env box kits: grouping into mocap bodies, the boxes where each tile has them in MuJoCo, and
each env's own placement through the rollout backend."""

import mujoco
import numpy as np
import pytest
from solo12_description import constants as C
from solo12_description import mujoco_model
from solo12_terrain_classifier.engines import mujoco_ray_heights
from solo12_terrain_classifier.solids import Box, surface_height
from solo12_terrain_classifier.terrain import generate_terrain_matrix

from training.backend import MujocoRolloutBackend, add_contact_sensors, disable_self_collisions
from training.terrain_curriculum import MatrixTerrain
from training.terrain_kits import PARK_Z_M, TerrainKits


@pytest.fixture(scope="module")
def matrix_terrain():
    return MatrixTerrain(seed=3)


def test_kits_ride_few_bodies_and_park_what_a_tile_does_not_use(matrix_terrain):
    kits = matrix_terrain.kits
    by_type = {}
    for body in kits.bodies:
        kind = body.name.removeprefix("kit_").rsplit("_", 1)[0]
        by_type[kind] = by_type.get(kind, 0) + len(body.geoms)
    # Boxes per tile: pyramid 8 nested squares, pit 8 rings x 4 sides, 16 liners, 16 half decks.
    assert by_type == {"stairs_up": 32, "stairs_down": 8, "trench": 16, "bridge": 16}
    # A pit ring's 4 sides move together (one body each ring); opposite corridors' liners do too.
    assert kits.num_bodies == 8 + 8 + 8 + 8
    types = matrix_terrain.matrix.tile_types
    flat_tile = kits.positions_for(np.array([4]), np.array([list(types[0]).index("smooth_slope")]))[0]
    assert np.all(flat_tile[:, 2] == PARK_Z_M)
    trench_tile = kits.positions_for(np.array([4]), np.array([list(types[0]).index("trench")]))[0]
    assert np.sum(trench_tile[:, 2] != PARK_Z_M) == 8


@pytest.mark.parametrize("type_name", ["stairs_up", "stairs_down", "trench", "bridge"])
def test_placed_kit_reproduces_the_tiles_boxes_in_mujoco(matrix_terrain, type_name):
    spec = mujoco_model.build_spec(floor=False, collision_model="primitives")
    matrix_terrain.attach_to_spec(spec)
    model = spec.compile()
    disable_self_collisions(model)
    data = mujoco.MjData(model)
    row, col = 7, list(matrix_terrain.matrix.tile_types[0]).index(type_name)
    data.mocap_pos[:] = matrix_terrain.kit_positions(np.array([row]), np.array([col]))[0]
    data.qpos[:3] = [-100.0, -100.0, -50.0]  # the robot out of the way of the rays
    mujoco.mj_forward(model, data)
    centre = matrix_terrain.matrix.tile_centers_xy[row, col]
    xy = centre + np.random.default_rng(0).uniform(-3.9, 3.9, (1500, 2))
    rays = mujoco_ray_heights(model, data, xy, 5.0)
    physics = matrix_terrain.matrix.physics_field
    expected = surface_height(
        physics.height_at(xy[:, 0], xy[:, 1]), xy[:, 0], xy[:, 1], matrix_terrain.matrix.tile_boxes[row][col]
    )
    # MuJoCo triangulates a cell where height_at is bilinear: at walls a few points differ.
    assert np.mean(np.abs(rays - expected) < 0.01) > 0.97


def test_each_env_has_its_own_kit_placement():
    # One-tile matrix whose only box is a 10 cm block: env 0 gets it under the robot, env 1 not.
    block = Box((0.0, 0.0, 0.1 - 0.5), (0.4, 0.4, 0.5))
    kits = TerrainKits(np.array([["stairs_down"]]), (((block,),),))
    spec = mujoco_model.build_spec(floor=True, collision_model="primitives")
    kits.add_to_spec(spec)
    add_contact_sensors(spec)
    model = spec.compile()
    disable_self_collisions(model)
    backend = MujocoRolloutBackend([model], 2, decimation=2, nthread=1)
    qpos = np.zeros((2, 19))
    qpos[:, 2] = 0.1 + C.SPAWN_HEIGHT_M
    qpos[:, 3] = 1.0
    qpos[:, 7:] = C.NOMINAL_JOINT_POS
    backend.set_state(np.arange(2), qpos, np.zeros((2, 18)))
    backend.set_mocap_pos(np.array([0]), kits.positions_for(np.array([0]), np.array([0])))
    for _ in range(150):
        res = backend.step(np.tile(C.NOMINAL_JOINT_POS, (2, 1)))
    backend.close()
    # Both stand (the standing base settles ~0.16-0.18 m above its support); env 0 on the block.
    assert res.qpos[0, 2] - res.qpos[1, 2] == pytest.approx(0.1, abs=0.02)
    with pytest.raises(ValueError, match="mocap positions"):
        backend.set_mocap_pos(np.array([0, 1]), np.zeros((1, 1, 3)))


def test_discrete_obstacles_are_static_boxes_in_their_envs_models_only(matrix_terrain):
    assert matrix_terrain.model_families == ("kits", "discrete_obstacles")
    types = matrix_terrain.matrix.tile_types[0]
    families = matrix_terrain.families_of(np.arange(20))
    assert np.array_equal(families == 1, types == "discrete_obstacles")
    counts = []
    for family in matrix_terrain.model_families:
        spec = mujoco_model.build_spec(floor=False, collision_model="primitives")
        matrix_terrain.attach_to_spec(spec, family)
        counts.append(spec.compile().ngeom)
    obstacle_cols = np.flatnonzero(types == "discrete_obstacles")
    boxes = sum(len(row[c]) for row in matrix_terrain.matrix.tile_boxes for c in obstacle_cols)
    assert counts[1] - counts[0] == boxes > 100


def test_a_type_whose_tiles_differ_in_boxes_is_refused():
    matrix = generate_terrain_matrix(rows=2, cols=20, seed=0)
    boxes = [list(row) for row in matrix.tile_boxes]
    col = list(matrix.tile_types[0]).index("stairs_down")
    boxes[1][col] = boxes[1][col][:-1]
    with pytest.raises(ValueError, match="stairs_down tiles differ"):
        TerrainKits(matrix.tile_types, tuple(tuple(r) for r in boxes))


def test_envs_on_models_of_another_layout_step_like_a_backend_of_their_own():
    # Model B has an extra static box far away: same size signature, another MjData layout.
    def model(extra_box: bool):
        spec = mujoco_model.build_spec(floor=True, collision_model="primitives")
        if extra_box:
            box = mujoco.mjtGeom.mjGEOM_BOX
            spec.worldbody.add_geom(type=box, size=[0.1, 0.1, 0.1], pos=[50.0, 0.0, 0.1])
        add_contact_sensors(spec)
        m = spec.compile()
        disable_self_collisions(m)
        return m

    a, b = model(False), model(True)
    mixed = MujocoRolloutBackend([a, b], 4, decimation=2, nthread=2)
    mixed.set_model_variant(np.array([1, 3]), np.array([1, 1]))
    alone = MujocoRolloutBackend([b], 2, decimation=2, nthread=1)
    rng = np.random.default_rng(0)
    for _ in range(20):
        targets = C.NOMINAL_JOINT_POS + rng.normal(0.0, 0.3, (4, 12))
        res_mixed = mixed.step(targets)
        res_alone = alone.step(targets[[1, 3]])
    np.testing.assert_allclose(res_mixed.qpos[[1, 3]], res_alone.qpos, atol=1e-9)
    mixed.close()
    alone.close()
