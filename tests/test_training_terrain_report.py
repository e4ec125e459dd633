"""terrain_report reads a run's Terrain/ scalars, joins the legs of a resumed run, averages windows."""

import numpy as np
import pytest
from torch.utils.tensorboard import SummaryWriter

from training.terrain_report import read_runs, window_means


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
    # Windows of 5 from 0: 1, 1, 3, 3; windows of 15: mean(10 x 1, 5 x 3) then 3.
    assert window_means(scalars["trench"]["level"], 5, 0, 19) == [1.0, 1.0, 3.0, 3.0]
    np.testing.assert_allclose(window_means(scalars["trench"]["level"], 15, 0, 19), [25 / 15, 3.0])


def test_a_directory_without_events_is_refused(tmp_path):
    with pytest.raises(FileNotFoundError, match="no TensorBoard event file"):
        read_runs([tmp_path])
