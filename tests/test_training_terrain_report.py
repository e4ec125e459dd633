"""terrain_report reads a run's Terrain/ scalars, joins the legs of a resumed run, averages windows."""

import numpy as np
import pytest
from torch.utils.tensorboard import SummaryWriter

from training.terrain_report import read_runs, window_means, windows


def write_leg(path, iterations, value_of):
    writer = SummaryWriter(log_dir=str(path))
    for it in iterations:
        writer.add_scalar("Terrain/trench/level", value_of(it), it)
        writer.add_scalar("Train/mean_reward", 1.0, it)  # not a terrain scalar: ignored
    writer.close()


def test_legs_join_in_iteration_order_and_windows_average(tmp_path):
    write_leg(tmp_path / "leg1", range(0, 10), lambda it: 1.0)
    write_leg(tmp_path / "leg2", range(10, 20), lambda it: 3.0)
    scalars = read_runs([tmp_path / "leg2", tmp_path / "leg1"])
    assert list(scalars) == ["trench"] and list(scalars["trench"]) == ["level"]
    steps, values = scalars["trench"]["level"]
    assert steps.tolist() == list(range(20))
    # Windows of 5: 1, 1, 3, 3; windows of 15 end at the last iteration: 0..4 (short), then
    # 5..19, mean(5 x 1, 10 x 3).
    assert window_means(scalars["trench"]["level"], 5, 0, 19) == [1.0, 1.0, 3.0, 3.0]
    np.testing.assert_allclose(window_means(scalars["trench"]["level"], 15, 0, 19), [1.0, 35 / 15])


def test_the_last_window_is_full():
    assert windows(50, 4450, 4604) == [(4450, 4455), (4455, 4505), (4505, 4555), (4555, 4605)]
    assert windows(5, 0, 19) == [(0, 5), (5, 10), (10, 15), (15, 20)]
    assert windows(100, 3, 3) == [(3, 4)]


def test_a_directory_without_events_is_refused(tmp_path):
    with pytest.raises(FileNotFoundError, match="no TensorBoard event file"):
        read_runs([tmp_path])
