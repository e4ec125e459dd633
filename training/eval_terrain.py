"""`make eval-terrain POLICY=...`: survival and progress per terrain type on the training matrix.

Every env runs one episode (20 s) from a tile of the first difficulty rows (0..--max-row) of the
10 x 20 terrain matrix the terrain tasks train on, --reps envs per tile, with the training
commands (Table V, heading mode, 45-degree headings on trench/bridge tiles) but no turn-in-place
share, no pushes, no friction randomisation and no observation noise. Per terrain type it counts
falls (the training terminations: base contact, |roll| > 2) and the terrain curriculum's
verdict on each episode: moved up (walked over half a tile) or down (under half the commanded
way); here a fall always counts as moved down. A blind bundle runs too (its observation has no
height map). Last line: `episodes=... falls=... moved_up=... moved_down=...`.
"""

import argparse
from collections import defaultdict

import numpy as np
import torch
from solo12_policy.bundle import load_bundle

from training.commands import CommandRanges
from training.env import Solo12Env
from training.eval_mujoco import evaluation_config
from training.tasks import get_task
from training.terrain_curriculum import MatrixTerrain


def evaluate(policy_dir: str, max_row: int = 2, reps: int = 4, episode_s: float = 20.0, seed: int = 0):
    """Per terrain type: {"episodes", "falls", "moved_up", "moved_down"} counts."""
    bundle = load_bundle(policy_dir)
    rows, cols = MatrixTerrain.ROWS, MatrixTerrain.COLS
    if not 0 <= max_row < rows:
        raise ValueError(f"max_row {max_row}: the matrix has rows 0..{rows - 1}")
    if reps < 1:
        raise ValueError(f"reps {reps}: need at least 1")
    levels, columns = np.meshgrid(np.arange(max_row + 1), np.arange(cols), indexing="ij")
    levels = np.repeat(levels.ravel(), reps)
    columns = np.repeat(columns.ravel(), reps)
    cfg = evaluation_config(
        get_task("rough").env,  # the terrain tasks' matrix, geometry and contacts
        bundle.term_names,
        seed,
        CommandRanges(),
        terrain="matrix",
        num_envs=len(levels),
        episode_length_s=episode_s,
    )
    env = Solo12Env(cfg)
    env.restart_on_tiles(levels, columns)
    types = env.terrain.matrix.tile_types[levels, columns]

    n = env.num_envs
    finished = np.zeros(n, dtype=bool)
    fell = np.zeros(n, dtype=bool)
    moved_up = np.zeros(n, dtype=bool)
    moved_down = np.zeros(n, dtype=bool)
    spawn_xy = env.curriculum.spawn_xy_m.copy()
    obs = env.get_observations()["policy"].numpy()
    for _ in range(env.max_episode_length):
        xy_before = env.last_step.qpos[:, :2].copy()  # a finished env is reset inside step()
        cmd_before = env.commands.commands.copy()
        obs_td, _, dones, extras = env.step(torch.from_numpy(bundle.act(obs)))
        done = dones.numpy().astype(bool) & ~finished
        if done.any():
            ids = np.nonzero(done)[0]
            terminated = ~extras["time_outs"].numpy().astype(bool)[ids]
            up, down = env.curriculum.verdicts(spawn_xy[ids], xy_before[ids], cmd_before[ids])
            fell[ids] = terminated
            moved_up[ids] = up & ~terminated
            moved_down[ids] = down | terminated
            finished |= done
        if finished.all():
            break
        obs = obs_td["policy"].numpy()
    env.close()

    per_type: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))
    for i, kind in enumerate(types):
        counts = per_type[str(kind)]
        counts["episodes"] += 1
        counts["falls"] += int(fell[i])
        counts["moved_up"] += int(moved_up[i])
        counts["moved_down"] += int(moved_down[i])
    return {kind: dict(counts) for kind, counts in per_type.items()}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--policy", default="policies/solo12_rough")
    p.add_argument("--max-row", type=int, default=2, help="last difficulty row (0-based) to start on")
    p.add_argument("--reps", type=int, default=4, help="episodes per tile")
    p.add_argument("--episode-s", type=float, default=20.0)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    per_type = evaluate(args.policy, args.max_row, args.reps, args.episode_s, args.seed)
    print(f"policy={args.policy} rows=0..{args.max_row} reps={args.reps} episode_s={args.episode_s:g}")
    total = defaultdict(int)
    for kind in sorted(per_type):
        c = per_type[kind]
        print(
            f"  {kind:<18} episodes={c['episodes']:3d} falls={c['falls']:3d} "
            f"moved_up={c['moved_up']:3d} moved_down={c['moved_down']:3d}"
        )
        for key, value in c.items():
            total[key] += value
    print(
        f"episodes={total['episodes']} falls={total['falls']} "
        f"moved_up={total['moved_up']} moved_down={total['moved_down']}"
    )


if __name__ == "__main__":
    main()
