"""The heightfield contact settings the terrain tasks train with (mujoco_model.use_heightfield_contacts).

With MuJoCo's defaults (no-slip pass, solref 0.02) the flat bundle, which walks on the plane, fell
in 7 of 10 episodes of eval-mujoco on a *level* heightfield: the side walls of the hfield prisms
add tilted contacts per foot sphere. These tests pin the settings and that the gait carries over.
"""

import numpy as np
import pytest
from solo12_description import mujoco_model
from solo12_terrain_classifier import engines
from solo12_terrain_classifier.heightfield import HeightField

from evaluation.eval_mujoco import evaluate


def _level_field(n: int = 41, cell_m: float = 0.05) -> HeightField:
    zeros = np.zeros((n, n), dtype=np.float32)
    return HeightField(zeros, cell_m, (-1.0, -1.0), zeros.astype(np.uint8))


def test_settings_apply_to_the_heightfield_geom_and_drop_the_noslip_pass():
    spec = mujoco_model.build_spec(floor=False, collision_model="primitives")
    engines.add_heightfield_to_mjspec(spec, _level_field(), name="terrain")
    mujoco_model.use_heightfield_contacts(spec, "terrain")
    model = spec.compile()
    geom = model.geom("terrain")
    assert model.opt.noslip_iterations == 0
    assert geom.priority[0] > int(np.max(np.delete(model.geom_priority, geom.id)))
    np.testing.assert_allclose(geom.solref, mujoco_model.HFIELD_SOLREF)
    np.testing.assert_allclose(geom.friction, mujoco_model.FRICTION)


def test_a_geom_that_is_no_heightfield_is_refused():
    spec = mujoco_model.build_spec(floor=True)
    with pytest.raises(ValueError, match="not a heightfield geom"):
        mujoco_model.use_heightfield_contacts(spec, mujoco_model.FLOOR_GEOM)


def test_the_settings_carry_the_flat_gait_onto_a_level_heightfield(monkeypatch):
    # Seeded commands and physics: deterministic. 10 episodes of 10 s, random Table V commands.
    def run():
        return evaluate("policies/solo12_flat", episodes=10, episode_s=10.0, seed=0, ground="hfield")

    tuned = run()
    monkeypatch.setattr(mujoco_model, "use_heightfield_contacts", lambda spec, name: None)
    defaults = run()
    print(f"heightfield contacts: tuned {tuned}, MuJoCo defaults {defaults}")
    assert tuned["falls"] <= 1 < defaults["falls"]
    assert tuned["lin_vel_err_mps"] < 0.10 < defaults["lin_vel_err_mps"]
