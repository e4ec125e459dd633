"""RobotAdapter for a real SOLO12 through odri_control_interface (the only file that imports it).

ODRI is set up in raw motor order (identity motor numbers, no polarity
reversal, zero index offsets), so the driver reports each motor's joint-side
angle counted from its encoder index, and the joint mapping, polarities and
offsets of the config are applied once, in hardware_loop.MotorJointMap, the
same code the PyBullet adapter exercises. ODRI's own joint-limit check is fed
the config's joint limits mapped into motor coordinates, so its safety mode
(zero command plus damping) still triggers inside the driver library too.

Before ODRI touches the network, `preflight()` checks in Python that the
interface exists and that a raw AF_PACKET socket can be opened: without that,
the master-board SDK may block or abort the process.
"""

from __future__ import annotations

import os
import socket
import time
from pathlib import Path

import numpy as np
from solo12_description import constants as C

from solo12_hardware.hardware_config import HardwareConfig
from solo12_hardware.hardware_loop import AdapterError, BaseGroundTruth, MotorJointMap, RobotReading

_NET = Path("/sys/class/net")
_ETH_P_ALL = 0x0003
_CYCLE_S = 0.001


def preflight(interface: str, config_source: str, net_dir: Path = _NET, open_socket=None) -> None:
    """Raise AdapterError (one line: reason and fix) unless raw Ethernet on `interface` can work."""
    if not (net_dir / interface).exists():
        present = sorted(p.name for p in net_dir.iterdir()) if net_dir.is_dir() else []
        raise AdapterError(
            f"interface {interface} does not exist (present: {', '.join(present) or 'none'}); "
            f"set robot.interface in {config_source} to the port the master board is plugged into"
        )
    if not interface.startswith(("e", "w")):  # the SDK picks Ethernet for e*, Wi-Fi for w*, else fails
        raise AdapterError(
            f"interface {interface} is neither Ethernet (e*) nor Wi-Fi (w*), the only kinds the master-board "
            f"SDK drives; set robot.interface in {config_source} to the port the master board is plugged into"
        )
    operstate = net_dir / interface / "operstate"
    if operstate.is_file() and operstate.read_text().strip() == "down":
        raise AdapterError(
            f"interface {interface} is down; bring it up (sudo ip link set {interface} up) "
            "and check the cable to the master board"
        )
    opener = open_socket or _open_raw_socket
    try:
        opener(interface)
    except PermissionError:
        raise AdapterError(
            f"cannot open raw socket on interface {interface}: operation not permitted; run as root or "
            f"grant CAP_NET_RAW: sudo setcap cap_net_raw+ep $(readlink -f {_python_hint()})"
        ) from None
    except OSError as error:
        raise AdapterError(
            f"cannot open raw socket on interface {interface}: {error.strerror or error}"
        ) from None


def _open_raw_socket(interface: str) -> None:
    sock = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(_ETH_P_ALL))
    try:
        sock.bind((interface, 0))
    finally:
        sock.close()


def _python_hint() -> str:
    venv = os.environ.get("VIRTUAL_ENV")
    return f"{venv}/bin/python" if venv else ".venv/bin/python"


def _import_odri():
    try:
        import libodri_control_interface_pywrap as oci
    except ImportError as error:
        raise AdapterError(
            f"odri_control_interface is not importable ({error}); "
            "pip install odri-control-interface==1.0 cmeel-yaml-cpp==0.7.0 with numpy<1.25"
        ) from None
    return oci


class OdriAdapter:
    """A SOLO12 on an ODRI master board: raw motor order in and out."""

    is_simulated = False

    def __init__(self, config: HardwareConfig) -> None:
        self.config = config
        self._map = MotorJointMap.from_config(config)
        self._robot = None
        self._calibrator = None
        self._reason = ""
        self._safety = False

    # ---- bring-up ----------------------------------------------------------------------

    def initialise(self) -> None:
        cfg = self.config
        preflight(cfg.interface, cfg.source)
        oci = _import_odri()
        import libmaster_board_sdk_pywrap as mbs

        n = C.NUM_JOINTS
        board = mbs.MasterBoardInterface(cfg.interface)
        low_motor, high_motor = self._motor_limits()
        joints = oci.JointModules(
            board,
            np.arange(n, dtype=np.int64),  # identity: the mapping lives in MotorJointMap
            np.full(n, C.MOTOR_TORQUE_CONSTANT_NM_PER_A),
            np.full(n, C.GEAR_RATIO),
            np.full(n, cfg.max_current_a),
            np.zeros(n, dtype=bool),
            low_motor,
            high_motor,
            cfg.max_joint_velocity_rad_s,
            cfg.safety_damping_nm_s_per_rad,
        )
        imu = oci.IMU(
            board,
            np.array(cfg.imu_rotate_vector, dtype=np.int64),
            np.array(cfg.imu_orientation_vector, dtype=np.int64),
        )
        methods = {
            "AUTO": oci.CalibrationMethod.auto,
            "POS": oci.CalibrationMethod.positive,
            "NEG": oci.CalibrationMethod.negative,
            "ALT": oci.CalibrationMethod.alternative,
        }
        # Search directions are per motor: a reversed joint searches the other way.
        motor_methods = [None] * n
        motor_order = np.zeros(n, dtype=np.int32)
        motor_pos = self._map.motor_positions(cfg.calib_pos_rad)
        for j in range(n):
            m = self._map.motor_of_joint[j]
            method = cfg.search_methods[j]
            if method in ("POS", "NEG") and self._map.polarity[j] < 0:
                method = "NEG" if method == "POS" else "POS"
            if method == "AUTO":  # ODRI's AUTO reads the offset sign; offsets are zero here, so decide now
                offset_motor = self._map.polarity[j] * cfg.position_offsets_rad[j]
                limit = (np.pi / 2.0) / C.GEAR_RATIO
                method = "POS" if offset_motor > limit else "NEG" if offset_motor < -limit else "ALT"
            motor_methods[m] = methods[method]
            motor_order[m] = cfg.calib_order[j]
        self._calibrator = oci.JointCalibrator(
            joints,
            motor_methods,
            np.zeros(n),  # index = motor zero; the joint offsets are applied in MotorJointMap
            motor_order,
            motor_pos,
            cfg.calibration_kp_nm_per_rad,
            cfg.calibration_kd_nm_s_per_rad,
            cfg.calibration_search_period_s,
            _CYCLE_S,
        )
        self._robot = oci.Robot(board, joints, imu, self._calibrator)
        # Robot.init() enables the drivers even after a failed link set-up, and crashes: two steps here.
        if board.Init() != 0:
            raise AdapterError(
                f"the master-board SDK could not open {cfg.interface}; check robot.interface in {cfg.source}"
            )
        joints.enable()
        deadline = time.monotonic() + cfg.connect_timeout_s
        while not self._robot.is_ack_msg_received:
            if time.monotonic() > deadline:
                raise AdapterError(
                    f"no master board answered on {cfg.interface} within {cfg.connect_timeout_s:g} s; "
                    f"check that the robot is powered and cabled to {cfg.interface} "
                    f"(robot.interface in {cfg.source})"
                )
            self._robot.sendInit()
            time.sleep(_CYCLE_S)

    def wait_until_ready(self, timeout_s: float) -> bool:
        robot = self._robot
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            robot.parse_sensor_data()
            robot.joints.set_zero_commands()
            robot.send_command_and_wait_end_of_cycle(_CYCLE_S)
            if robot.is_ready:
                return True
            if robot.has_error or robot.is_timeout:
                self._reason = "drivers reported an error while enabling"
                return False
        enabled = np.asarray(robot.joints.enabled, dtype=bool)
        ready = np.asarray(robot.joints.ready, dtype=bool)
        self._reason = (
            f"motors not ready after {timeout_s:g} s: enabled {enabled.tolist()}, ready {ready.tolist()}"
        )
        return False

    def calibrate(self) -> bool:
        """ODRI's index search, stepped here so it has a deadline; ends with the motors at their index."""
        robot = self._robot
        deadline = time.monotonic() + self.config.calibration_timeout_s
        while time.monotonic() < deadline:
            robot.parse_sensor_data()
            if self._calibrator.run():
                robot.joints.set_zero_commands()
                return True
            if not robot.send_command_and_wait_end_of_cycle(_CYCLE_S):
                self._reason = "robot error during calibration"
                return False
        self._reason = f"encoder indices not all found within {self.config.calibration_timeout_s:g} s"
        return False

    # ---- the cycle ---------------------------------------------------------------------

    def read(self) -> RobotReading:
        robot = self._robot
        robot.parse_sensor_data()
        joints, imu = robot.joints, robot.imu
        return RobotReading(
            motor_positions_rad=np.array(joints.positions, dtype=np.float64),
            motor_velocities_rad_s=np.array(joints.velocities, dtype=np.float64),
            motor_torques_nm=np.array(joints.measured_torques, dtype=np.float64),
            imu_quat_xyzw=np.array(imu.attitude_quaternion, dtype=np.float64),
            imu_gyro_rad_s=np.array(imu.gyroscope, dtype=np.float64),
            imu_accel_m_s2=np.array(imu.accelerometer, dtype=np.float64),
        )

    def send(self, q_ref, dq_ref, kp, kd, tau_ff) -> None:
        joints = self._robot.joints
        joints.set_desired_positions(np.ascontiguousarray(q_ref, dtype=np.float64))
        joints.set_desired_velocities(np.ascontiguousarray(dq_ref, dtype=np.float64))
        joints.set_position_gains(np.ascontiguousarray(kp, dtype=np.float64))
        joints.set_velocity_gains(np.ascontiguousarray(kd, dtype=np.float64))
        joints.set_torques(np.ascontiguousarray(tau_ff, dtype=np.float64))
        # send_command runs ODRI's safety controller instead once it saw an error.
        self._robot.send_command()

    def enter_safety(self) -> None:
        if self._robot is not None and not self._safety:
            self._safety = True
            self._robot.report_error("hardware_node safety mode")

    def has_error(self) -> bool:
        robot = self._robot
        if robot is None:
            return bool(self._reason)
        if robot.is_timeout:
            self._reason = "master board communication timed out"
            return True
        if robot.has_error and not self._safety:
            self._reason = "ODRI reported an error (driver error, joint limit or velocity limit)"
            return True
        return False

    def error_reason(self) -> str:
        return self._reason

    def ground_truth(self) -> BaseGroundTruth | None:
        return None  # on hardware the base state comes from an estimator or motion capture

    def close(self) -> None:
        if self._robot is not None:
            try:
                self._robot.joints.set_zero_commands()
                self._robot.send_command()
            finally:
                self._robot = None

    def _motor_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """The joint limits in motor coordinates, for ODRI's own check."""
        a = self._map.motor_positions(self.config.lower_joint_limits_rad)
        b = self._map.motor_positions(self.config.upper_joint_limits_rad)
        return np.minimum(a, b), np.maximum(a, b)
