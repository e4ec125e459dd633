"""Sim-to-sim gap and step cost of the standing SOLO12, MuJoCo vs PyBullet.

    python -m solo12_description.measure [--stand-s 5] [--timing-steps 20000]

Drops the robot from SPAWN_HEIGHT_M with the nominal pose as PD target and the
policy's gains (MuJoCo: its position actuators at a 5 ms step; PyBullet:
pd_law.pd_torque applied as torques every 1 ms step), lets it settle for 1 s
and stand for --stand-s, then prints the settled base height and the 12 joint
angles side by side, and the cost of one physics step while standing. The last
line is `mujoco_base_z_m=... pybullet_base_z_m=... mj_step_us=... pybullet_step_us=...`.
Step times are medians over blocks of steps on the wall clock, so a busy
machine shows in them; the load average is printed alongside.
"""

from __future__ import annotations

import argparse
import os
import time

import mujoco
import numpy as np
import pybullet as pb
from solo12_pd_bridge.pd_law import pd_torque

from solo12_description import constants as C
from solo12_description import mujoco_model, pybullet_model

SETTLE_S = 1.0
MUJOCO_DT_S = 0.005
PYBULLET_DT_S = 0.001
TIMING_BLOCKS = 10


def _roll_pitch(quat_xyzw: np.ndarray) -> tuple[float, float]:
    x, y, z, w = quat_xyzw
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    return float(roll), float(pitch)


def _block_median_us(step, steps: int) -> float:
    per_block = max(1, steps // TIMING_BLOCKS)
    times = []
    for _ in range(TIMING_BLOCKS):
        start = time.perf_counter()
        for _ in range(per_block):
            step()
        times.append((time.perf_counter() - start) / per_block * 1e6)
    return float(np.median(times))


def measure_mujoco(stand_s: float, timing_steps: int) -> dict:
    model = mujoco_model.build_model(timestep_s=MUJOCO_DT_S)
    data = mujoco.MjData(model)
    mujoco_model.reset_to_home(model, data)
    while data.time < SETTLE_S + stand_s - 1e-9:
        mujoco.mj_step(model, data)
    w, x, y, z = data.qpos[3:7]
    result = {
        "base_z_m": float(data.qpos[2]),
        "roll_pitch_rad": _roll_pitch(np.array([x, y, z, w])),
        "joint_pos_rad": data.qpos[mujoco_model.joint_qpos_indices(model)].copy(),
        "contacts": int(data.ncon),
    }
    result["step_us"] = _block_median_us(lambda: mujoco.mj_step(model, data), timing_steps)
    result["base_z_after_timing_m"] = float(data.qpos[2])
    return result


def measure_pybullet(stand_s: float, timing_steps: int) -> dict:
    client = pb.connect(pb.DIRECT)
    try:
        pb.setGravity(0, 0, -C.GRAVITY_M_S2, physicsClientId=client)
        pb.setTimeStep(PYBULLET_DT_S, physicsClientId=client)
        plane = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=client)
        pb.createMultiBody(0, plane, physicsClientId=client)
        robot = pybullet_model.load_solo12(client)
        robot.disable_default_motors()

        def pd_step() -> None:
            q, dq = robot.joint_state()
            robot.apply_torques(pd_torque(q, dq, C.NOMINAL_JOINT_POS))
            pb.stepSimulation(physicsClientId=client)

        for _ in range(int(round((SETTLE_S + stand_s) / PYBULLET_DT_S))):
            pd_step()
        pos, quat = robot.base_pose()
        result = {
            "base_z_m": float(pos[2]),
            "roll_pitch_rad": _roll_pitch(quat),
            "joint_pos_rad": robot.joint_positions(),
            "contacts": len(pb.getContactPoints(bodyA=robot.body_id, physicsClientId=client)),
        }
        # stepSimulation alone, torques re-applied between timed calls (Bullet clears them each step).
        step_times = []
        per_block = max(1, timing_steps // TIMING_BLOCKS)
        for _ in range(TIMING_BLOCKS):
            total = 0.0
            for _ in range(per_block):
                q, dq = robot.joint_state()
                robot.apply_torques(pd_torque(q, dq, C.NOMINAL_JOINT_POS))
                start = time.perf_counter()
                pb.stepSimulation(physicsClientId=client)
                total += time.perf_counter() - start
            step_times.append(total / per_block * 1e6)
        result["step_us"] = float(np.median(step_times))
        result["pd_loop_us"] = _block_median_us(pd_step, timing_steps)
        result["base_z_after_timing_m"] = float(robot.base_pose()[0][2])
        return result
    finally:
        pb.disconnect(client)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--stand-s", type=float, default=5.0, help="standing time after a 1 s settle (s)")
    parser.add_argument("--timing-steps", type=int, default=20000, help="steps timed per engine")
    args = parser.parse_args(argv)

    print(f"dropping SOLO12 from {C.SPAWN_HEIGHT_M} m, Kp {C.KP_NM_PER_RAD}, Kd {C.KD_NM_S_PER_RAD}")
    print(f"settle {SETTLE_S} s, stand {args.stand_s} s; dt mujoco {MUJOCO_DT_S}, pybullet {PYBULLET_DT_S} s")
    mj = measure_mujoco(args.stand_s, args.timing_steps)
    bullet = measure_pybullet(args.stand_s, args.timing_steps)

    print(f"{'':10s} {'nominal':>9s} {'mujoco':>9s} {'pybullet':>9s} {'mj-pb':>9s}")
    print(
        f"{'base_z_m':10s} {C.NOMINAL_BASE_HEIGHT_M:9.4f} {mj['base_z_m']:9.4f} {bullet['base_z_m']:9.4f} "
        f"{mj['base_z_m'] - bullet['base_z_m']:+9.4f}"
    )
    for label, i in (("roll_rad", 0), ("pitch_rad", 1)):
        a, b = mj["roll_pitch_rad"][i], bullet["roll_pitch_rad"][i]
        print(f"{label:10s} {0.0:9.4f} {a:9.4f} {b:9.4f} {a - b:+9.4f}")
    rows = zip(C.JOINT_NAMES, C.NOMINAL_JOINT_POS, mj["joint_pos_rad"], bullet["joint_pos_rad"], strict=True)
    for name, nominal, a, b in rows:
        print(f"{name:10s} {nominal:9.4f} {a:9.4f} {b:9.4f} {a - b:+9.4f}")
    print(f"contacts standing: mujoco {mj['contacts']}, pybullet {bullet['contacts']}")
    print(
        f"mj_step {mj['step_us']:.1f} us (dt {MUJOCO_DT_S} s); stepSimulation {bullet['step_us']:.1f} us, "
        f"with the PD law in Python {bullet['pd_loop_us']:.1f} us (dt {PYBULLET_DT_S} s); "
        f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores"
    )
    print(
        f"mujoco_base_z_m={mj['base_z_m']:.4f} pybullet_base_z_m={bullet['base_z_m']:.4f} "
        f"mj_step_us={mj['step_us']:.1f} pybullet_step_us={bullet['step_us']:.1f}"
    )


if __name__ == "__main__":
    main()
