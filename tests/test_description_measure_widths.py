"""solo12_description.measure --widths: what fits a SOLO12, on both MuJoCo collision models."""

import pytest
from solo12_description import constants as C
from solo12_description.measure import main, measure_widths


@pytest.fixture(scope="module", params=["primitives", "meshes"])
def widths(request):
    return measure_widths(request.param)


def test_the_widths_are_the_robots(widths):
    assert widths["base_width_m"] == pytest.approx(0.219, abs=0.005)
    assert 0.25 - 0.005 <= widths["thighs_min_apart_m"] <= 0.30  # meshes 0.248, primitives 0.255
    assert widths["thighs_min_haa_rad"] < 0.0  # turned in
    # The thighs are the widest part once the legs are turned in: the robot needs that much.
    assert widths["robot_min_width_m"] == pytest.approx(widths["thighs_min_apart_m"], abs=1e-9)
    assert widths["robot_min_width_m"] > widths["base_width_m"]
    assert 0.40 <= widths["stance_feet_apart_m"] <= 0.50
    assert widths["stance_feet_outer_m"] == pytest.approx(widths["stance_feet_apart_m"] + 2 * C.FOOT_RADIUS_M)
    # Legs under the hips (HAA 0) are narrower than at the nominal, splayed pose, wider than turned in.
    assert widths["thighs_min_apart_m"] < widths["haa0"]["legs"] < widths["nominal"]["legs"]
    lo, hi = widths["haa_clear_range_rad"]
    assert lo < 0.0 and hi == pytest.approx(C.JOINT_UPPER_LIMITS[0])


def test_widths_command_ends_with_key_value_pairs(capsys):
    main(["--widths"])
    last = capsys.readouterr().out.strip().splitlines()[-1]
    values = dict(pair.split("=") for pair in last.split())
    expected = {"base_width_m", "thighs_min_apart_m", "stance_feet_apart_m", "mesh_thighs_min_apart_m"}
    assert expected <= set(values)
    assert float(values["base_width_m"]) == pytest.approx(0.219, abs=0.005)
