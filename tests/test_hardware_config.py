"""hardware_config: the shipped YAML loads; anything misspelt, missing or out of range fails in one line."""

import copy

import numpy as np
import pytest
import yaml
from solo12_hardware.hardware_config import ConfigError, config_from_dict, default_config_path, load_config


def shipped() -> dict:
    return yaml.safe_load(default_config_path().read_text())


def test_shipped_config_loads_with_the_standard_solo12_mapping():
    config = load_config(default_config_path())
    assert config.motor_numbers == (0, 3, 2, 1, 5, 4, 6, 9, 8, 7, 11, 10)
    assert config.polarity[:3] == pytest.approx([-1.0, 1.0, -1.0])
    # 8.5 A x 0.025 N m/A x gear 9
    assert config.torque_limit_nm == pytest.approx(1.9125)
    assert config.command_timeout_s == pytest.approx(0.05)
    assert not config.offsets_measured  # per-robot values must be measured first


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda d: d["robot"].update(max_curent_a=3.0), "unknown key(s) ['max_curent_a']"),
        (lambda d: d["robot"].pop("interface"), "missing key(s) ['interface']"),
        (lambda d: d["robot"].update(motor_numbers=[0] * 12), "robot.motor_numbers: must use each of 0..11"),
        (lambda d: d["robot"].update(reverse_polarities=[True] * 11), "robot.reverse_polarities"),
        (lambda d: d["robot"].update(max_current_a=20.0), "robot.max_current_a: must lie in (0, 12]"),
        (lambda d: d["robot"].update(imu_rotate_vector=[1, 1, 3]), "robot.imu_rotate_vector"),
        (lambda d: d["calibration"].update(position_offsets_rad=[0.0] * 11 + [1.0]), "position_offsets_rad"),
        (lambda d: d["calibration"].update(search_methods=["UP"] * 12), "calibration.search_methods"),
        (lambda d: d["watchdogs"].update(command_timeout_s=0), "watchdogs.command_timeout_s"),
        (lambda d: d.update(extra={}), "top level: unknown key(s) ['extra']"),
    ],
)
def test_bad_config_fails_with_the_key_named(edit, message):
    data = copy.deepcopy(shipped())
    edit(data)
    with pytest.raises(ConfigError) as info:
        config_from_dict(data, source="test.yaml")
    assert message in str(info.value)
    assert "\n" not in str(info.value)


def test_missing_file_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="cannot read hardware config"):
        load_config(tmp_path / "nope.yaml")


def test_offsets_are_read_in_joint_order():
    data = shipped()
    data["calibration"]["position_offsets_rad"] = list(np.linspace(-0.3, 0.3, 12))
    config = config_from_dict(data)
    assert config.position_offsets_rad[0] == pytest.approx(-0.3)
    assert config.position_offsets_rad[11] == pytest.approx(0.3)
