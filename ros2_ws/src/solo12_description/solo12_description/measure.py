"""Sim-to-sim gap and step cost of the standing SOLO12, MuJoCo vs PyBullet.

    python -m solo12_description.measure [--stand-s 5] [--timing-steps 20000]
    python -m solo12_description.measure --widths      # make measure-widths

Drops the robot from SPAWN_HEIGHT_M with the nominal pose as PD target and the
policy's gains (MuJoCo: its position actuators at a 5 ms step; PyBullet:
pd_law.pd_torque applied as torques every 1 ms step), lets it settle for 1 s
and stand for --stand-s, then prints the settled base height and the 12 joint
angles side by side, and the cost of one physics step while standing. The last
line is `mujoco_base_z_m=... pybullet_base_z_m=... mj_step_us=... pybullet_step_us=...`.
Step times are medians over blocks of steps on the wall clock, so a busy
machine shows in them; the load average is printed alongside.

--widths measures instead what fits a SOLO12 (the evaluation courses' narrow passages): the
lateral extents of the collision geoms of both MuJoCo collision models, from the geoms'
exact shapes (box corners, capsule ends, mesh vertices) at the joint angles set, with HAA
swept over its range. MuJoCo rather than PyBullet's getAABB: an AABB of a tilted thigh mesh
or capsule is wider than the part, and PyBullet pads AABBs by its contact margin. The last
line is `base_width_m=... thighs_min_apart_m=... thighs_min_haa_rad=... legs_haa0_apart_m=...
shanks_nominal_apart_m=... stance_feet_apart_m=... mesh_base_width_m=... mesh_thighs_min_apart_m=...`
(primitives model, the one training and the MuJoCo evaluation load; mesh_: the URDF meshes).
"""

from __future__ import annotations

import argparse
import os
import time

import mujoco
import numpy as np

from solo12_description import constants as C
from solo12_description import mujoco_model
from solo12_description.orientation import roll_pitch_yaw
from solo12_description.pd_law import pd_torque

SETTLE_S = 1.0
MUJOCO_DT_S = 0.005
PYBULLET_DT_S = 0.001
TIMING_BLOCKS = 10


def _roll_pitch(quat_xyzw: np.ndarray) -> tuple[float, float]:
    roll, pitch, _ = roll_pitch_yaw(quat_xyzw, "xyzw")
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
    # Imported here: pybullet prints its build time to C stdout on import, which would land after
    # the --widths report's key=value line when stdout is a pipe.
    import pybullet as pb

    from solo12_description import pybullet_model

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


# --- widths: what fits a SOLO12 ------------------------------------------------------------------

WIDTH_HAA_STEP_RAD = 0.01


def _geom_y_extent(model: mujoco.MjModel, data: mujoco.MjData, geom: int) -> tuple[float, float]:
    """(min, max) world y of one collision geom at data's kinematics."""
    kind, size = model.geom_type[geom], model.geom_size[geom]
    pos, rot = data.geom_xpos[geom], data.geom_xmat[geom].reshape(3, 3)
    G = mujoco.mjtGeom
    if kind == G.mjGEOM_SPHERE:
        return pos[1] - size[0], pos[1] + size[0]
    if kind == G.mjGEOM_CAPSULE:
        ends_y = pos[1] + np.array([1.0, -1.0]) * rot[1, 2] * size[1]
        return ends_y.min() - size[0], ends_y.max() + size[0]
    if kind == G.mjGEOM_BOX:
        corners = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)]) * size[:3]
        ys = pos[1] + corners @ rot[1]
        return ys.min(), ys.max()
    if kind == G.mjGEOM_MESH:  # the vertices span the convex hull MuJoCo collides with
        mesh = model.geom_dataid[geom]
        start = model.mesh_vertadr[mesh]
        ys = pos[1] + model.mesh_vert[start : start + model.mesh_vertnum[mesh]] @ rot[1]
        return ys.min(), ys.max()
    raise ValueError(f"geom {geom}: no lateral extent for geom type {kind}")


def _part(body_name: str) -> str:
    for suffix, part in (("_UPPER_LEG", "thigh"), ("_LOWER_LEG", "shank"), ("_FOOT", "foot")):
        if body_name.endswith(suffix):
            return part
    return "shoulder" if body_name.endswith("_SHOULDER") else "base"


def measure_widths(collision_model: str) -> dict:
    """Lateral extents (m) of the SOLO12's collision geoms in MuJoCo, base frame = world frame.

    HAA of every leg is swept over its joint range, HFE and KFE stay nominal. For each part
    (thigh, shank, foot) and side the outer face is the largest |y|; "apart" is left outer face
    + right outer face. The narrowest figures are minima over the sweep while the legs stay
    clear of each other (every leg geom on its own side of the body's midline): turned in
    further, the left and right legs would pass through each other.
    """
    model = mujoco_model.build_model(floor=False, collision_model=collision_model)
    data = mujoco.MjData(model)
    mujoco_model.reset_to_home(model, data)
    geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] != 0]
    body = {g: model.body(model.geom_bodyid[g]).name for g in geoms}
    haa = [model.jnt_qposadr[model.joint(f"{leg}_HAA").id] for leg in C.LEGS]
    lower, upper = C.JOINT_LOWER_LIMITS[0], C.JOINT_UPPER_LIMITS[0]

    def extents(left_haa_rad: float) -> dict:
        """Outer and inner |y| per part at HAA left_haa_rad (the right legs mirrored)."""
        for leg, adr in zip(C.LEGS, haa, strict=True):
            data.qpos[adr] = left_haa_rad if leg in ("FL", "HL") else -left_haa_rad
        mujoco.mj_kinematics(model, data)
        out: dict[str, float] = {}
        inner = np.inf
        for g in geoms:
            lo, hi = _geom_y_extent(model, data, g)
            part = _part(body[g])
            if part == "base":
                out["base"] = hi - lo
                continue
            left = body[g][:2] in ("FL", "HL")
            outer, near = (hi, lo) if left else (-lo, -hi)
            out[part] = max(out.get(part, -np.inf), outer)
            if part != "shoulder":
                inner = min(inner, near)
        out["legs"] = max(out["thigh"], out["shank"], out["foot"], out["shoulder"])
        out["inner"] = inner
        return out

    nominal = extents(float(C.NOMINAL_JOINT_POS[0]))
    vertical = extents(0.0)
    sweep = np.arange(lower, upper + 1e-9, WIDTH_HAA_STEP_RAD)
    table = [(q, extents(float(q))) for q in sweep]
    clear = [(q, e) for q, e in table if e["inner"] > 0.0]
    q_thigh, e_thigh = min(clear, key=lambda item: item[1]["thigh"])
    q_legs, e_legs = min(clear, key=lambda item: item[1]["legs"])
    # Feet at the nominal pose (kinematics, no load): centre-to-centre and outer edges.
    for leg, adr in zip(C.LEGS, haa, strict=True):
        data.qpos[adr] = C.NOMINAL_JOINT_POS[C.JOINT_NAMES.index(f"{leg}_HAA")]
    mujoco.mj_kinematics(model, data)
    feet_y = np.array([data.site_xpos[model.site(f).id][1] for f in C.FOOT_NAMES])
    left_y, right_y = feet_y[[0, 2]].mean(), feet_y[[1, 3]].mean()
    return {
        "collision_model": collision_model,
        "base_width_m": nominal["base"],
        "thighs_min_apart_m": 2 * e_thigh["thigh"],
        "thighs_min_haa_rad": float(q_thigh),
        "robot_min_width_m": 2 * e_legs["legs"],
        "haa_clear_range_rad": (float(clear[0][0]), float(clear[-1][0])),
        "haa0": {part: 2 * vertical[part] for part in ("thigh", "shank", "foot", "legs")},
        "nominal": {part: 2 * nominal[part] for part in ("thigh", "shank", "foot", "legs")},
        "stance_feet_apart_m": float(left_y - right_y),
        "stance_feet_outer_m": float(left_y - right_y + 2 * C.FOOT_RADIUS_M),
    }


def print_widths() -> None:
    """The --widths report; last line key=value (primitives, then mesh_ for the meshes model)."""
    results = [measure_widths("primitives"), measure_widths("meshes")]
    print("SOLO12 lateral widths (m), MuJoCo collision geoms; HAA swept, HFE/KFE nominal")
    print("primitives: the model training and the MuJoCo evaluation collide with (shank capsule as")
    print("PyBullet's); meshes: the URDF meshes (PyBullet's base, shoulders and thighs; its shanks are")
    print("the primitives' capsule)")
    for r in results:
        lo, hi = r["haa_clear_range_rad"]
        print(f"[{r['collision_model']}]")
        print(f"  base collision box width         {r['base_width_m']:.3f}")
        print(
            f"  thighs' outer faces, narrowest   {r['thighs_min_apart_m']:.3f} at HAA "
            f"{r['thighs_min_haa_rad']:+.2f} rad (legs clear of each other for HAA in "
            f"[{lo:+.2f}, {hi:+.2f}])"
        )
        print(f"  whole robot, narrowest           {r['robot_min_width_m']:.3f}")
        for label, key in (("HAA 0 (legs under the hips)", "haa0"), ("nominal pose", "nominal")):
            e = r[key]
            print(
                f"  {label:32s} thighs {e['thigh']:.3f} shanks {e['shank']:.3f} feet {e['foot']:.3f}"
                f" legs {e['legs']:.3f}"
            )
        print(
            f"  standing feet (nominal pose)     {r['stance_feet_apart_m']:.3f} centre to centre,"
            f" {r['stance_feet_outer_m']:.3f} outer edges"
        )
    p, m = results
    print(
        f"base_width_m={p['base_width_m']:.3f} thighs_min_apart_m={p['thighs_min_apart_m']:.3f} "
        f"thighs_min_haa_rad={p['thighs_min_haa_rad']:.2f} legs_haa0_apart_m={p['haa0']['legs']:.3f} "
        f"shanks_nominal_apart_m={p['nominal']['shank']:.3f} "
        f"stance_feet_apart_m={p['stance_feet_apart_m']:.3f} "
        f"mesh_base_width_m={m['base_width_m']:.3f} mesh_thighs_min_apart_m={m['thighs_min_apart_m']:.3f}"
    )


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--stand-s", type=float, default=5.0, help="standing time after a 1 s settle (s)")
    parser.add_argument("--timing-steps", type=int, default=20000, help="steps timed per engine")
    parser.add_argument(
        "--widths", action="store_true", help="print what fits a SOLO12 (lateral widths) instead"
    )
    args = parser.parse_args(argv)
    if args.widths:
        print_widths()
        return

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
