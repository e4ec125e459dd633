"""`make train TASK=...`: PPO (rsl_rl OnPolicyRunner) on the SOLO12 env, then export a policy bundle.

    python -m training.train --task flat [--iterations N] [--envs N] [--resume logs/.../model_X.pt]
    python -m training.train --task flat --backend warp --device cuda --envs 4096   # one GPU
    torchrun --nproc-per-node G -m training.train --task flat --backend warp --device cuda  # G GPUs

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
import math
import time
from pathlib import Path

import torch
from rsl_rl.runners import OnPolicyRunner
from tqdm import tqdm

from training.distributed import (
    SINGLE_PROCESS,
    Ranks,
    check_device,
    gather_states,
    own_state,
    rank_device,
    ranks_from_environment,
)
from training.env import PHYSICS_BACKENDS, Solo12Env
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
    device: str = "cpu",
) -> OnPolicyRunner:
    """rsl_rl's OnPolicyRunner with PPO on `device` (the env's tensors stay on the host; the runner
    moves them); update_threads: torch threads inside the PPO update only (the physics threads
    are idle then), None keeps the process setting."""
    cfg = copy.deepcopy(task.ppo)
    if save_interval is not None:
        cfg["save_interval"] = save_interval
    cfg["run_name"] = task.name
    runner = OnPolicyRunner(env, cfg, str(log_dir) if log_dir else None, device=device)
    if update_threads is not None:
        runner.alg.update = _with_torch_threads(runner.alg.update, update_threads)
    return runner


def update_threads_for(requested: int | None, rollout_threads: int, device: str) -> int | None:
    """Torch threads for the PPO update: `requested`, else on the CPU as many as the physics had.
    The rollout threads sit idle while PPO learns, and over a 6144-sample minibatch two threads
    are ~1.8x faster than one (`make bench-train`, 2026-12-22: update 2.23 -> 1.44 s flat,
    5.39 -> 3.27 s adaptive). Collection stays on one torch thread (see `train`). On a GPU:
    None, the process setting."""
    if requested is not None:
        return requested
    return rollout_threads if device == "cpu" else None


def with_desired_kl(ppo: dict, desired_kl: float) -> dict:
    """The PPO config with another KL target for rsl_rl's adaptive learning rate. A lower target
    takes smaller policy steps: a late phase of a long run, where the course scores of exports 150
    iterations apart swung by up to 60 points (training/README.md), can resume with one."""
    if ppo["algorithm"].get("schedule") != "adaptive":
        raise ValueError("--desired-kl needs the adaptive learning-rate schedule")
    if not (desired_kl > 0.0 and math.isfinite(desired_kl)):
        raise ValueError(f"--desired-kl must be a positive number, got {desired_kl}")
    cfg = copy.deepcopy(ppo)
    cfg["algorithm"]["desired_kl"] = desired_kl
    return cfg


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1 (torch fails at the first update on 0 threads)."""
    value = int(text)  # a ValueError is argparse's own "invalid positive_int value: ..."
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def positive_float(text: str) -> float:
    """argparse type: a finite number > 0 (e.g. a KL target)."""
    value = float(text)  # a ValueError is argparse's own "invalid positive_float value: ..."
    if not (value > 0.0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return value


def add_update_threads_argument(parser: argparse.ArgumentParser) -> None:
    """--update-threads, the same in train and bench_train."""
    parser.add_argument(
        "--update-threads",
        type=positive_int,
        default=None,
        help="torch threads in the PPO update only (default: --threads on the CPU, unchanged on a GPU)",
    )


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


def _rank_state(env: Solo12Env, device: str) -> dict:
    """This process's part of a checkpoint besides PPO's: env (curriculum tiles, RNG), torch RNGs."""
    state = {"env_state": env.state_dict(), "torch_rng_state": torch.get_rng_state()}
    if device.startswith("cuda"):
        state["cuda_rng_state"] = torch.cuda.get_rng_state(device)
    return state


def _restore_rank_state(env: Solo12Env, state: dict, device: str) -> int:
    moved = env.load_state_dict(state["env_state"])
    # RNG states are CPU byte tensors, wherever map_location put the checkpoint's tensors.
    torch.set_rng_state(state["torch_rng_state"].cpu())
    if device.startswith("cuda") and "cuda_rng_state" in state:
        torch.cuda.set_rng_state(state["cuda_rng_state"].cpu(), device)
    return moved


def install_checkpoint_state(runner: OnPolicyRunner, env: Solo12Env, ranks: Ranks = SINGLE_PROCESS) -> None:
    """Every checkpoint the runner writes also holds the env's state (curriculum tiles, RNGs); under
    torchrun every rank's, gathered after the log of each iteration rank 0 saves at."""
    original_save = runner.save
    gathered: dict[str, list[dict]] = {}
    if ranks.distributed:
        original_log = runner.logger.log
        save_every = int(runner.cfg["save_interval"])

        def log(it: int, **kw) -> None:
            original_log(it=it, **kw)
            if it % save_every == 0 or it == kw["total_it"] - 1:  # the runner's save iterations
                gathered["rank_states"] = gather_states(_rank_state(env, runner.device), ranks)

        runner.logger.log = log

    def save(path: str, infos: dict | None = None) -> None:
        infos = dict(infos or {})
        infos.update(_rank_state(env, runner.device))
        if ranks.distributed:
            infos["rank_states"] = gathered["rank_states"]
        original_save(path, infos)

    runner.save = save


def resume_from(
    runner: OnPolicyRunner, env: Solo12Env, checkpoint: str, ranks: Ranks = SINGLE_PROCESS
) -> None:
    """PPO state from the checkpoint, and the env's curriculum and RNGs where it has them (under
    torchrun this rank's)."""
    infos = runner.load(checkpoint, map_location=runner.device) or {}
    state = infos
    if ranks.distributed and "rank_states" in infos:
        state, note = own_state(infos["rank_states"], ranks)
        if note:
            print(f"{checkpoint}: {note}")
    elif ranks.distributed and "env_state" in infos:
        print(f"{checkpoint}: from one process: rank {ranks.rank} continues its curriculum")
    if "env_state" in state:
        moved = _restore_rank_state(env, state, runner.device)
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
    backend: str = "mujoco",
    device: str = "cpu",
    update_threads: int | None = None,
    desired_kl: float | None = None,
) -> tuple[Path, int, float]:
    # One torch thread: on this shared 2-core machine a 2-thread torch matmul waits at OpenMP
    # barriers and runs ~10x slower than one thread (measured 2.5 ms vs 0.22 ms for 1536x48x128).
    torch.set_num_threads(torch_threads)
    ranks = ranks_from_environment()
    device = rank_device(device, ranks)
    check_device(device)
    overrides = {"nthread": threads, "physics_backend": backend}
    if backend == "warp":
        overrides["physics_device"] = device
    if num_envs is not None:
        overrides["num_envs"] = num_envs
    if seed is not None:
        overrides["seed"] = seed
    if full_penalties:  # e.g. after a warm start from a policy that already met the full penalties
        overrides["penalty_curriculum"] = PenaltyCurriculum(start_iteration=0, ramp_iterations=0)
    task = get_task(task_name, **overrides)
    if desired_kl is not None:
        task = dataclasses.replace(task, ppo=with_desired_kl(task.ppo, desired_kl))
    if ranks.distributed:  # each rank its own envs, terrain and commands
        task = dataclasses.replace(task, env=dataclasses.replace(task.env, seed=task.env.seed + ranks.rank))
    torch.manual_seed(task.env.seed)
    iterations = task.iterations if iterations is None else iterations
    start = time.time()
    commit_at_start = git_commit()  # the code that trains, not what HEAD is by the end
    log_dir = log_root / task.name / time.strftime("%Y%m%d-%H%M%S")
    env = Solo12Env(task.env)
    update_threads = update_threads_for(update_threads, threads, device)
    with contextlib.redirect_stdout(io.StringIO()):  # rsl_rl prints the model architecture
        runner = make_runner(task, env, log_dir, save_interval, update_threads=update_threads, device=device)
    if resume and init_from:
        raise ValueError("--resume continues a run of this task; --init-from starts a new one: pick one")
    install_checkpoint_state(runner, env, ranks)
    if init_from:
        warm_start(runner, init_from)
    if resume:
        resume_from(runner, env, resume, ranks)
    start_it = runner.current_learning_iteration
    quiet = quiet or ranks.rank != 0  # one progress bar and one bundle: rank 0's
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
        "physics_backend": task.env.physics_backend,
        "device": device,
        "world_size": ranks.world_size,
        "update_threads": update_threads,
        "wall_min_this_run": round((time.time() - start) / 60.0, 2),
        "log_dir": str(log_dir.relative_to(REPO_ROOT)) if log_dir.is_relative_to(REPO_ROOT) else str(log_dir),
        "config": {"env": _jsonable(task.env), "ppo": _jsonable(task.ppo), "description": task.description},
    }
    env.close()
    if ranks.rank != 0:  # the ranks share one policy: rank 0 exports it
        return out_dir, done_iterations, (time.time() - start) / 60.0
    path = export_actor(runner.alg.get_policy(), out_dir, task.env, info)
    (log_dir / "bundle_info.json").parent.mkdir(parents=True, exist_ok=True)
    (log_dir / "bundle_info.json").write_text(json.dumps({"bundle": str(path)}, indent=2))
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
    add_update_threads_argument(p)
    p.add_argument(
        "--init-from",
        type=Path,
        default=None,
        help="checkpoint on fewer observation terms (e.g. the flat task's) to widen and start from",
    )
    p.add_argument("--full-penalties", action="store_true", help="penalty factor 1 from iteration 0")
    p.add_argument(
        "--desired-kl",
        type=positive_float,
        default=None,
        help="KL target of the adaptive learning rate (default: the task's, 0.01); lower: smaller steps",
    )
    p.add_argument(
        "--backend",
        default="mujoco",
        choices=PHYSICS_BACKENDS,
        help="physics: mujoco (CPU, the default) or warp (MuJoCo Warp on --device)",
    )
    p.add_argument(
        "--device",
        default="cpu",
        help="torch device of PPO, and Warp's device with --backend warp (cpu, cuda, cuda:1; "
        "under torchrun each rank takes cuda:LOCAL_RANK)",
    )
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
        backend=args.backend,
        device=args.device,
        update_threads=args.update_threads,
        desired_kl=args.desired_kl,
    )
    if ranks_from_environment().rank != 0:
        return
    print(f"policy={path} iterations={its} wall_min={wall:.1f}")


if __name__ == "__main__":
    main()
