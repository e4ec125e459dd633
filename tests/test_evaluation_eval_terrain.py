"""make eval-terrain: envs restarted on chosen matrix tiles, per-type falls and curriculum verdicts."""

from pathlib import Path

import numpy as np
import pytest

from evaluation import eval_terrain
from training.terrain_curriculum import MatrixTerrain

ROUGH_BUNDLE = str(Path(__file__).resolve().parents[1] / "policies" / "solo12_rough")


def test_every_tile_of_the_first_row_once_and_counts_that_add_up():
    per_type = eval_terrain.evaluate(ROUGH_BUNDLE, max_row=0, reps=1, episode_s=1.0)
    assert sum(c["episodes"] for c in per_type.values()) == MatrixTerrain.COLS
    assert {"trench", "bridge", "stairs_up", "smooth_slope"} <= set(per_type)
    for kind, c in per_type.items():
        assert 0 <= c["falls"] <= c["episodes"], kind
        assert c["moved_up"] + c["moved_down"] <= c["episodes"], kind
        # 1 s episodes: nobody gets half a tile away from the spawn area.
        assert c["moved_up"] == 0, kind


def test_the_hardest_row_alone():
    per_type = eval_terrain.evaluate(ROUGH_BUNDLE, min_row=9, max_row=9, reps=1, episode_s=0.5)
    assert sum(c["episodes"] for c in per_type.values()) == MatrixTerrain.COLS


def test_restart_on_tiles_spawns_in_each_tiles_centre_area():
    import dataclasses

    from training.env import Solo12Env
    from training.tasks import get_task

    env = Solo12Env(dataclasses.replace(get_task("rough").env, num_envs=3, nthread=1))
    levels, cols = np.array([0, 4, 9]), np.array([3, 0, 19])
    env.restart_on_tiles(levels, cols)
    centres = env.terrain.matrix.tile_centers_xy[levels, cols]
    assert np.all(np.abs(env.last_step.qpos[:, :2] - centres) <= 0.5 + 1e-6)  # 1 x 1 m spawn area
    assert np.array_equal(env.curriculum.levels, levels) and np.array_equal(env.curriculum.cols, cols)
    with pytest.raises(ValueError, match="one tile per env"):
        env.restart_on_tiles(levels[:2], cols[:2])
    with pytest.raises(ValueError, match="outside"):
        env.restart_on_tiles(np.array([0, 4, 10]), cols)
    env.close()


@pytest.mark.parametrize(
    "kwargs", [{"max_row": 10}, {"max_row": -1}, {"reps": 0}, {"min_row": 3, "max_row": 2}, {"min_row": -1}]
)
def test_out_of_range_requests_are_refused(kwargs):
    with pytest.raises(ValueError):
        eval_terrain.evaluate(ROUGH_BUNDLE, **kwargs)


def test_a_share_of_stair_and_obstacle_envs_walks_forward_along_its_spawn_heading():
    import dataclasses

    from solo12_terrain_classifier.terrain import column_types

    from training.commands import CommandRanges
    from training.env import Solo12Env
    from training.kinematics import quat_wxyz_to_rpy
    from training.tasks import get_task

    types = np.array(column_types(MatrixTerrain.COLS))
    climb_cols = np.flatnonzero(np.isin(types, ["stairs_up", "stairs_down", "discrete_obstacles"]))
    slope_col = int(np.flatnonzero(types == "smooth_slope")[0])
    cols = np.append(np.repeat(climb_cols, 2), slope_col)
    levels = np.full(len(cols), 1)
    base = get_task("rough").env
    for probability in (1.0, 0.0):
        commands = dataclasses.replace(CommandRanges(), forward_on_climb_probability=probability)
        env = Solo12Env(dataclasses.replace(base, num_envs=len(cols), nthread=1, commands=commands))
        env.restart_on_tiles(levels, cols)
        c, sampler = env.commands.commands, env.commands
        climb = np.arange(len(cols)) < len(cols) - 1
        if probability == 1.0:
            assert np.all((c[climb, 0] >= 0.3) & (c[climb, 0] <= 0.8)) and np.all(c[climb, 1] == 0.0)
            assert np.all(sampler.heading_mode[climb])
            yaw = quat_wxyz_to_rpy(env.last_step.qpos[:, 3:7])[:, 2]  # one physics step after the spawn
            np.testing.assert_allclose(
                np.cos(sampler.heading_target_rad[climb]), np.cos(yaw[climb]), atol=2e-3
            )
        else:
            assert np.all(np.isnan(env.climb_heading_rad))
        assert np.isnan(env.climb_heading_rad[-1])  # a slope tile keeps Table V commands
        env.close()
