"""Measure the twin's throughput in controller samples per second.

Usage: python benchmarks/twin_throughput.py [--threads N] [--batch B] [--seconds S] [--plant NAME|FILE]

Runs the default plant (10 kHz, 10 RK4 substeps; or a preset or TOML file
with --plant, e.g. ``paper`` with the rate-dependent options on) on a batch
of random references and prints samples/s. With --threads 1 (the default) it measures
one core.
"""

from __future__ import annotations

import argparse
import platform
import time

import numba
import numpy as np
from _records import recorded, value

from piezotrack.twin import TwinPlant


@recorded
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--threads", type=int, default=1, help="numba threads (default 1: one core)")
    parser.add_argument("--batch", type=int, default=8, help="trajectories per batch")
    parser.add_argument("--seconds", type=float, default=5.0, help="simulated seconds per trajectory")
    parser.add_argument("--repeat", type=int, default=3, help="timed repetitions (best is reported)")
    parser.add_argument("--plant", default=None, help="preset name or TOML file (default: the reference twin)")
    args = parser.parse_args()
    numba.set_num_threads(args.threads)
    if args.plant is None:
        plant = TwinPlant()
    else:
        from piezotrack.twin import presets

        plant = TwinPlant(presets.load(args.plant))
    plant.reset(seed=0)
    n = int(args.seconds / plant.dt)
    t = np.arange(n) * plant.dt
    rng = np.random.default_rng(0)
    refs = 30 + 20 * np.sin(2 * np.pi * rng.uniform(1, 10, (args.batch, 1)) * t)
    plant.run_batch(refs[:, :100])  # compile / load the cache
    best = np.inf
    for _ in range(args.repeat):
        start = time.perf_counter()
        plant.run_batch(refs)
        best = min(best, time.perf_counter() - start)
    samples = args.batch * n
    print(
        f"machine: {platform.processor() or platform.machine()}, {platform.python_implementation()} "
        f"{platform.python_version()}, numba {numba.__version__}, threads {args.threads}"
    )
    print(
        f"{samples} controller samples ({plant.config.sampling.substeps} substeps each) "
        f"in {best:.3f} s (best of {args.repeat})"
    )
    print(f"throughput: {samples / best / 1e6:.2f} M samples/s")
    value("throughput", round(samples / best / 1e6, 3), "M controller samples/s")
    value("best wall time", round(best, 4), f"s for {samples} samples (best of {args.repeat})")
    value("numba threads", args.threads)


if __name__ == "__main__":
    main()
