"""Policy inference benchmark: batch 1, one thread, the call the policy node makes.

    python -m solo12_policy.bench_inference --policy policies/solo12_flat [--random] [--compare]

Times PolicyBundle.act on realistic observations (built with the shared obs
spec from random robot states), after checking it against the float64
reference. Without the bundle (or with --random) it benchmarks a randomly
initialised bundle of the real shape 741-512-256-128-12 ELU, written and read
back through save_bundle/load_bundle. --compare also times the alternatives
(plain numpy, torch eager and TorchScript, one thread each).
Last line: `... inference_us_median=... inference_us_p99=...`.
"""

import os

# Before numpy (and torch) load their BLAS: one thread, as the node runs it.
for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from solo12_description import constants as C  # noqa: E402

from solo12_policy import obs_spec  # noqa: E402
from solo12_policy.bundle import PolicyBundle, load_bundle, save_bundle  # noqa: E402
from solo12_policy.inference import limit_blas_threads, reference_forward  # noqa: E402

HIDDEN_SIZES = (512, 256, 128)
EXACT_TOLERANCE = 1e-5


def random_layers(rng: np.random.Generator, sizes: list[int]) -> list[tuple[np.ndarray, np.ndarray]]:
    """torch.nn.Linear's default init: U(-1/sqrt(in), 1/sqrt(in)) for weights and biases."""
    layers = []
    for fan_in, fan_out in zip(sizes[:-1], sizes[1:], strict=False):
        bound = 1.0 / np.sqrt(fan_in)
        layers.append((rng.uniform(-bound, bound, (fan_in, fan_out)), rng.uniform(-bound, bound, fan_out)))
    return layers


def random_bundle(directory: Path, seed: int = 0) -> PolicyBundle:
    rng = np.random.default_rng(seed)
    sizes = [obs_spec.obs_size(obs_spec.FULL_OBS_TERMS), *HIDDEN_SIZES, C.NUM_JOINTS]
    save_bundle(
        directory,
        random_layers(rng, sizes),
        "elu",
        metadata_extra={"task": "random", "iterations": 0},
        action_clip=10.0,
    )
    return load_bundle(directory)


def realistic_observations(term_names: tuple[str, ...], count: int, seed: int = 1) -> np.ndarray:
    """Observations of a robot standing-to-walking on rough ground, through the shared builder."""
    rng = np.random.default_rng(seed)
    yaw = rng.uniform(-np.pi, np.pi, count)
    # Any yaw, a few degrees of roll and pitch (the builder normalises the quaternion).
    quat = np.column_stack([rng.normal(0.0, 0.05, (count, 2)), np.sin(yaw / 2), np.cos(yaw / 2)])
    state = obs_spec.RobotState(
        base_pos_m=np.column_stack([rng.normal(0, 1, (count, 2)), rng.normal(0.22, 0.03, count)]),
        base_quat_xyzw=quat,
        base_lin_vel_body_mps=rng.normal(0.0, 0.4, (count, 3)),
        base_ang_vel_body_radps=rng.normal(0.0, 0.5, (count, 3)),
        joint_pos_rad=C.NOMINAL_JOINT_POS + rng.normal(0.0, 0.2, (count, C.NUM_JOINTS)),
        joint_vel_radps=rng.normal(0.0, 3.0, (count, C.NUM_JOINTS)),
    )
    heights = rng.normal(0.0, 0.05, (count, C.HEIGHT_MAP_SIZE))
    command = rng.uniform(-0.6, 0.6, (count, 3))
    last_action = rng.normal(0.0, 0.5, (count, C.NUM_JOINTS))
    return obs_spec.build_observation(state, command, last_action, heights, term_names)


def time_calls(
    call: Callable[[np.ndarray], object],
    observations: np.ndarray,
    calls: int,
    warmup: int,
    clock: Callable[[], int] = time.perf_counter_ns,
) -> np.ndarray:
    """Per-call time (us) of `call` on `clock` (wall by default), cycling through `observations`."""
    count = len(observations)
    for i in range(warmup):
        call(observations[i % count])
    durations_ns = np.empty(calls, dtype=np.int64)
    for i in range(calls):
        obs = observations[i % count]
        start = clock()
        call(obs)
        durations_ns[i] = clock() - start
    return durations_ns / 1000.0


def summary(durations_us: np.ndarray) -> dict[str, float]:
    return {
        "median": float(np.median(durations_us)),
        "p99": float(np.percentile(durations_us, 99)),
        "mean": float(durations_us.mean()),
        "max": float(durations_us.max()),
    }


def print_summary(label: str, stats: dict[str, float]) -> None:
    print(
        f"  {label:<28s} median {stats['median']:7.1f} us  p99 {stats['p99']:7.1f} us  "
        f"mean {stats['mean']:7.1f} us  max {stats['max']:8.1f} us"
    )


def alternatives(bundle: PolicyBundle) -> dict[str, Callable[[np.ndarray], object]]:
    """The other ways to run the same MLP, for --compare (torch only if it imports)."""
    layers64 = [(w.astype(np.float64), b.astype(np.float64)) for w, b in bundle.layers]

    def plain_float32(obs: np.ndarray) -> np.ndarray:
        # What one would write first: allocating matmul, bias add, np.where ELU.
        h = obs
        for i, (weight, bias) in enumerate(bundle.layers):
            h = h @ weight + bias
            if i < len(bundle.layers) - 1:
                h = np.where(h > 0.0, h, np.expm1(np.minimum(h, 0.0)))
        return h

    options: dict[str, Callable[[np.ndarray], object]] = {
        "numpy float64 reference": lambda obs: reference_forward(layers64, obs, bundle.activation),
        "numpy float32 plain": plain_float32,
    }
    try:
        import torch
    except ImportError:
        return options
    torch.set_num_threads(1)
    modules: list = []
    for i, (weight, bias) in enumerate(bundle.layers):
        linear = torch.nn.Linear(*weight.shape)
        with torch.no_grad():
            linear.weight.copy_(torch.from_numpy(weight.T.copy()))
            linear.bias.copy_(torch.from_numpy(bias))
        modules.append(linear)
        if i < len(bundle.layers) - 1:
            modules.append(torch.nn.ELU())
    eager = torch.nn.Sequential(*modules).eval()
    scripted = torch.jit.freeze(torch.jit.script(eager))

    def run(module):
        def call(obs):
            with torch.inference_mode():
                return module(torch.from_numpy(obs)).numpy()

        return call

    options["torch eager (1 thread)"] = run(eager)
    options["torch jit frozen (1 thread)"] = run(scripted)
    return options


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--policy", type=Path, default=Path("policies/solo12_flat"), help="policy bundle directory"
    )
    parser.add_argument("--random", action="store_true", help="benchmark a random bundle of the real shape")
    parser.add_argument("--calls", type=int, default=20000, help="timed calls (>= 20000 for a stable p99)")
    parser.add_argument("--warmup", type=int, default=2000, help="untimed calls first")
    parser.add_argument("--compare", action="store_true", help="also time numpy-plain and torch variants")
    args = parser.parse_args(argv)
    if args.calls < 1 or args.warmup < 0:
        parser.error("--calls must be >= 1 and --warmup >= 0")

    blas_limited = limit_blas_threads(1)
    with tempfile.TemporaryDirectory(prefix="solo12_bench_bundle_") as scratch:
        if args.random or not (args.policy / "metadata.json").is_file():
            if not args.random:
                print(f"no policy bundle at {args.policy}: benchmarking a random bundle of the real shape")
            bundle, label = random_bundle(Path(scratch) / "random"), "random"
        else:
            bundle, label = load_bundle(args.policy), str(args.policy)
    sizes = bundle.metadata["network"]["layer_sizes"]
    print(
        f"policy {label}: layers {'-'.join(map(str, sizes))} {bundle.activation}, "
        f"terms {list(bundle.term_names)}"
    )
    print(f"one BLAS thread: {'set' if blas_limited else 'via OPENBLAS_NUM_THREADS only'}")

    observations = realistic_observations(bundle.term_names, 256)
    reference = reference_forward(
        bundle.layers, observations, bundle.activation, bundle.obs_mean, bundle.obs_std
    )
    fast = np.stack([bundle.act(obs) for obs in observations])
    error = float(np.max(np.abs(fast - reference)))
    print(f"fast path vs float64 reference on {len(observations)} observations: max |diff| {error:.2e}")
    if not error <= EXACT_TOLERANCE:
        print(f"fast path differs from the reference by more than {EXACT_TOLERANCE}", file=sys.stderr)
        return 1

    # Timed calls cycle through a few observations (as the node sees a new one each tick);
    # hundreds would keep ~0.8 MB of inputs in the cache the 2.2 MB of weights compete for.
    timed = observations[:16]
    print(f"timing {args.calls} calls after {args.warmup} warm-up calls, batch 1:")
    if args.compare:
        for name, call in alternatives(bundle).items():
            print_summary(name, summary(time_calls(call, timed, min(args.calls, 5000), args.warmup)))
    stats = summary(time_calls(bundle.act, timed, args.calls, args.warmup))
    print_summary("PolicyBundle.act (fast)", stats)
    # On a shared 2-core machine wall time includes waits for the CPU; the thread's own CPU
    # time (syscall clock, ~0.5 us of its own) shows what the call costs when it does run.
    cpu = summary(time_calls(bundle.act, timed, args.calls, args.warmup, time.thread_time_ns))
    print_summary("  same, thread CPU time", cpu)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"load average (1 min) {load:.2f} on {os.cpu_count()} CPUs")
    print(
        f"policy={label} backend=numpy_float32_gemv calls={args.calls} max_abs_err={error:.1e} "
        f"load_avg={load:.2f} inference_cpu_us_median={cpu['median']:.1f} "
        f"inference_cpu_us_p99={cpu['p99']:.1f} "
        f"inference_us_mean={stats['mean']:.1f} inference_us_max={stats['max']:.1f} "
        f"inference_us_median={stats['median']:.1f} inference_us_p99={stats['p99']:.1f}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
