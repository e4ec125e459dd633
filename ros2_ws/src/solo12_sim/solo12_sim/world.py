"""The PyBullet world of sim_node, ROS-free: SOLO12 on a course, the PD law at every physics step.

    world = SimWorld(WorldConfig(course="flat"))
    world.set_command(JointCommand.position(C.NOMINAL_JOINT_POS, kp=5.0, kd=0.3))
    world.step(1000)            # 1 s at 1 kHz
    state = world.read_state()  # joints, base pose and body-frame twist, IMU, base contact, fallen

Physics runs at 1 kHz. At every step the latest JointCommand goes through
solo12_description.pd_law.pd_torque (saturated at the torque limit), as the SOLO12
motor drivers do on the robot; with no command (None) the joints are free.
The ground is a course of solo12_terrain_classifier.courses (a name such as
"flat" or "trench_bridge", or a YAML path), the same file heightmap_node reads;
the robot starts and resets at the course's start pose. A level course without
boxes becomes an infinite plane at its height (cheaper contacts, no edge to fall
off); any other is loaded as its physics ground: the course's physics_field as a
PyBullet heightfield plus its boxes (stair treads, obstacles, trench walls, bridge
deck) as static bodies (engines.load_course_pybullet). heightmap_node samples the
course's `field`, the same terrain at the grid's vertices.
Not thread-safe: sim_node serialises access with a lock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet as pb
from solo12_description import constants as C
from solo12_description.pd_law import pd_torque
from solo12_description.pybullet_model import GROUND_LATERAL_FRICTION, Solo12PyBullet, load_solo12
from solo12_pd_bridge.joint_command_codec import JointCommand
from solo12_terrain_classifier.courses import Course, load_course
from solo12_terrain_classifier.engines import load_course_pybullet
from solo12_terrain_classifier.solids import surface_height

PHYSICS_DT_S = 0.001  # 1 kHz, the rate the PD law runs at in simulation
DEFAULT_COURSE = "flat"
FALL_TILT_RAD = 1.0  # |roll| or |pitch| beyond this counts as a fall (the bridge's default tilt limit)
# Base this low above the terrain under it counts as a fall: it stands at about 0.2 m, lies at 0.03 m.
FALL_BASE_HEIGHT_M = 0.08


@dataclass(frozen=True)
class SensorNoise:
    """Gaussian sensor noise (standard deviations), applied by read_state when enabled."""

    joint_pos_rad: float = 0.002
    joint_vel_rad_s: float = 0.05
    gyro_rad_s: float = 0.02
    orientation_rad: float = 0.005  # small random rotation of the IMU orientation
    accel_m_s2: float = 0.05


@dataclass(frozen=True)
class WorldConfig:
    course: str = DEFAULT_COURSE
    gui: bool = False
    sensor_noise: bool = False
    noise: SensorNoise = SensorNoise()
    seed: int = 0
    torque_limit_nm: float = C.TORQUE_LIMIT_NM
    spawn_height_m: float = C.SPAWN_HEIGHT_M  # base height above the terrain at the start pose


@dataclass(frozen=True)
class RobotState:
    """One reading of the simulated robot; joint arrays in constants.JOINT_NAMES order."""

    time_s: float  # simulated time since the last reset
    joint_pos_rad: np.ndarray
    joint_vel_rad_s: np.ndarray
    joint_effort_nm: np.ndarray  # torque applied at the last physics step
    base_pos_m: np.ndarray  # world (odom) frame
    base_quat_xyzw: np.ndarray  # world <- base
    base_lin_vel_body_m_s: np.ndarray  # base frame (ROS odom twist convention)
    base_ang_vel_body_rad_s: np.ndarray
    imu_quat_xyzw: np.ndarray  # the IMU sits at the base: base orientation (+ noise)
    imu_gyro_rad_s: np.ndarray
    imu_accel_m_s2: np.ndarray  # specific force in the base frame: +g up at rest
    fallen: bool
    # The base link touches a body other than the robot (ground, heightfield, box, wall), as
    # training's base contact sensor (training.backend) and the Table IV scorer's base_contact.
    base_contact: bool = False


def yaw_to_quat_xyzw(yaw_rad: float) -> tuple[float, float, float, float]:
    return (0.0, 0.0, math.sin(0.5 * yaw_rad), math.cos(0.5 * yaw_rad))


class SimWorld:
    """A PyBullet client holding the ground (plane or course heightfield) and one SOLO12."""

    def __init__(self, config: WorldConfig | None = None) -> None:
        self.config = config or WorldConfig()
        if not (math.isfinite(self.config.torque_limit_nm) and self.config.torque_limit_nm > 0):
            raise ValueError(f"torque_limit_nm must be > 0, got {self.config.torque_limit_nm}")
        self._course: Course = load_course(self.config.course)
        low_m, high_m = self._course.physics_field.height_range_m
        level = high_m - low_m < 1e-6 and not self._course.boxes
        self._level_height_m: float | None = low_m if level else None
        self._rng = np.random.default_rng(self.config.seed)
        self._client = pb.connect(pb.GUI if self.config.gui else pb.DIRECT)
        if self._client < 0:
            raise RuntimeError("PyBullet could not connect (gui=true needs a display)")
        cid = self._client
        pb.setGravity(0.0, 0.0, -C.GRAVITY_M_S2, physicsClientId=cid)
        pb.setTimeStep(PHYSICS_DT_S, physicsClientId=cid)
        self._ground_ids = self._make_ground()  # the plane, or the heightfield then the boxes
        self._robot: Solo12PyBullet = load_solo12(cid, *self.start_pose())
        self._robot.disable_default_motors()
        self._command: JointCommand | None = None
        self._tau_nm = np.zeros(C.NUM_JOINTS)
        self.max_abs_torque_nm = 0.0  # largest |tau| applied since the last reset
        self._steps = 0
        self._last_lin_vel_world = np.zeros(3)
        self._last_read_time_s = 0.0
        self._accel_world = np.zeros(3)

    # ----- setup

    def _make_ground(self) -> list[int]:
        """Body ids of the ground: one plane for a level course without boxes, else the course's
        physics heightfield followed by one static body per box."""
        cid = self._client
        if self._level_height_m is not None:
            shape = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=cid)
            ground = pb.createMultiBody(
                baseMass=0.0,
                baseCollisionShapeIndex=shape,
                basePosition=[0.0, 0.0, self._level_height_m],
                physicsClientId=cid,
            )
            pb.changeDynamics(ground, -1, lateralFriction=GROUND_LATERAL_FRICTION, physicsClientId=cid)
            return [ground]
        return load_course_pybullet(cid, self._course, lateral_friction=GROUND_LATERAL_FRICTION)

    def start_pose(self) -> tuple[tuple[float, float, float], tuple[float, float, float, float]]:
        """(base position m, base quaternion x y z w) the robot starts (and resets) at."""
        x, y, yaw = self._course.start_pose
        return (x, y, self._course.start_height_m + self.config.spawn_height_m), yaw_to_quat_xyzw(yaw)

    def terrain_height_m(self, x_m: float, y_m: float) -> float:
        """Height (m) of the physics surface under (x, y): max(physics_field, box tops), what the
        robot stands on and lies on in this world. The fall test measures the base's clearance
        above it; the sampling `field` would put a riser or a deck edge up to a cell off (its
        faces are one-cell ramps), and equals this surface away from the faces anyway."""
        if self._level_height_m is not None:
            return self._level_height_m
        course = self._course
        x, y = np.array([x_m]), np.array([y_m])
        return float(surface_height(course.physics_field.height_at(x, y), x, y, course.boxes)[0])

    # ----- control and stepping

    def set_command(self, command: JointCommand | None) -> None:
        """The command the PD law tracks from the next physics step on; None frees the joints."""
        self._command = command

    @property
    def command(self) -> JointCommand | None:
        return self._command

    def step(self, n: int = 1) -> None:
        """Advance n physics steps of PHYSICS_DT_S, evaluating the PD law before each."""
        robot, cid, command = self._robot, self._client, self._command
        limit = self.config.torque_limit_nm
        for _ in range(n):
            if command is None:
                tau = np.zeros(C.NUM_JOINTS)
            else:
                q, dq = robot.joint_state()
                tau = pd_torque(
                    q, dq, command.q_ref, command.dq_ref, command.kp, command.kd, command.tau_ff, limit
                )
            robot.apply_torques(tau)
            pb.stepSimulation(physicsClientId=cid)
            self._tau_nm = tau
            self.max_abs_torque_nm = max(self.max_abs_torque_nm, float(np.max(np.abs(tau))))
        self._steps += n

    @property
    def time_s(self) -> float:
        """Simulated time since the last reset (s)."""
        return self._steps * PHYSICS_DT_S

    @property
    def step_count(self) -> int:
        """Physics steps since the last reset."""
        return self._steps

    # ----- state

    def read_state(self) -> RobotState:
        robot = self._robot
        q, dq = robot.joint_state()
        base_pos, base_quat = robot.base_pose()
        rot = np.array(pb.getMatrixFromQuaternion(base_quat)).reshape(3, 3)  # world <- base
        lin_world, ang_world = robot.base_twist_world()
        now_s = self.time_s
        if now_s > self._last_read_time_s:  # acceleration averaged over the time since the last read
            self._accel_world = (lin_world - self._last_lin_vel_world) / (now_s - self._last_read_time_s)
            self._last_lin_vel_world, self._last_read_time_s = lin_world, now_s
        contact = self.base_contact()
        gravity_reaction = np.array([0.0, 0.0, C.GRAVITY_M_S2])
        accel_body = rot.T @ (self._accel_world + gravity_reaction)
        gyro = rot.T @ ang_world
        imu_quat = base_quat
        if self.config.sensor_noise:
            noise, rng = self.config.noise, self._rng
            q = q + rng.normal(0.0, noise.joint_pos_rad, C.NUM_JOINTS)
            dq = dq + rng.normal(0.0, noise.joint_vel_rad_s, C.NUM_JOINTS)
            gyro = gyro + rng.normal(0.0, noise.gyro_rad_s, 3)
            accel_body = accel_body + rng.normal(0.0, noise.accel_m_s2, 3)
            imu_quat = _perturb_quat(base_quat, rng.normal(0.0, noise.orientation_rad, 3))
        return RobotState(
            time_s=now_s,
            joint_pos_rad=q,
            joint_vel_rad_s=dq,
            joint_effort_nm=self._tau_nm.copy(),
            base_pos_m=base_pos,
            base_quat_xyzw=base_quat,
            base_lin_vel_body_m_s=rot.T @ lin_world,
            base_ang_vel_body_rad_s=rot.T @ ang_world,
            imu_quat_xyzw=imu_quat,
            imu_gyro_rad_s=gyro,
            imu_accel_m_s2=accel_body,
            fallen=self._fallen(base_pos, base_quat, contact),
            base_contact=contact,
        )

    def base_contact(self) -> bool:
        """The base link touches anything that is not the robot (the ground may be several bodies)."""
        robot_id = self._robot.body_id
        contacts = pb.getContactPoints(bodyA=robot_id, linkIndexA=-1, physicsClientId=self._client)
        return any(c[2] != robot_id for c in contacts)  # c[2]: bodyUniqueIdB

    def _fallen(self, base_pos: np.ndarray, base_quat: np.ndarray, base_contact: bool) -> bool:
        """The base touches the ground or sinks below FALL_BASE_HEIGHT_M, or it tilts past FALL_TILT_RAD."""
        roll, pitch, _ = pb.getEulerFromQuaternion(base_quat)
        if max(abs(roll), abs(pitch)) > FALL_TILT_RAD:
            return True
        if base_pos[2] - self.terrain_height_m(base_pos[0], base_pos[1]) < FALL_BASE_HEIGHT_M:
            return True
        return base_contact

    def reset(self, joint_pos_rad: np.ndarray | None = None) -> None:
        """Back to the start pose at rest (joints nominal unless given); the command is kept."""
        pos, quat = self.start_pose()
        self._robot.reset_state(pos, quat, joint_pos_rad)
        self._steps = 0
        self._tau_nm = np.zeros(C.NUM_JOINTS)
        self.max_abs_torque_nm = 0.0
        self._last_lin_vel_world = np.zeros(3)
        self._last_read_time_s = 0.0
        self._accel_world = np.zeros(3)

    def close(self) -> None:
        if self._client >= 0 and pb.isConnected(physicsClientId=self._client):
            pb.disconnect(physicsClientId=self._client)
        self._client = -1

    def __enter__(self) -> SimWorld:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _perturb_quat(quat_xyzw: np.ndarray, rotation_vector_rad: np.ndarray) -> np.ndarray:
    """quat composed with a small rotation given as a rotation vector (base frame)."""
    angle = float(np.linalg.norm(rotation_vector_rad))
    if angle < 1e-12:
        return np.asarray(quat_xyzw, dtype=np.float64)
    axis = rotation_vector_rad / angle
    delta = (*(axis * math.sin(0.5 * angle)), math.cos(0.5 * angle))
    _, combined = pb.multiplyTransforms([0, 0, 0], quat_xyzw, [0, 0, 0], delta)
    return np.array(combined)
