"""Which design choices of Closed-LSTM matter, and what keeps it above the ILC floor.

Usage: python benchmarks/closed_lstm_ablations.py [--count N] [--epochs N] [--variants a,b,...] [--seed N] [--quick]

Trains the demo's Closed-LSTM (``piezotrack train``'s defaults) with one
choice changed at a time, on the same excitation (seeded), and prints the
sine tests' erms after the first period, of the measured output and of the
true position (the sensor noise alone is 0.05 µm rms on the measured one):

* base           correction target, 500 Hz model, 8 ms windows, cubic interpolation,
                 125 Hz zero-phase input filter, skip path, 2x64 LSTM
* 1khz-linear    the paper's 1 kHz model with linear interpolation (250 Hz filter)
* 1khz-cubic     1 kHz model, cubic interpolation
* linear         500 Hz with linear interpolation
* preview-4ms    4 ms windows (2 steps each way)
* preview-16ms   16 ms windows (8 steps each way)
* hidden-32      a 2x32 LSTM
* hidden-96      a 2x96 LSTM
* reference      predict yr itself instead of the correction yr - y
* no-filter      decimate the noisy measured output without the zero-phase filter
* no-skip        no least-squares linear path beside the LSTM
* pos            positions only (no velocities)

One seed at a reduced size: differences below about 0.003 µm (true) are
within the spread between seeds (``benchmarks/seed_spread.py``).

``--quick``: 4 recordings of 1 s, one epoch, two sine periods (extrapolation allowed) and,
unless ``--variants`` says otherwise, the base alone: a check that the script runs (its
numbers mean nothing).
"""

from __future__ import annotations

import argparse
import dataclasses
import time

from _records import recorded

from piezotrack.experiments.demo import DemoSettings, run_demo
from piezotrack.experiments.paper import SINE_OMEGAS_RAD_S
from piezotrack.learn.features import Timing

LOOP_HZ = 10_000.0
#: The spec ``piezotrack train`` resolves on the reference twin's 10 kHz loop.
BASE_SPEC = Timing().resolve(LOOP_HZ)[0]


def spec(**changes):
    """The default spec with some fields changed (model rate by decimation, windows in steps)."""
    return dataclasses.replace(BASE_SPEC, **changes)


VARIANTS = {
    "base": {},
    "1khz-linear": {
        "features": spec(decimation=10, past=8, future=8, interpolation="linear"),
        "input_filter_hz": 250.0,
    },
    "1khz-cubic": {"features": spec(decimation=10, past=8, future=8), "input_filter_hz": 250.0},
    "linear": {"features": spec(interpolation="linear")},
    "preview-4ms": {"features": spec(past=2, future=2)},
    "preview-16ms": {"features": spec(past=8, future=8)},
    "hidden-32": {"hidden": 32},
    "hidden-96": {"hidden": 96},
    "reference": {"features": spec(target="reference")},
    "no-filter": {"input_filter_hz": None},
    "no-skip": {"skip": False},
    "pos": {"features": spec(features="pos")},
}


@recorded
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--count", type=int, default=24, help="excitation trajectories (default 24)")
    parser.add_argument("--duration", type=float, default=3.0, help="seconds each (default 3)")
    parser.add_argument("--epochs", type=int, default=20, help="epochs per variant (default 20)")
    parser.add_argument("--variants", default=None, help="comma-separated subset (default: all)")
    parser.add_argument("--seed", type=int, default=0, help="excitation and training seed (default 0)")
    parser.add_argument("--quick", action="store_true", help="tiny sizes, the base alone: checks that it runs")
    args = parser.parse_args()
    if args.quick:
        args.count, args.duration, args.epochs = 4, 1.0, 1
        args.variants = args.variants or "base"
    base = DemoSettings(
        count=args.count,
        duration_s=args.duration,
        epochs=args.epochs,
        seed=args.seed,
        **({"periods": 2, "allow_extrapolation": True, "quick": True} if args.quick else {}),
    )
    print(f"settings: count {args.count}, duration {args.duration} s, epochs {args.epochs}, seed {base.seed}")
    print("| variant | " + " | ".join(f"{w:g} rad/s measured / true (µm)" for w in SINE_OMEGAS_RAD_S) + " | run s |")
    print("|---|" + "---|" * (len(SINE_OMEGAS_RAD_S) + 1))
    for name in (args.variants or ",".join(VARIANTS)).split(","):
        settings = dataclasses.replace(base, **VARIANTS[name])
        start = time.perf_counter()
        result = run_demo(settings, progress=False)
        cells = " | ".join(
            f"{result.sines[w].lstm_errors.erms_um:.4f} / {result.sines[w].lstm_true.erms_um:.4f}"
            for w in SINE_OMEGAS_RAD_S
        )
        print(f"| {name} | {cells} | {time.perf_counter() - start:.0f} |", flush=True)


if __name__ == "__main__":
    main()
