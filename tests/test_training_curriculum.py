"""Terrain curriculum (move up > half a tile, down < half the commanded distance) and commands."""

from types import SimpleNamespace

import numpy as np

from training.commands import CommandRanges, CommandSampler
from training.terrain_curriculum import TerrainCurriculum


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
    cur.update(ids, xy + walked, commands)
    # env 0 walked 4.5 m > 4 m: up; env 1 walked 1 m < 0.5 * 0.5 m/s * 20 s = 5 m: down;
    # env 2 walked 3 m, commanded 4 m -> half is 2 m: stays; env 3 past the top: a random row.
    assert cur.levels[:3].tolist() == [4, 2, 3]
    assert 0 <= cur.levels[3] < 10


def test_spawn_in_the_tile_centre_area_with_45_degree_headings_on_narrow_tiles():
    cur = TerrainCurriculum(fake_matrix_terrain(), 8, np.random.default_rng(1), episode_length_s=20.0)
    ids = np.arange(8)
    xy, yaw = cur.spawn(ids)
    centres = cur.terrain.matrix.tile_centers_xy[cur.levels, cur.cols]
    assert np.all(np.abs(xy - centres) <= 0.5)  # the 1 x 1 m spawn area
    narrow = cur.cols >= 2  # trench and bridge columns
    quantum = np.pi / 4
    np.testing.assert_allclose(np.round(yaw[narrow] / quantum) * quantum, yaw[narrow], atol=1e-12)
    assert np.array_equal(cur.quantise_heading(ids), narrow)


def test_commands_in_table_v_ranges_small_ones_zeroed_heading_quantised():
    ranges = CommandRanges()
    sampler = CommandSampler(2000, ranges, np.random.default_rng(2))
    ids = np.arange(2000)
    sampler.resample(ids, quantise_heading=ids % 2 == 0)
    c = sampler.commands
    assert (
        np.all(np.abs(c[:, 0]) <= 1.0) and np.all(np.abs(c[:, 1]) <= 0.8) and np.all(np.abs(c[:, 2]) <= 0.65)
    )
    planar = np.hypot(c[:, 0], c[:, 1])
    assert np.all((planar == 0.0) | (planar >= 0.2))
    assert np.any(planar == 0.0)
    even = sampler.heading_target_rad[::2]
    np.testing.assert_allclose(np.round(even / (np.pi / 4)) * (np.pi / 4), even, atol=1e-12)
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
