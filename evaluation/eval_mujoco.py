"""`make eval-mujoco POLICY=...`: a bundle on flat ground in MuJoCo, random Table V commands.

The bundle goes through solo12_policy.bundle.load_bundle (the checks the policy node makes) and
runs on the training env's physics, observation builder and action -> target step (with the
bundle's action clip), without observation noise, pushes or friction randomisation. 10 episodes
of 20 s run side by side; each gets a seeded random (vx, vy, yaw rate) command, a new one after
10 s. Tracking errors are the mean absolute error of body vx, vy (together) and yaw rate against
the command, counted from 1 s after each command change until the episode ends or the robot
falls. Last line:
`falls=... lin_vel_err_mps=... yaw_err_radps=...`. `--ground hfield` runs the same on a level MuJoCo
heightfield with the terrain tasks' contact settings and collision geometry. `--backend warp
--device cuda` (or `cpu`, Warp's CPU device: slow) scores it on MuJoCo Warp's physics instead.
"""

import argparse
import dataclasses

import numpy as np
import torch
from solo12_policy.bundle import PolicyBundle, load_bundle

from training.backend import host_copy
from training.commands import CommandRanges
from training.env import PHYSICS_BACKENDS, Solo12Env
from training.host_device import to_host
from training.randomisation import RandomisationConfig
from training.tasks import EnvConfig, get_task

SETTLE_S = 1.0
GROUNDS = {"plane": "flat", "hfield": "level_hfield"}  # -> EnvConfig.terrain
HFIELD_COLLISION_MODEL = get_task("rough").env.collision_model  # as the terrain tasks
# On the plane every bundle is scored against the robot's own meshes, whatever it trained on, so
# figures stay comparable across bundles and sessions.
PLANE_COLLISION_MODEL = "meshes"


def evaluation_config(
    base: EnvConfig, bundle: PolicyBundle, seed: int, commands: CommandRanges, **overrides
) -> EnvConfig:
    """The training env as every evaluation runs it: the bundle's observation and action clip, no
    observation noise, pushes or friction randomisation, no turn-in-place share in the commands."""
    return dataclasses.replace(
        base,
        obs_terms=bundle.term_names,
        clip_actions=bundle.action_clip,
        obs_noise=False,
        randomisation=RandomisationConfig(enabled=False, max_push_mps=0.0),
        commands=dataclasses.replace(commands, turn_in_place_probability=0.0),
        seed=seed,
        **overrides,
    )


def evaluate(
    policy_dir: str,
    episodes: int = 10,
    episode_s: float = 20.0,
    seed: int = 0,
    nthread: int = 2,
    ground: str = "plane",
    backend: str = "mujoco",
    device: str = "cpu",
) -> dict[str, float]:
    """ground: "plane" (the flat task's floor) or "hfield" (level heightfield, terrain contacts);
    backend/device: the physics engine (EnvConfig.physics_backend, physics_device)."""
    if ground not in GROUNDS:
        raise ValueError(f"ground {ground!r}: expected one of {sorted(GROUNDS)}")
    bundle = load_bundle(policy_dir)  # a height-map policy sees the flat map of the flat terrain
    cfg = evaluation_config(
        get_task("flat").env,
        bundle,
        seed,
        CommandRanges(heading_mode_probability=0.0),
        num_envs=episodes,
        episode_length_s=episode_s,
        nthread=nthread,
        terrain=GROUNDS[ground],
        collision_model=HFIELD_COLLISION_MODEL if ground == "hfield" else PLANE_COLLISION_MODEL,
        physics_backend=backend,
        physics_device=device,
    )
    env = Solo12Env(cfg)
    steps = env.max_episode_length
    settle_steps = int(round(SETTLE_S / env.dt_s))
    fallen = np.zeros(episodes, dtype=bool)
    lin_err_sum = np.zeros(episodes)
    yaw_err_sum = np.zeros(episodes)
    counted = np.zeros(episodes)
    since_change = np.zeros(episodes, dtype=np.int64)
    # With --backend warp the env's arrays are tensors on the physics device: read host copies.
    last_cmd = np.array(to_host(env.commands.commands))
    obs = to_host(env.get_observations()["policy"])
    for _ in range(steps):
        action = bundle.act(obs)
        cmd = np.array(to_host(env.commands.commands))  # the command this step is judged against
        obs_td, _, dones, extras = env.step(torch.from_numpy(action))
        res = host_copy(env.last_step)
        done = to_host(dones).astype(bool)
        terminated = done & ~to_host(extras["time_outs"]).astype(bool)
        running = ~fallen & ~done
        since_change = np.where(np.any(cmd != last_cmd, axis=1), 0, since_change + 1)
        last_cmd = cmd
        judge = running & (since_change >= settle_steps)
        lin_err = np.mean(np.abs(cmd[:, :2] - res.base_lin_vel_local_mps[:, :2]), axis=1)
        yaw_err = np.abs(cmd[:, 2] - res.base_gyro_radps[:, 2])
        lin_err_sum += np.where(judge, lin_err, 0.0)
        yaw_err_sum += np.where(judge, yaw_err, 0.0)
        counted += judge
        fallen |= terminated
        obs = to_host(obs_td["policy"])
    env.close()
    n = np.maximum(counted.sum(), 1.0)
    return {
        "episodes": episodes,
        "falls": int(fallen.sum()),
        "lin_vel_err_mps": float(lin_err_sum.sum() / n),
        "yaw_err_radps": float(yaw_err_sum.sum() / n),
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--policy", default="policies/solo12_flat")
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--episode-s", type=float, default=20.0)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--ground",
        choices=sorted(GROUNDS),
        default="plane",
        help="plane: the flat task's floor; hfield: a level heightfield with the terrain tasks' contacts",
    )
    p.add_argument("--backend", choices=PHYSICS_BACKENDS, default="mujoco", help="physics engine")
    p.add_argument("--device", default="cpu", help="Warp's device with --backend warp (cuda, cpu)")
    args = p.parse_args()
    r = evaluate(
        args.policy,
        args.episodes,
        args.episode_s,
        args.seed,
        ground=args.ground,
        backend=args.backend,
        device=args.device,
    )
    print(f"policy={args.policy} episodes={r['episodes']} ground={args.ground} backend={args.backend}")
    lin, yaw = r["lin_vel_err_mps"], r["yaw_err_radps"]
    print(f"falls={r['falls']} lin_vel_err_mps={lin:.3f} yaw_err_radps={yaw:.3f}")


if __name__ == "__main__":
    main()
