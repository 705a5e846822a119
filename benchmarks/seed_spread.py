"""The CLI default flow over several seeds: every Table 3 figure's mean, min and max.

Usage: python benchmarks/seed_spread.py [--seeds 0,1,2,3,4] [--quick] [--workdir DIR]

For each seed s, as a new user would (in this process, through the CLI's
own ``main``): ``piezotrack excite --out train.csv --seed s``, then
``piezotrack train --data train.csv --out model.ptk --seed s``; then
compensate and simulate (the library calls of ``piezotrack compensate`` and
``piezotrack simulate``: default twin, noise seed 0) the paper's sines
30 + 30 sin(w t) µm, w = 5, 15, 30, 50 rad/s (four periods, the first
skipped, with 50 ms of trajectory past the evaluated interval), and as
extra rows a smoothed triangle, a multi-sine and a chirp (2 s each, the
first 0.1 s skipped, also 50 ms past).

Prints, per test trajectory, the mean, min and max over the seeds of emax,
erms and eaver (Eq. 20 literally, and the ratio of means that matches the
paper's Table 3) for the measured and the true position, the median of the
true erms, the training time, and issue 10's acceptance checks.

``--quick`` only checks that the script works (4 recordings of 2 s, 2
epochs, two sine periods, extrapolation allowed): its figures mean nothing.
The full run trains 5 default models (minutes each): run it on an idle machine.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
from _records import recorded
from default_flow import excite_and_train

from piezotrack.analysis.metrics import tracking_errors
from piezotrack.experiments.paper import SINE_OMEGAS_RAD_S
from piezotrack.learn.closed_lstm import ClosedLSTM
from piezotrack.learn.model_file import load_model, read_description
from piezotrack.trajectories import families
from piezotrack.trajectory import Trajectory
from piezotrack.twin import TwinPlant

TAIL_S = 0.05
RATE_HZ = 10_000.0
FIGURES = ("emax_um", "erms_um", "eaver_percent", "eaver_ratio_of_means_percent")


def tests(periods: int) -> list[tuple[str, np.ndarray, float, int]]:
    """(name, desired µm, skip s, evaluated samples) of every test trajectory."""
    out = []
    for w in SINE_OMEGAS_RAD_S:
        duration = periods * 2 * np.pi / w
        y = families.sine(duration + TAIL_S, RATE_HZ, omega_rad_s=w)
        out.append((f"sine {w:g} rad/s", y, 2 * np.pi / w, int(round(duration * RATE_HZ))))
    n = int(2.0 * RATE_HZ)
    extra = {
        "smoothed triangle 0.2 s": families.triangle(
            2.0 + TAIL_S, RATE_HZ, amplitude_um=25, period_s=0.2, smoothing_s=0.005
        ),
        "multi-sine 0.5-8 Hz": families.multisine(
            2.0 + TAIL_S, RATE_HZ, frequencies_hz=(0.5, 1, 2, 4, 8), amplitude_um=25, seed=0
        ),
        "chirp 0.5-8 Hz": families.chirp(2.0 + TAIL_S, RATE_HZ, amplitude_um=25, f0_hz=0.5, f1_hz=8),
    }
    out += [(name, y, 0.1, n) for name, y in extra.items()]
    return out


def score(model_path: Path, cases, allow_extrapolation: bool) -> dict[str, dict[str, dict[str, float]]]:
    """{test: {"measured" | "true": {figure: value}}} for one model."""
    estimator = ClosedLSTM.from_model(load_model(model_path))
    plant = TwinPlant()
    out = {}
    for name, yd, skip_s, n_eval in cases:
        desired = Trajectory(1 / RATE_HZ, {"desired": yd})
        reference = estimator.compensate(desired, allow_extrapolation=allow_extrapolation)["reference"]
        plant.reset(seed=0)  # piezotrack simulate's default noise seed, one file per test
        run = plant.run(reference)
        out[name] = {}
        for which, signal in (("measured", "actual"), ("true", "true")):
            e = tracking_errors(yd[:n_eval], run[signal][:n_eval], dt=1 / RATE_HZ, skip_s=skip_s)
            out[name][which] = {f: getattr(e, f) for f in FIGURES}
    return out


@recorded
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", default="0,1,2,3,4", help="comma-separated seeds (default 0,1,2,3,4)")
    parser.add_argument("--quick", action="store_true", help="tiny sizes: checks the script, figures mean nothing")
    parser.add_argument("--workdir", type=Path, default=None, help="keep the data and models here")
    parser.add_argument(
        "--reuse",
        action="store_true",
        help="with --workdir: keep models an earlier run left there (their training time is not known)",
    )
    args = parser.parse_args()
    seeds = [int(s) for s in args.seeds.split(",") if s.strip()]
    excite = ("--count", "4", "--duration", "2") if args.quick else ()
    train = ("--epochs", "2") if args.quick else ()
    cases = tests(2 if args.quick else 4)
    scratch = None if args.workdir else tempfile.TemporaryDirectory(prefix="seed-spread-")
    workdir = args.workdir or Path(scratch.name)
    workdir.mkdir(parents=True, exist_ok=True)
    print(
        f"CLI default flow over seeds {seeds}{' (--quick: tiny, figures mean nothing)' if args.quick else ''}; "
        f"files in {workdir}"
    )
    results, train_s = {}, {}
    start = time.perf_counter()
    for seed in seeds:
        model, seconds = excite_and_train(workdir, seed, excite=excite, train=train, reuse=args.reuse)
        train_s[seed] = seconds
        results[seed] = score(model, cases, allow_extrapolation=args.quick)
        e = results[seed]
        digest = read_description(model)["sha256"][:12]
        print(
            f"seed {seed}: trained in {seconds:.1f} s (model sha256 {digest}...); erms measured / true (µm): "
            + ", ".join(
                f"{name}: {e[name]['measured']['erms_um']:.4f} / {e[name]['true']['erms_um']:.4f}" for name, *_ in cases
            )
        )
    print()
    print(f"| test | position | {' | '.join(f'{f} mean (min-max)' for f in FIGURES)} |")
    print("|---|---|" + "---|" * len(FIGURES))
    for name, *_ in cases:
        for which in ("measured", "true"):
            cells = []
            for f in FIGURES:
                v = [results[s][name][which][f] for s in seeds]
                cells.append(f"{np.mean(v):.4f} ({min(v):.4f}-{max(v):.4f})")
            print(f"| {name} | {which} | {' | '.join(cells)} |")
    t = [v for v in train_s.values() if np.isfinite(v)] or [float("nan")]
    print(
        f"\ntraining time: mean {np.mean(t):.1f} s (min {min(t):.1f}, max {max(t):.1f}); "
        f"whole run {time.perf_counter() - start:.0f} s"
    )
    print("\nissue 10's checks over these seeds:")
    sines = [name for name, *_ in cases if name.startswith("sine")]
    others = [name for name, *_ in cases if not name.startswith("sine")]

    def check(label: str, value: float, bound: float) -> None:
        print(f"  {'ok  ' if value <= bound else 'FAIL'} {label}: {value:.4f} µm (at most {bound})")

    for name in sines:
        check(f"{name}, worst seed, measured erms", max(results[s][name]["measured"]["erms_um"] for s in seeds), 0.065)
        check(f"{name}, worst seed, true erms", max(results[s][name]["true"]["erms_um"] for s in seeds), 0.030)
        check(f"{name}, median true erms", statistics.median(results[s][name]["true"]["erms_um"] for s in seeds), 0.020)
    for name in others:
        check(f"{name}, worst seed, true erms", max(results[s][name]["true"]["erms_um"] for s in seeds), 0.025)
    if scratch is not None:
        scratch.cleanup()


if __name__ == "__main__":
    main()
