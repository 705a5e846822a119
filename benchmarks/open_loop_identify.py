"""Open-loop identification on the twin: PI and Open-LSTM through the library the CLI uses.

Usage: python benchmarks/open_loop_identify.py [--count N] [--duration S] [--epochs N]
       [--hidden N] [--seed N] [--quick]

What ``piezotrack identify`` / ``piezotrack feedforward`` do, end to end on
the digital twin with its controller off (``controller kind "open"``):

1. record the open-loop twin on training voltages: the random NURBS voltage
   excitation of :meth:`OpenLSTM.excitation` (``--count`` x ``--duration`` s)
   plus the full-range sine of :func:`identification_voltage`;
2. identify ``pi`` and ``open-lstm`` with :func:`piezotrack.baselines.identify.identify`,
   write and read them back with ``save_feedforward`` / ``load_feedforward``
   (the model files the CLI writes);
3. on a held-out voltage trajectory (another excitation seed) print, side by side,

   * the forward-model error: predicted vs measured position, µm rms (PI only;
     Open-LSTM learns the inverse alone);
   * the inverse error: the feed-forward voltage for the held-out measured
     positions drives a fresh open-loop twin; position error (true position vs
     desired) in µm rms and voltage error vs the voltage that made the held-out
     positions, V rms.

The first 0.2 s of the held-out run (leaving rest) are not scored.

``--quick``: one 0.5 s recording, a 4-unit network, one epoch, a 1 s held-out run: a check
that the script runs (its numbers mean nothing).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
from _records import recorded, table

from piezotrack.baselines.identify import identify, load_feedforward, save_feedforward
from piezotrack.baselines.open_lstm import OpenLSTM
from piezotrack.baselines.pismc import identification_voltage
from piezotrack.learn.features import FeatureSpec
from piezotrack.learn.training import TrainConfig
from piezotrack.twin import PlantConfig, TwinPlant

SKIP_S = 0.2


def open_twin(seed: int) -> TwinPlant:
    plant = TwinPlant(PlantConfig().replace(controller={"kind": "open"}))
    plant.reset(seed=seed)
    return plant


def rms(a: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(a))))


@recorded
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--count", type=int, default=8, help="NURBS voltage recordings (default 8)")
    parser.add_argument("--duration", type=float, default=2.0, help="seconds each (default 2)")
    parser.add_argument("--epochs", type=int, default=8, help="Open-LSTM epochs (default 8)")
    parser.add_argument("--hidden", type=int, default=32, help="Open-LSTM units per layer (default 32)")
    parser.add_argument("--seed", type=int, default=1, help="noise seed of the held-out runs (default 1)")
    parser.add_argument("--quick", action="store_true", help="tiny sizes: checks that the script runs")
    args = parser.parse_args()
    if args.quick:
        args.count, args.duration, args.epochs, args.hidden = 1, 0.5, 1, 4
    start = time.perf_counter()

    excitation = OpenLSTM(count=args.count, duration_s=args.duration, slew_V_s=1500.0, seed=500)
    training = excitation.excitation(TwinPlant())
    twin = open_twin(3)
    drive = identification_voltage(twin.dt, frequency_hz=1.0, cycles=3, low_V=0.0, high_V=140.0)
    training.append(twin.run(np.zeros_like(drive), feedforward_V=drive))
    dt = twin.dt
    held = OpenLSTM(count=1, duration_s=1.0 if args.quick else 3.0, slew_V_s=1000.0, seed=901).excitation(TwinPlant())[
        0
    ]
    v_held, y_held, y_meas = held["voltage"], held["true"], held["actual"]
    skip = int(round(SKIP_S / dt))
    print(
        f"training: {len(training)} open-loop recordings, {sum(r.duration for r in training):.1f} s; "
        f"held-out: {held.duration:.1f} s, {v_held.min():.1f}..{v_held.max():.1f} V"
    )

    fitted = {
        "pi": identify(training, "pi", skip_s=0.0),
        "open-lstm": identify(
            training,
            "open-lstm",
            open_lstm=dict(
                hidden=args.hidden,
                features=FeatureSpec("pos+vel", 8, 8, 10),
                train=TrainConfig(epochs=args.epochs, seq_len=150, seed=0),
            ),
        ),
    }
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for name, model in fitted.items():
            t0 = time.perf_counter()
            path = Path(folder) / f"{name}.ptk"
            save_feedforward(path, model)
            ff = load_feedforward(path)
            forward = rms(ff.method.predict(v_held)[skip:] - y_meas[skip:]) if name == "pi" else float("nan")
            volts = ff.feedforward(y_held, allow_extrapolation=True)
            run = open_twin(args.seed).run(np.zeros_like(volts), feedforward_V=volts)
            rows.append(
                (
                    name,
                    forward,
                    rms(run["true"][skip:] - y_held[skip:]),
                    rms(volts[skip:] - v_held[skip:]),
                    ff.voltage_range_V,
                    time.perf_counter() - t0,
                )
            )
    print(
        f"\n{'model':>10} | {'forward µm rms':>14} | {'inverse: position µm rms':>24} {'voltage V rms':>13} | clamp V"
    )
    print("-" * 86)
    for name, forward, pos, volt, (lo, hi), _ in rows:
        fwd = f"{forward:14.3f}" if np.isfinite(forward) else f"{'n/a':>14}"
        print(f"{name:>10} | {fwd} | {pos:24.3f} {volt:13.3f} | {lo:.1f}..{hi:.1f}")
    table(
        "held-out open-loop run: forward and inverse errors",
        ["model", "forward µm rms", "inverse: position µm rms", "voltage V rms", "clamp V"],
        [[n, f if np.isfinite(f) else "n/a", p, v, f"{lo:.1f}..{hi:.1f}"] for n, f, p, v, (lo, hi), _ in rows],
    )
    print(
        f"\n(PI identified in seconds; Open-LSTM {args.hidden} hidden, {args.epochs} epochs; "
        f"total {time.perf_counter() - start:.0f} s)"
    )


if __name__ == "__main__":
    main()
