"""Terrain curriculum (move up > half a tile, down < half the commanded distance), its saved state,
spawns and commands (corridor commands on trench/bridge tiles)."""

from types import SimpleNamespace

import numpy as np
import pytest

from training.commands import CommandRanges, CommandSampler
from training.terrain_curriculum import TerrainCurriculum, env_counts_by_type


def fake_matrix_terrain(rows: int = 10, cols: int = 4) -> SimpleNamespace:
    types = np.array([["smooth_slope", "stairs_up", "trench", "bridge"]] * rows)
    cx = (np.arange(rows) + 0.5) * 8.0
    cy = (np.arange(cols) + 0.5) * 8.0
    centres = np.stack(np.meshgrid(cx, cy, indexing="ij"), axis=-1)
    matrix = SimpleNamespace(tile_size_m=8.0, tile_types=types, tile_centers_xy=centres)
    return SimpleNamespace(is_flat=False, rows=rows, cols=cols, matrix=matrix)


def test_move_up_down_and_random_row_past_the_top():
    cur = TerrainCurriculum(fake_matrix_terrain(), 4, np.random.default_rng(0), episode_length_s=20.0)
    cur.levels[:] = [3, 3, 3, 9]
    ids = np.arange(4)
    xy, _ = cur.spawn(ids)
    walked = np.array([[4.5, 0.0], [1.0, 0.0], [3.0, 0.0], [5.0, 0.0]])
    commands = np.array([[0.5, 0.0, 0.0], [0.5, 0.0, 0.0], [0.2, 0.0, 0.0], [0.5, 0.0, 0.0]])
    cur.update(ids, xy + walked, commands, elapsed_s=np.full(4, 20.0))
    # env 0 walked 4.5 m > 4 m: up; env 1 walked 1 m < 0.5 * 0.5 m/s * 20 s = 5 m: down;
    # env 2 walked 3 m, commanded 4 m -> half is 2 m: stays; env 3 past the top: a random row.
    assert cur.levels[:3].tolist() == [4, 2, 3]
    assert 0 <= cur.levels[3] < 10


def test_a_short_episode_is_judged_by_the_time_it_lasted():
    cur = TerrainCurriculum(fake_matrix_terrain(), 2, np.random.default_rng(0), episode_length_s=20.0)
    cur.levels[:] = [3, 3]
    xy, _ = cur.spawn(np.arange(2))
    commands = np.array([[0.5, 0.0, 0.0], [0.5, 0.0, 0.0]])
    # Both walked 1 m. Over 3 s, 0.5 m/s asks for 1.5 m (half: 0.75 m): stays. Over the full 20 s
    # (legged_gym's rule, whatever the episode lasted) it would have moved down.
    cur.update(np.arange(2), xy + [1.0, 0.0], commands, elapsed_s=np.array([3.0, 20.0]))
    assert cur.levels.tolist() == [3, 2]


def test_envs_start_on_rows_0_to_5():
    cur = TerrainCurriculum(fake_matrix_terrain(), 4000, np.random.default_rng(5), episode_length_s=20.0)
    assert cur.levels.min() == 0 and cur.levels.max() == 5


def test_state_dict_round_trip_and_refusals():
    a = TerrainCurriculum(fake_matrix_terrain(), 16, np.random.default_rng(1), episode_length_s=20.0)
    a.levels[:] = np.arange(16) % 10
    b = TerrainCurriculum(fake_matrix_terrain(), 16, np.random.default_rng(2), episode_length_s=20.0)
    b.load_state_dict(a.state_dict())
    assert b.levels.tolist() == a.levels.tolist() and b.cols.tolist() == a.cols.tolist()
    other = TerrainCurriculum(fake_matrix_terrain(), 8, np.random.default_rng(2), episode_length_s=20.0)
    with pytest.raises(ValueError, match="16 envs; this run has 8"):
        other.load_state_dict(a.state_dict())
    bad = a.state_dict()
    bad["levels"][0] = 12
    with pytest.raises(ValueError, match="outside the 10 x 4 matrix"):
        b.load_state_dict(bad)


def test_mean_level_by_type():
    cur = TerrainCurriculum(fake_matrix_terrain(), 8, np.random.default_rng(1), episode_length_s=20.0)
    cur.levels[:] = [0, 1, 2, 3, 4, 5, 6, 7]  # cols 0 1 2 3 0 1 2 3
    assert cur.mean_level_by_type() == {"smooth_slope": 2.0, "stairs_up": 3.0, "trench": 4.0, "bridge": 5.0}


def test_spawn_in_the_tile_centre_area_and_at_the_hub_facing_a_corridor_on_narrow_tiles():
    cur = TerrainCurriculum(fake_matrix_terrain(), 400, np.random.default_rng(1), episode_length_s=20.0)
    ids = np.arange(400)
    xy, yaw = cur.spawn(ids)
    centres = cur.terrain.matrix.tile_centers_xy[cur.levels, cur.cols]
    narrow = cur.cols >= 2  # trench and bridge columns
    assert np.array_equal(cur.on_narrow_tile(ids), narrow)
    offset = np.abs(xy - centres)
    assert np.all(offset <= 0.5) and offset[~narrow].max() > 0.4  # the 1 x 1 m spawn area
    assert np.all(offset[narrow] <= 0.05)  # the paper code's +-0.05 m, at the hub
    quantum = np.pi / 4
    np.testing.assert_allclose(np.round(yaw[narrow] / quantum) * quantum, yaw[narrow], atol=1e-12)


def test_commands_in_table_v_ranges_small_ones_zeroed_corridor_envs_walk_forward():
    ranges = CommandRanges()
    sampler = CommandSampler(2000, ranges, np.random.default_rng(2))
    ids = np.arange(2000)
    corridor = np.where(ids % 2 == 0, (ids % 8) * np.pi / 4, np.nan)
    sampler.resample(ids, corridor)
    c = sampler.commands
    assert (
        np.all(np.abs(c[:, 0]) <= 1.0) and np.all(np.abs(c[:, 1]) <= 0.8) and np.all(np.abs(c[:, 2]) <= 0.65)
    )
    planar = np.hypot(c[1::2, 0], c[1::2, 1])
    assert np.all((planar == 0.0) | (planar >= 0.2))
    assert np.any(planar == 0.0)
    # Even envs: forward along their corridor, in heading mode on its heading.
    assert np.all((c[::2, 0] >= 0.3) & (c[::2, 0] <= 0.8)) and np.all(c[::2, 1] == 0.0)
    assert np.all(sampler.heading_mode[::2])
    np.testing.assert_allclose(np.cos(sampler.heading_target_rad[::2]), np.cos(corridor[::2]), atol=1e-12)
    np.testing.assert_allclose(np.sin(sampler.heading_target_rad[::2]), np.sin(corridor[::2]), atol=1e-12)
    # Heading mode: yaw rate = clip(0.5 * heading error, +-0.65).
    sampler.heading_mode[:] = True
    sampler.heading_target_rad[:2] = [0.4, 3.0]
    sampler.update_heading_yaw_rate(np.zeros(2000))
    np.testing.assert_allclose(sampler.commands[:2, 2], [0.2, 0.65], atol=1e-12)


def test_turn_in_place_share_zeroes_the_planar_command_and_keeps_the_yaw_rate():
    n = 4000
    ranges = CommandRanges(turn_in_place_probability=1.0)
    sampler = CommandSampler(n, ranges, np.random.default_rng(3))
    sampler.resample(np.arange(n))
    assert np.all(sampler.commands[:, :2] == 0.0)
    assert np.mean(np.abs(sampler.commands[:, 2]) > 0.3) > 0.4  # yaw rates still drawn from Table V
    # The default share (0.1) on top of the small commands zeroed (~4 % of Table V draws).
    sampler = CommandSampler(n, CommandRanges(), np.random.default_rng(4))
    sampler.resample(np.arange(n))
    in_place = np.mean(np.all(sampler.commands[:, :2] == 0.0, axis=1))
    assert 0.11 < in_place < 0.20
    sampler = CommandSampler(n, CommandRanges(turn_in_place_probability=0.0), np.random.default_rng(4))
    sampler.resample(np.arange(n))
    assert np.mean(np.all(sampler.commands[:, :2] == 0.0, axis=1)) < 0.09


SHARES = {"smooth_slope": 0.1, "stairs_up": 0.6, "trench": 0.2, "bridge": 0.1}


def test_env_shares_set_how_many_envs_each_terrain_type_gets():
    terrain = fake_matrix_terrain()
    even = TerrainCurriculum(terrain, 20, np.random.default_rng(0), episode_length_s=20.0)
    assert even.cols.tolist() == (np.arange(20) % 4).tolist()  # the paper's round robin
    cur = TerrainCurriculum(terrain, 20, np.random.default_rng(0), 20.0, env_shares=SHARES)
    assert np.bincount(cur.cols, minlength=4).tolist() == [2, 12, 4, 2]
    # largest remainder: 7 envs at these shares are 0.7/4.2/1.4/0.7 -> 1/4/1/1
    assert env_counts_by_type(terrain.matrix.tile_types[0], 7, SHARES) == {
        "smooth_slope": 1,
        "stairs_up": 4,
        "trench": 1,
        "bridge": 1,
    }


@pytest.mark.parametrize(
    "shares, message",
    [
        ({"smooth_slope": 0.5, "stairs_up": 0.5, "trench": 0.0}, r"no share for type \['bridge'\]"),
        ({**SHARES, "lava": 0.0}, r"no column of type \['lava'\]"),
        ({**SHARES, "trench": 0.3}, "add up to 1"),
        ({**SHARES, "trench": -0.1, "stairs_up": 0.9}, ">= 0"),
    ],
)
def test_env_shares_that_do_not_fit_the_matrix_are_refused(shares, message):
    with pytest.raises(ValueError, match=message):
        TerrainCurriculum(fake_matrix_terrain(), 20, np.random.default_rng(0), 20.0, env_shares=shares)


def test_a_resume_with_other_shares_moves_envs_onto_rows_of_their_new_type():
    old = TerrainCurriculum(fake_matrix_terrain(), 40, np.random.default_rng(1), episode_length_s=20.0)
    old.levels[:] = np.array([1, 7, 4, 9])[old.cols]  # one row per type: smooth 1, stairs 7, ...
    cur = TerrainCurriculum(fake_matrix_terrain(), 40, np.random.default_rng(2), 20.0, env_shares=SHARES)
    cur.load_state_dict(old.state_dict())
    assert cur.rebalance() == 14  # 10 per type -> 4/24/8/4: 6 + 2 + 6 envs move to stairs_up
    assert np.bincount(cur.cols, minlength=4).tolist() == [4, 24, 8, 4]
    assert cur.levels.tolist() == np.array([1, 7, 4, 9])[cur.cols].tolist()  # rows of the new type
    assert cur.rebalance() == 0
    again = TerrainCurriculum(fake_matrix_terrain(), 40, np.random.default_rng(3), 20.0, env_shares=SHARES)
    state = cur.state_dict()
    again.load_state_dict(state)
    assert again.rebalance() == 0 and again.state_dict() == state  # same shares: an exact resume
