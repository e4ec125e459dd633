"""`make bench-train`: env collection and end-to-end PPO throughput of the flat task, 1024 envs.

    make bench-train                                                # CPU MuJoCo, PPO on the CPU
    make bench-train ARGS="--backend warp --device cuda --envs 4096"  # MuJoCo Warp and PPO on a GPU

Collection = env.step with the policy's actions (inference included), as in the runner's rollout.
End-to-end = OnPolicyRunner.learn iterations (collection + GAE + PPO update), after one warm-up
iteration. Prints where the time goes (physics, env bookkeeping, policy, update), then
`envs=... collect_steps_per_s=... train_steps_per_s=...`.
"""

import argparse
import contextlib
import io
import time

import torch
from solo12_description import mujoco_model

from training.distributed import check_device
from training.env import PHYSICS_BACKENDS, Solo12Env
from training.tasks import PPO_PAPER, get_task
from training.train import add_update_threads_argument, make_runner, update_threads_for


def cuda_device(device) -> str | None:
    """`device` as a string if it is a CUDA device (whose work a timer must wait for), else None."""
    return str(device) if device is not None and str(device).startswith("cuda") else None


class _TimedBackend:
    """Wraps the env's backend to time the physics inside env.step. On a GPU the step is only
    enqueued: the wrapper waits for it (which a training step does not, there the host enqueues
    the bookkeeping while the physics runs, so the figures here are an upper bound)."""

    def __init__(self, backend) -> None:
        self.backend = backend
        self.seconds = 0.0
        self._cuda = cuda_device(getattr(backend, "torch_device", None))

    def __getattr__(self, name):
        return getattr(self.backend, name)

    def step(self, targets):
        t = time.perf_counter()
        out = self.backend.step(targets)
        if self._cuda:
            torch.cuda.synchronize(self._cuda)
        self.seconds += time.perf_counter() - t
        return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--envs", type=int, default=1024)
    p.add_argument("--threads", type=int, default=2, help="MuJoCo rollout threads")
    p.add_argument("--torch-threads", type=int, default=1)
    p.add_argument("--steps", type=int, default=200, help="env steps for the collection figure")
    p.add_argument("--iterations", type=int, default=3, help="PPO iterations for the end-to-end figure")
    p.add_argument("--paper-nets", action="store_true", help="use the paper's [512, 256, 128] PPO settings")
    p.add_argument("--task", default="flat")
    p.add_argument(
        "--actor-from",
        default=None,
        help="rsl_rl checkpoint to act with (default: the untrained actor, init std 1: flailing robots)",
    )
    add_update_threads_argument(p)
    p.add_argument(
        "--collision-model",
        default=None,
        choices=mujoco_model.COLLISION_MODELS,
        help="robot collision geometry (default: the task's)",
    )
    p.add_argument("--backend", default="mujoco", choices=PHYSICS_BACKENDS, help="physics engine")
    p.add_argument("--device", default="cpu", help="PPO's torch device, and Warp's with --backend warp")
    args = p.parse_args()
    torch.set_num_threads(args.torch_threads)
    try:
        check_device(args.device)
    except ValueError as error:
        p.error(str(error))
    overrides = {"num_envs": args.envs, "nthread": args.threads, "physics_backend": args.backend}
    if args.backend == "warp":
        overrides["physics_device"] = args.device
    if args.collision_model:
        overrides["collision_model"] = args.collision_model
    task = get_task(args.task, **overrides)
    if args.paper_nets:
        task = type(task)(**{**task.__dict__, "ppo": PPO_PAPER})
    env = Solo12Env(task.env)
    update_threads = update_threads_for(args.update_threads, args.threads, args.device)
    with contextlib.redirect_stdout(io.StringIO()):
        runner = make_runner(task, env, None, None, update_threads=update_threads, device=args.device)
        if args.actor_from:
            runner.load(args.actor_from, load_cfg={"actor": True, "critic": True})
    policy = runner.alg

    timed = _TimedBackend(env.backend)
    env.backend = timed
    obs = env.get_observations()
    with torch.inference_mode():  # the first step compiles Warp's kernels and captures its graph
        obs, _, _, _ = env.step(policy.actor(obs.to(args.device)).to(env.device))
    timed.seconds = 0.0
    act_s = 0.0
    on_gpu = cuda_device(env.device)  # the env's tensors on the GPU (--backend warp)
    t0 = time.perf_counter()
    with torch.inference_mode():
        for _ in range(args.steps):
            ta = time.perf_counter()
            actions = policy.actor(obs.to(args.device), stochastic_output=True).to(env.device)
            if on_gpu:  # wait for the actor, to time it apart from the env
                torch.cuda.synchronize(on_gpu)
            act_s += time.perf_counter() - ta
            obs, _, _, _ = env.step(actions)
    if on_gpu:
        torch.cuda.synchronize(on_gpu)
    collect_s = time.perf_counter() - t0
    physics_s = timed.seconds
    collect_rate = args.steps * args.envs / collect_s

    with contextlib.redirect_stdout(io.StringIO()):
        runner.learn(1)  # warm-up
        t0 = time.perf_counter()
        runner.learn(args.iterations)
    train_s = time.perf_counter() - t0
    steps_per_it = task.ppo["num_steps_per_env"] * args.envs
    train_rate = args.iterations * steps_per_it / train_s
    # Update time: learn() minus a collection of the same length at the measured collection rate.
    update_s = max(0.0, train_s / args.iterations - steps_per_it / collect_rate)

    per_step_ms = 1e3 * collect_s / args.steps
    print(
        f"task={args.task} collision_model={task.env.collision_model} envs={args.envs} "
        f"backend={args.backend} device={args.device} "
        f"rollout_threads={args.threads} torch_threads={args.torch_threads} update_threads={update_threads}"
    )
    print(f"actor={task.ppo['actor']['hidden_dims']} critic={task.ppo['critic']['hidden_dims']}")
    print(f"env step (batch of {args.envs}): {per_step_ms:.2f} ms")
    engine = "rollout" if args.backend == "mujoco" else "warp"
    print(f"  physics ({engine}, {task.env.decimation} substeps): {1e3 * physics_s / args.steps:.2f} ms")
    print(f"  policy inference:                {1e3 * act_s / args.steps:.2f} ms")
    bookkeeping_ms = per_step_ms - 1e3 * (physics_s + act_s) / args.steps
    print(f"  env bookkeeping (obs, rewards, resets): {bookkeeping_ms:.2f} ms")
    it_s = train_s / args.iterations
    print(f"PPO iteration ({steps_per_it} steps): {it_s:.2f} s, of which update ~{update_s:.2f} s")
    env.close()
    print(f"envs={args.envs} collect_steps_per_s={collect_rate:.0f} train_steps_per_s={train_rate:.0f}")


if __name__ == "__main__":
    main()
