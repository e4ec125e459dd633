"""The SOLO12 hardware YAML (config/solo12_hardware.yaml): strict loading into a frozen config.

Strict: an unknown key, a missing key, a wrong length or an out-of-range value
raises ConfigError with a one-line reason naming the key and the file, so a
misspelt `max_curent_a` fails loudly instead of silently keeping a default.

Joint-order arrays (motor_numbers, reverse_polarities, position_offsets_rad,
...) follow constants.JOINT_NAMES: entry j describes joint j. Their meaning is
that of odri_control_interface's robot YAML, so values measured with the ODRI
tools carry over:

    joint j is driven by motor motor_numbers[j] (master-board numbering, 0..11);
    q_joint[j] = polarity[j] * q_motor[motor_numbers[j]] + position_offsets_rad[j]

where q_motor is the joint-side motor angle counted from the encoder index
found by calibration and polarity = -1 where reverse_polarities is true.
Gear ratio and torque constant are the SOLO12's (constants), not config.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from solo12_description import constants as C

SEARCH_METHODS = ("AUTO", "POS", "NEG", "ALT")

_TOP_KEYS = {"robot", "calibration", "watchdogs"}
_ROBOT_KEYS = {
    "interface",
    "motor_numbers",
    "reverse_polarities",
    "max_current_a",
    "max_joint_velocity_rad_s",
    "safety_damping_nm_s_per_rad",
    "imu_rotate_vector",
    "imu_orientation_vector",
}
_CALIBRATION_KEYS = {
    "position_offsets_rad",
    "offsets_measured",
    "search_methods",
    "calib_order",
    "calib_pos_rad",
    "kp_nm_per_rad",
    "kd_nm_s_per_rad",
    "search_period_s",
    "timeout_s",
}
_WATCHDOG_KEYS = {"command_timeout_s", "connect_timeout_s", "ready_timeout_s"}


class ConfigError(ValueError):
    """A hardware config that must not drive the robot; str() is a one-line reason."""


@dataclass(frozen=True)
class HardwareConfig:
    """Everything the hardware driver needs about one SOLO12 and its wiring."""

    source: str  # file it came from, for error messages
    interface: str  # network interface the master board is wired to
    motor_numbers: tuple[int, ...]  # joint j -> motor index
    reverse_polarities: tuple[bool, ...]  # joint j turns opposite to its motor
    max_current_a: float  # driver current saturation
    max_joint_velocity_rad_s: float  # |dq| above this -> safety
    safety_damping_nm_s_per_rad: float  # kd of the safety mode
    imu_rotate_vector: tuple[int, int, int]  # ODRI IMU axis mapping (1-based, signed)
    imu_orientation_vector: tuple[int, int, int, int]
    position_offsets_rad: np.ndarray  # joint angle at the encoder index, joint order
    offsets_measured: bool  # false: offsets are placeholders, torque stays off on hardware
    search_methods: tuple[str, ...]
    calib_order: tuple[int, ...]
    calib_pos_rad: np.ndarray
    calibration_kp_nm_per_rad: float
    calibration_kd_nm_s_per_rad: float
    calibration_search_period_s: float
    calibration_timeout_s: float
    command_timeout_s: float  # no joint_commands for longer -> safety
    connect_timeout_s: float  # no master-board answer for longer -> give up
    ready_timeout_s: float  # drivers not ready for longer -> give up

    @property
    def polarity(self) -> np.ndarray:
        """+1 / -1 per joint."""
        return np.where(np.array(self.reverse_polarities), -1.0, 1.0)

    @property
    def torque_limit_nm(self) -> float:
        """Joint torque the current saturation allows."""
        return self.max_current_a * C.MOTOR_TORQUE_CONSTANT_NM_PER_A * C.GEAR_RATIO

    @property
    def lower_joint_limits_rad(self) -> np.ndarray:
        return C.JOINT_LOWER_LIMITS.copy()

    @property
    def upper_joint_limits_rad(self) -> np.ndarray:
        return C.JOINT_UPPER_LIMITS.copy()


def default_config_path() -> Path:
    """The installed config/solo12_hardware.yaml, or the source tree's when not installed."""
    try:
        from ament_index_python.packages import get_package_share_directory

        installed = Path(get_package_share_directory("solo12_hardware")) / "config" / "solo12_hardware.yaml"
        if installed.is_file():
            return installed
    except (ImportError, LookupError, ValueError, OSError):  # not installed or no ROS environment
        pass
    return Path(__file__).resolve().parent.parent / "config" / "solo12_hardware.yaml"


def load_config(path: str | Path) -> HardwareConfig:
    """Read and check a hardware YAML; raises ConfigError with a one-line reason."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as error:
        raise ConfigError(f"cannot read hardware config {path}: {error.strerror}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise ConfigError(f"hardware config {path} is not valid YAML: {str(error).splitlines()[0]}") from None
    return config_from_dict(data, source=str(path))


def config_from_dict(data: Any, source: str = "<dict>") -> HardwareConfig:
    """A HardwareConfig from the parsed YAML mapping; raises ConfigError."""
    top = _section(data, "", _TOP_KEYS, source)
    robot = _section(top["robot"], "robot", _ROBOT_KEYS, source)
    calib = _section(top["calibration"], "calibration", _CALIBRATION_KEYS, source)
    watch = _section(top["watchdogs"], "watchdogs", _WATCHDOG_KEYS, source)

    def fail(key: str, why: str) -> ConfigError:
        return ConfigError(f"{source}: {key}: {why}")

    interface = robot["interface"]
    if not isinstance(interface, str) or not interface or "/" in interface:
        raise fail("robot.interface", f"expected a network interface name, got {interface!r}")

    motor_numbers = tuple(_int_list(robot["motor_numbers"], "robot.motor_numbers", fail))
    if sorted(motor_numbers) != list(range(C.NUM_JOINTS)):
        raise fail("robot.motor_numbers", f"must use each of 0..{C.NUM_JOINTS - 1} once, got {motor_numbers}")
    reverse = robot["reverse_polarities"]
    if (
        not isinstance(reverse, list)
        or len(reverse) != C.NUM_JOINTS
        or not all(isinstance(x, bool) for x in reverse)
    ):
        raise fail("robot.reverse_polarities", f"expected {C.NUM_JOINTS} true/false values")

    max_current_a = _positive(robot["max_current_a"], "robot.max_current_a", fail, C.MOTOR_CURRENT_LIMIT_A)
    max_vel = _positive(
        robot["max_joint_velocity_rad_s"], "robot.max_joint_velocity_rad_s", fail, C.MAX_JOINT_VELOCITY_RAD_S
    )
    damping = _positive(robot["safety_damping_nm_s_per_rad"], "robot.safety_damping_nm_s_per_rad", fail, 5.0)

    rotate = tuple(_int_list(robot["imu_rotate_vector"], "robot.imu_rotate_vector", fail, 3))
    orient = tuple(_int_list(robot["imu_orientation_vector"], "robot.imu_orientation_vector", fail, 4))
    if sorted(abs(i) for i in rotate) != [1, 2, 3]:
        raise fail("robot.imu_rotate_vector", f"must be a signed permutation of 1, 2, 3, got {rotate}")
    if sorted(abs(i) for i in orient) != [1, 2, 3, 4]:
        raise fail("robot.imu_orientation_vector", f"must be a signed permutation of 1..4, got {orient}")

    offsets = _float_array(calib["position_offsets_rad"], "calibration.position_offsets_rad", fail)
    # The index repeats every 2 pi / gear of joint travel: a larger offset is a mistake.
    if np.any(np.abs(offsets) > 2.0 * np.pi / C.GEAR_RATIO):
        raise fail("calibration.position_offsets_rad", f"each must lie within +-2 pi/{C.GEAR_RATIO:g} rad")
    if not isinstance(calib["offsets_measured"], bool):
        raise fail("calibration.offsets_measured", "expected true or false")
    methods = calib["search_methods"]
    if (
        not isinstance(methods, list)
        or len(methods) != C.NUM_JOINTS
        or any(m not in SEARCH_METHODS for m in methods)
    ):
        raise fail("calibration.search_methods", f"expected {C.NUM_JOINTS} of {SEARCH_METHODS}")
    calib_order = tuple(_int_list(calib["calib_order"], "calibration.calib_order", fail))
    if min(calib_order) < 0:
        raise fail("calibration.calib_order", "steps must be >= 0")
    calib_pos = _float_array(calib["calib_pos_rad"], "calibration.calib_pos_rad", fail)
    if np.any(calib_pos < C.JOINT_LOWER_LIMITS) or np.any(calib_pos > C.JOINT_UPPER_LIMITS):
        raise fail("calibration.calib_pos_rad", "outside the joint limits")

    return HardwareConfig(
        source=source,
        interface=interface,
        motor_numbers=motor_numbers,
        reverse_polarities=tuple(reverse),
        max_current_a=max_current_a,
        max_joint_velocity_rad_s=max_vel,
        safety_damping_nm_s_per_rad=damping,
        imu_rotate_vector=rotate,
        imu_orientation_vector=orient,
        position_offsets_rad=offsets,
        offsets_measured=calib["offsets_measured"],
        search_methods=tuple(methods),
        calib_order=calib_order,
        calib_pos_rad=calib_pos,
        calibration_kp_nm_per_rad=_positive(calib["kp_nm_per_rad"], "calibration.kp_nm_per_rad", fail, 20.0),
        calibration_kd_nm_s_per_rad=_positive(
            calib["kd_nm_s_per_rad"], "calibration.kd_nm_s_per_rad", fail, 5.0
        ),
        calibration_search_period_s=_positive(
            calib["search_period_s"], "calibration.search_period_s", fail, 10.0
        ),
        calibration_timeout_s=_positive(calib["timeout_s"], "calibration.timeout_s", fail, 300.0),
        command_timeout_s=_positive(watch["command_timeout_s"], "watchdogs.command_timeout_s", fail, 1.0),
        connect_timeout_s=_positive(watch["connect_timeout_s"], "watchdogs.connect_timeout_s", fail, 60.0),
        ready_timeout_s=_positive(watch["ready_timeout_s"], "watchdogs.ready_timeout_s", fail, 60.0),
    )


def _section(value: Any, name: str, keys: set[str], source: str) -> dict:
    where = f"section {name!r}" if name else "top level"
    if not isinstance(value, dict):
        raise ConfigError(f"{source}: {where}: expected a mapping")
    unknown = sorted(set(value) - keys)
    if unknown:
        raise ConfigError(f"{source}: {where}: unknown key(s) {unknown}; expected {sorted(keys)}")
    missing = sorted(keys - set(value))
    if missing:
        raise ConfigError(f"{source}: {where}: missing key(s) {missing}")
    return value


def _int_list(value: Any, key: str, fail, length: int = C.NUM_JOINTS) -> list[int]:
    if (
        not isinstance(value, list)
        or len(value) != length
        or not all(isinstance(x, int) and not isinstance(x, bool) for x in value)
    ):
        raise fail(key, f"expected {length} integers, got {value!r}")
    return value


def _float_array(value: Any, key: str, fail) -> np.ndarray:
    if not isinstance(value, list) or len(value) != C.NUM_JOINTS:
        raise fail(key, f"expected {C.NUM_JOINTS} numbers")
    if not all(isinstance(x, int | float) and not isinstance(x, bool) for x in value):
        raise fail(key, "expected numbers only")
    array = np.array(value, dtype=np.float64)
    if not np.all(np.isfinite(array)):
        raise fail(key, "non-finite value")
    array.setflags(write=False)
    return array


def _positive(value: Any, key: str, fail, upper: float) -> float:
    if not isinstance(value, int | float) or isinstance(value, bool) or not np.isfinite(value):
        raise fail(key, f"expected a number, got {value!r}")
    if not 0.0 < value <= upper:
        raise fail(key, f"must lie in (0, {upper:g}], got {value:g}")
    return float(value)
