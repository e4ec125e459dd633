"""`make train TASK=...`: PPO (rsl_rl OnPolicyRunner) on the SOLO12 env, then export a policy bundle.

    python -m training.train --task flat [--iterations N] [--envs N] [--resume logs/.../model_X.pt]

TensorBoard logs and checkpoints go to logs/<task>/<time>/ (gitignored); the bundle to
policies/solo12_<task>/. A tqdm bar replaces rsl_rl's per-iteration console dump (the same
figures go to TensorBoard). Last line: `policy=PATH iterations=N wall_min=M`.
"""

import argparse
import contextlib
import copy
import dataclasses
import io
import json
import time
from pathlib import Path

import torch
from rsl_rl.runners import OnPolicyRunner
from tqdm import tqdm

from training.env import Solo12Env
from training.export import REPO_ROOT, export_actor, git_commit
from training.rewards import PenaltyCurriculum
from training.tasks import TASKS, TaskConfig, get_task
from training.warm_start import warm_start


def _jsonable(obj):
    if dataclasses.is_dataclass(obj):
        return {k: _jsonable(v) for k, v in dataclasses.asdict(obj).items()}
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, float | int | str | bool) or obj is None:
        return obj
    return str(obj)


def make_runner(
    task: TaskConfig,
    env: Solo12Env,
    log_dir: Path | None,
    save_interval: int | None,
    update_threads: int | None = None,
) -> OnPolicyRunner:
    """rsl_rl's OnPolicyRunner on the CPU; update_threads: torch threads inside the PPO update only
    (the physics threads are idle then), None keeps the process setting."""
    cfg = copy.deepcopy(task.ppo)
    if save_interval is not None:
        cfg["save_interval"] = save_interval
    cfg["run_name"] = task.name
    runner = OnPolicyRunner(env, cfg, str(log_dir) if log_dir else None, device="cpu")
    if update_threads is not None:
        runner.alg.update = _with_torch_threads(runner.alg.update, update_threads)
    return runner


def _with_torch_threads(fn, threads: int):
    def call(*args, **kwargs):
        before = torch.get_num_threads()
        torch.set_num_threads(threads)
        try:
            return fn(*args, **kwargs)
        finally:
            torch.set_num_threads(before)

    return call


def install_progress_hooks(runner: OnPolicyRunner, env: Solo12Env, bar: tqdm) -> None:
    """Per-iteration hook: penalty curriculum iteration, tqdm bar, quiet rsl_rl console log."""
    original_log = runner.logger.log

    def log(it: int, **kw) -> None:
        with contextlib.redirect_stdout(io.StringIO()):
            original_log(it=it, **kw)
        env.set_iteration(it + 1)
        lg = runner.logger
        post = {"fps": int(lg.tot_timesteps / max(lg.tot_time, 1e-9))}
        if len(lg.rewbuffer):
            post["rew"] = round(sum(lg.rewbuffer) / len(lg.rewbuffer), 2)
            post["len"] = int(sum(lg.lenbuffer) / len(lg.lenbuffer))
        bar.set_postfix(post, refresh=False)
        bar.update(1)

    runner.logger.log = log


def install_checkpoint_state(runner: OnPolicyRunner, env: Solo12Env) -> None:
    """Every checkpoint the runner writes also holds the env's state (curriculum tiles, RNGs)."""
    original_save = runner.save

    def save(path: str, infos: dict | None = None) -> None:
        infos = dict(infos or {})
        infos["env_state"] = env.state_dict()
        infos["torch_rng_state"] = torch.get_rng_state()
        original_save(path, infos)

    runner.save = save


def resume_from(runner: OnPolicyRunner, env: Solo12Env, checkpoint: str) -> None:
    """PPO state from the checkpoint, and the env's curriculum and RNGs where it has them."""
    infos = runner.load(checkpoint) or {}
    if "env_state" in infos:
        moved = env.load_state_dict(infos["env_state"])
        torch.set_rng_state(infos["torch_rng_state"])
        if moved:
            print(f"{checkpoint}: {moved} envs moved to another terrain type for this task's env shares")
    else:
        print(f"{checkpoint}: no curriculum state (written before it was saved); envs start on rows 0-5")
    env.set_iteration(runner.current_learning_iteration + 1)
    runner.current_learning_iteration += 1


def train(
    task_name: str,
    iterations: int | None = None,
    num_envs: int | None = None,
    resume: str | None = None,
    out_dir: Path | None = None,
    log_root: Path = REPO_ROOT / "logs",
    save_interval: int | None = None,
    seed: int | None = None,
    threads: int = 2,
    quiet: bool = False,
    torch_threads: int = 1,
    init_from: Path | None = None,
    full_penalties: bool = False,
) -> tuple[Path, int, float]:
    # One torch thread: on this shared 2-core machine a 2-thread torch matmul waits at OpenMP
    # barriers and runs ~10x slower than one thread (measured 2.5 ms vs 0.22 ms for 1536x48x128).
    torch.set_num_threads(torch_threads)
    overrides = {"nthread": threads}
    if num_envs is not None:
        overrides["num_envs"] = num_envs
    if seed is not None:
        overrides["seed"] = seed
    if full_penalties:  # e.g. after a warm start from a policy that already met the full penalties
        overrides["penalty_curriculum"] = PenaltyCurriculum(start_iteration=0, ramp_iterations=0)
    task = get_task(task_name, **overrides)
    torch.manual_seed(task.env.seed)
    iterations = task.iterations if iterations is None else iterations
    start = time.time()
    commit_at_start = git_commit()  # the code that trains, not what HEAD is by the end
    log_dir = log_root / task.name / time.strftime("%Y%m%d-%H%M%S")
    env = Solo12Env(task.env)
    with contextlib.redirect_stdout(io.StringIO()):  # rsl_rl prints the model architecture
        runner = make_runner(task, env, log_dir, save_interval)
    if resume and init_from:
        raise ValueError("--resume continues a run of this task; --init-from starts a new one: pick one")
    install_checkpoint_state(runner, env)
    if init_from:
        warm_start(runner, init_from)
    if resume:
        resume_from(runner, env, resume)
    start_it = runner.current_learning_iteration
    with tqdm(total=iterations, desc=f"train {task.name}", disable=quiet, mininterval=2.0) as bar:
        install_progress_hooks(runner, env, bar)
        # Random first episode lengths on a resume too: every env starts anew there, and the
        # curriculum judges an episode by the time it lasted (Solo12Env._lived_steps).
        runner.learn(iterations, init_at_random_ep_len=True)
    done_iterations = start_it + iterations  # completed learning iterations, resumed ones included
    out_dir = out_dir or (REPO_ROOT / "policies" / f"solo12_{task.name}")
    info = {
        "task": task.name,
        "commit": commit_at_start,
        "iterations": done_iterations,
        "iterations_this_run": done_iterations - start_it,
        "resumed_from": resume,
        "initialised_from": str(init_from) if init_from else None,
        "num_envs": task.env.num_envs,
        "wall_min_this_run": round((time.time() - start) / 60.0, 2),
        "log_dir": str(log_dir.relative_to(REPO_ROOT)) if log_dir.is_relative_to(REPO_ROOT) else str(log_dir),
        "config": {"env": _jsonable(task.env), "ppo": _jsonable(task.ppo), "description": task.description},
    }
    path = export_actor(runner.alg.get_policy(), out_dir, task.env, info)
    (log_dir / "bundle_info.json").parent.mkdir(parents=True, exist_ok=True)
    (log_dir / "bundle_info.json").write_text(json.dumps({"bundle": str(path)}, indent=2))
    env.close()
    return path, done_iterations, (time.time() - start) / 60.0


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--task", default="flat", choices=sorted(TASKS))
    p.add_argument("--iterations", type=int, default=None, help="learning iterations (default: the task's)")
    p.add_argument("--envs", type=int, default=None, help="parallel envs (default: the task's)")
    p.add_argument("--resume", default=None, help="checkpoint model_X.pt to continue from")
    p.add_argument("--out", type=Path, default=None, help="bundle directory (default policies/solo12_<task>)")
    p.add_argument("--log-root", type=Path, default=REPO_ROOT / "logs")
    p.add_argument("--save-interval", type=int, default=None, help="checkpoint every N iterations")
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--threads", type=int, default=2, help="MuJoCo rollout threads")
    p.add_argument("--torch-threads", type=int, default=1, help="torch intra-op threads")
    p.add_argument(
        "--init-from",
        type=Path,
        default=None,
        help="checkpoint on fewer observation terms (e.g. the flat task's) to widen and start from",
    )
    p.add_argument("--full-penalties", action="store_true", help="penalty factor 1 from iteration 0")
    args = p.parse_args()
    path, its, wall = train(
        args.task,
        args.iterations,
        args.envs,
        args.resume,
        args.out,
        args.log_root,
        args.save_interval,
        args.seed,
        args.threads,
        torch_threads=args.torch_threads,
        init_from=args.init_from,
        full_penalties=args.full_penalties,
    )
    print(f"policy={path} iterations={its} wall_min={wall:.1f}")


if __name__ == "__main__":
    main()
