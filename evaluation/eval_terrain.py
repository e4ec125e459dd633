"""`make eval-terrain POLICY=...`: survival and progress per terrain type on the training matrix.

Every env runs one episode (20 s) from a tile of the difficulty rows --min-row..--max-row (default
0..2, the rows training starts on; 7..9 are the hardest) of the 10 x 20 terrain matrix the terrain
tasks train on, --reps envs per tile, with the training
commands (Table V, heading mode; on trench/bridge tiles forward along the corridor the robot
faces) but no turn-in-place share, no pushes, no friction randomisation and no observation noise.
Per terrain type it counts falls (the training terminations: base contact, |roll| > 2) and the
terrain curriculum's verdict on each episode: moved up (walked over half a tile) or down (under
half the commanded way); here a fall always counts as moved down. On trench and bridge tiles it
counts the episodes that entered a corridor and that passed through it, and per type the share
of steps on the tile's own kind of ground that the classifier labels so (label_rate): the
figures the training logs under Terrain/<type>/ (training/terrain_diagnostics.py), and the share
of steps on which some foot pushes into a vertical face (stumble_rate).
A blind bundle runs too (its observation has no height map, so no label rates).
Last line: `episodes=... falls=... moved_up=... moved_down=... trench_moved_up=... bridge_moved_up=...`.
"""

import argparse

import numpy as np
import torch
from solo12_policy.bundle import load_bundle

from evaluation.eval_mujoco import evaluation_config
from training.commands import CommandRanges
from training.env import Solo12Env
from training.tasks import get_task
from training.terrain_curriculum import MatrixTerrain
from training.terrain_diagnostics import TypeTally


def evaluate(
    policy_dir: str, max_row: int = 2, reps: int = 4, episode_s: float = 20.0, seed: int = 0, min_row: int = 0
):
    """Per terrain type: counts ("episodes", "falls", "moved_up", "moved_down"; "entered", "passed"
    on trench/bridge) and label rates (terrain_diagnostics.TypeTally.rows)."""
    bundle = load_bundle(policy_dir)
    rows, cols = MatrixTerrain.ROWS, MatrixTerrain.COLS
    if not 0 <= min_row <= max_row < rows:
        raise ValueError(f"rows {min_row}..{max_row}: the matrix has rows 0..{rows - 1} (min_row <= max_row)")
    if reps < 1:
        raise ValueError(f"reps {reps}: need at least 1")
    levels, columns = np.meshgrid(np.arange(min_row, max_row + 1), np.arange(cols), indexing="ij")
    levels = np.repeat(levels.ravel(), reps)
    columns = np.repeat(columns.ravel(), reps)
    cfg = evaluation_config(
        get_task("rough").env,  # the terrain tasks' matrix, geometry and contacts
        bundle,
        seed,
        CommandRanges(),
        terrain="matrix",
        num_envs=len(levels),
        episode_length_s=episode_s,
    )
    env = Solo12Env(cfg)
    env.restart_on_tiles(levels, columns)

    n = env.num_envs
    finished = np.zeros(n, dtype=bool)
    tally = TypeTally()
    obs = env.get_observations()["policy"].numpy()
    for _ in range(env.max_episode_length):
        obs_td, _, _, _ = env.step(torch.from_numpy(bundle.act(obs)))
        done = env.finished
        if done is not None:
            first = ~finished[done.env_ids]  # each env's first episode only
            ids = done.env_ids[first]
            fell = done.fell[first]
            tally.add(
                done.types[first],
                {key: value[first] for key, value in done.figures.items()},
                done.moved_up[first] & ~fell,
                done.moved_down[first] | fell,
                fell,
            )
            finished[ids] = True
        if finished.all():
            break
        obs = obs_td["policy"].numpy()
    env.close()
    return tally.rows()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--policy", default="policies/solo12_rough")
    p.add_argument("--min-row", type=int, default=0, help="first difficulty row (0-based) to start on")
    p.add_argument("--max-row", type=int, default=2, help="last difficulty row (0-based) to start on")
    p.add_argument("--reps", type=int, default=4, help="episodes per tile")
    p.add_argument("--episode-s", type=float, default=20.0)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    last_row = MatrixTerrain.ROWS - 1
    if not 0 <= args.min_row <= args.max_row <= last_row:
        p.error(f"--min-row {args.min_row} --max-row {args.max_row}: need 0 <= min <= max <= {last_row}")
    per_type = evaluate(args.policy, args.max_row, args.reps, args.episode_s, args.seed, args.min_row)
    rows = f"{args.min_row}..{args.max_row}"
    print(f"policy={args.policy} rows={rows} reps={args.reps} episode_s={args.episode_s:g}")
    for kind, c in per_type.items():
        line = (
            f"  {kind:<18} episodes={c['episodes']:3d} falls={c['falls']:3d} "
            f"moved_up={c['moved_up']:3d} moved_down={c['moved_down']:3d}"
        )
        if "entered" in c:
            line += f" entered={c['entered']:3d} passed={c['passed']:3d}"
        line += f" label_rate={c['label_rate']:.2f} stumble_rate={c['stumble_rate']:.4f}"
        print(line)
    keys = ("episodes", "falls", "moved_up", "moved_down")
    total = {key: sum(c[key] for c in per_type.values()) for key in keys}
    narrow = " ".join(
        f"{kind}_moved_up={per_type[kind]['moved_up']}" for kind in ("trench", "bridge") if kind in per_type
    )
    print(
        f"episodes={total['episodes']} falls={total['falls']} "
        f"moved_up={total['moved_up']} moved_down={total['moved_down']} {narrow}"
    )


if __name__ == "__main__":
    main()
