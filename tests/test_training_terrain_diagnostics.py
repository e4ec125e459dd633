"""Per-type terrain diagnostics: corridor entered/passed, label rates, shares per finished episode."""

import numpy as np
import pytest

from training.terrain_diagnostics import ENTERED_DEPTH_M, EpisodeTracker, TypeTally, episode_values

R_IN, R_OUT = 1.28, 3.68


def test_tracker_entered_passed_label_hits_and_stumbles_then_reset():
    t = EpisodeTracker(3)
    own_ground = np.array([True, True, False])
    calm = np.zeros(3, dtype=bool)
    # Three steps: env 0 walks out of its corridor, env 1 just into the mouth, env 2 stays.
    for radius, label in (([1.0, 1.0, 0.1], [False, True, True]), ([2.5, 1.5, 0.1], [True, True, True])):
        t.observe(np.array(radius), own_ground, np.array(label), calm)
    t.observe(
        np.array([3.9, R_IN + ENTERED_DEPTH_M - 0.01, 0.1]),
        own_ground,
        np.array([True, False, True]),
        np.array([False, True, False]),
    )
    out = t.finish(np.arange(3))
    assert out["entered"].tolist() == [True, False, False]
    assert out["passed"].tolist() == [True, False, False]
    # Label hits count only on own ground: env 2 stood on other ground all along.
    assert out["own_ground_steps"].tolist() == [3, 3, 0]
    assert out["label_hits"].tolist() == [2, 2, 0]
    assert out["steps"].tolist() == [3, 3, 3] and out["stumble_steps"].tolist() == [0, 1, 0]
    t.reset(np.array([0]))
    assert t.finish(np.array([0]))["own_ground_steps"].tolist() == [0]
    assert t.finish(np.array([0]))["steps"].tolist() == [0]
    # Without a classifier (a blind policy) the radius and the stumbles are tracked.
    t.observe(np.array([2.0, 2.0, 2.0]), own_ground, None, np.array([True, False, False]))
    assert t.finish(np.array([0]))["own_ground_steps"].tolist() == [0]
    assert t.finish(np.array([0]))["stumble_steps"].tolist() == [1]


def test_tally_rows_and_episode_log_values():
    types = np.array(["trench", "trench", "stairs_up", "trench"])
    episode = {
        "entered": np.array([True, False, False, True]),
        "passed": np.array([True, False, False, False]),
        "own_ground_steps": np.array([100, 0, 50, 100]),
        "label_hits": np.array([90, 0, 5, 70]),
        "steps": np.array([200, 100, 100, 200]),
        "stumble_steps": np.array([0, 0, 4, 10]),
    }
    up = np.array([True, False, False, False])
    down = np.array([False, True, True, True])
    fell = np.array([False, False, True, True])
    tally = TypeTally()
    tally.add(types, episode, up, down, fell)
    rows = tally.rows()
    assert rows["trench"]["episodes"] == 3 and rows["trench"]["moved_up"] == 1
    assert rows["trench"]["entered"] == 2 and rows["trench"]["passed"] == 1
    assert rows["trench"]["label_rate"] == pytest.approx(160 / 200)
    assert "entered" not in rows["stairs_up"] and rows["stairs_up"]["label_rate"] == pytest.approx(0.1)
    assert rows["trench"]["stumble_rate"] == pytest.approx(10 / 500)
    assert rows["stairs_up"]["stumble_rate"] == pytest.approx(0.04)
    values = episode_values(types, episode, up, down, fell)
    np.testing.assert_array_equal(values["Terrain/trench/entered"], [1.0, 0.0, 1.0])
    np.testing.assert_array_equal(values["Terrain/stairs_up/fell"], [1.0])
    # Episodes that never stood on their own ground carry no label rate.
    np.testing.assert_allclose(values["Terrain/trench/label_rate"], [0.9, 0.7])
    np.testing.assert_allclose(values["Terrain/trench/stumble_rate"], [0.0, 0.0, 0.05])
    assert "Terrain/stairs_up/entered" not in values
