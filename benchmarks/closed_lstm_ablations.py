"""Which design choices of Closed-LSTM matter, measured on the twin.

Usage: python benchmarks/closed_lstm_ablations.py [--count N] [--epochs N] [--variants a,b,...]

Trains the demo's Closed-LSTM with one choice changed at a time, on the same
excitation (seeded), and prints the sine-test erms (measured output, after
the first period) for each variant:

* base           correction target, 250 Hz zero-phase input filter, skip path, 1 kHz model
* reference      predict yr itself instead of the correction yr - y
* no-filter      decimate the noisy measured output without the zero-phase filter
* no-skip        no least-squares linear path beside the LSTM
* pos            positions only (no velocities)
"""

from __future__ import annotations

import argparse
import dataclasses
import time

from piezotrack.experiments.demo import OMEGAS, DemoSettings, run_demo
from piezotrack.learn.features import FeatureSpec

VARIANTS = {
    "base": {},
    "reference": {"features": FeatureSpec(target="reference")},
    "no-filter": {"input_filter_hz": None},
    "no-skip": {"skip": False},
    "pos": {"features": FeatureSpec(features="pos")},
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--count", type=int, default=24, help="excitation trajectories (default 24)")
    parser.add_argument("--duration", type=float, default=3.0, help="seconds each (default 3)")
    parser.add_argument("--epochs", type=int, default=20, help="epochs per variant (default 20)")
    parser.add_argument("--variants", default=",".join(VARIANTS), help="comma-separated subset")
    args = parser.parse_args()
    base = DemoSettings(count=args.count, duration_s=args.duration, epochs=args.epochs)
    print(f"settings: count {args.count}, duration {args.duration} s, epochs {args.epochs}, seed {base.seed}")
    print("| variant | " + " | ".join(f"erms {w} rad/s (um)" for w in OMEGAS) + " | run s |")
    print("|---|" + "---|" * (len(OMEGAS) + 1))
    for name in args.variants.split(","):
        settings = dataclasses.replace(base, **VARIANTS[name])
        start = time.perf_counter()
        result = run_demo(settings, progress=False)
        cells = " | ".join(f"{result.sines[w].lstm_errors.erms_um:.4f}" for w in OMEGAS)
        print(f"| {name} | {cells} | {time.perf_counter() - start:.0f} |", flush=True)


if __name__ == "__main__":
    main()
