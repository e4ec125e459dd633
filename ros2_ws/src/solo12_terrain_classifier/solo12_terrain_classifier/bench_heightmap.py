"""`make bench-heightmap`: time the height-map sampler on the full training matrix.

Prints the median time of sample() for N = 1, 1024 and 4096 bases at random
poses, the time to generate the matrix and to build the sampler, and ends
with `n=4096 sample_ms=... samples_per_s=...` (height maps per second).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from solo12_terrain_classifier.heightmap import HeightMapSampler
from solo12_terrain_classifier.terrain import generate_terrain_matrix


def time_sampler(
    sampler: HeightMapSampler, n: int, repeats: int, rng: np.random.Generator
) -> tuple[float, float]:
    """Median (wall, process CPU) seconds per sample() call for n bases at random poses in the matrix.

    CPU time is the steadier figure on a shared machine: other processes inflate wall time.
    """
    x_max, y_max = sampler.field.bounds_m[1], sampler.field.bounds_m[3]
    wall, cpu = [], []
    for _ in range(repeats + 1):
        base = rng.uniform([0.0, 0.0], [x_max - 4.0, y_max - 4.0], size=(n, 2))
        yaw = rng.uniform(-np.pi, np.pi, size=n)
        start_wall, start_cpu = time.perf_counter(), time.process_time()
        sampler.sample(base, yaw)
        wall.append(time.perf_counter() - start_wall)
        cpu.append(time.process_time() - start_cpu)
    return float(np.median(wall[1:])), float(np.median(cpu[1:]))  # the first call pays page faults


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--repeats", type=int, default=20, help="timed calls per batch size")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    start = time.perf_counter()
    matrix = generate_terrain_matrix(seed=args.seed)
    generate_s = time.perf_counter() - start
    field = matrix.field
    print(
        f"terrain matrix {matrix.rows} x {matrix.cols} tiles, {field.shape[0]} x {field.shape[1]} vertices, "
        f"generated in {generate_s:.2f} s"
    )
    start = time.perf_counter()
    sampler = HeightMapSampler(field)
    print(f"sampler precomputation {time.perf_counter() - start:.2f} s, {sampler.num_points} points per map")

    rng = np.random.default_rng(args.seed)
    results = {}
    for n in (1, 1024, 4096):
        seconds, cpu_seconds = time_sampler(sampler, n, args.repeats, rng)
        results[n] = (seconds, cpu_seconds)
        print(
            f"N={n:5d}: {seconds * 1e3:8.3f} ms per call (CPU {cpu_seconds * 1e3:8.3f} ms), "
            f"{n / seconds:8.0f} height maps/s, {n * sampler.num_points / seconds / 1e6:5.1f} M points/s"
        )
    seconds, cpu_seconds = results[4096]
    figures = (
        f"sample_ms={seconds * 1e3:.2f} samples_per_s={4096 / seconds:.0f} cpu_ms={cpu_seconds * 1e3:.2f}"
    )
    print(f"n=4096 {figures}")


if __name__ == "__main__":
    main()
