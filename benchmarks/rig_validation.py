"""The validation table a rig user sees, from twin servo logs at 100 Hz, 2 kHz and 10 kHz.

Usage: python benchmarks/rig_validation.py [--seeds 0 1 2] [--rates 100 2000 10000] [--quick]

For each log rate and seed, the twin's closed loop (its amplifier current-
limited, so large steps saturate it) plays three square waves and two sine
sweeps held at the log rate; the logs are quantised to 0.1 µm as an encoder
would. Closed-LSTM is trained on the squares and the first sweep with the
defaults, beside the linear inverse it fits (the one ``piezotrack train``
keeps where the network does not beat it), and every inverse is scored on the
second sweep, held out whole: its recorded actual position in, the recorded
reference back, in µm rms over the samples where the loop is not saturated.
It prints the table per rate and seed and then the spread over seeds (mean,
min, max) of each inverse's error.

``--quick`` runs 100 Hz only, one seed, 3 epochs: a check that the script
runs, whose numbers mean nothing.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _records import recorded, table

from piezotrack.experiments.lab_logs import logged_run, saturating_config, sine_sweep, square_wave
from piezotrack.learn.closed_lstm import ClosedLSTM
from piezotrack.learn.data_health import assess_recording
from piezotrack.learn.training import TrainConfig
from piezotrack.learn.validation import score_closed_loop
from piezotrack.twin import TwinPlant


def logs(rate_hz: float, seed: int) -> tuple[list, object]:
    """The training logs (three squares, one sweep) and the held-out sweep at ``rate_hz``."""
    plant = TwinPlant(saturating_config())
    refs = {
        "sq1": square_wave(2.0, 10, 50, 12, rate_hz),
        "sq2": square_wave(1.0, 20, 40, 12, rate_hz),
        "sq3": square_wave(3.0, 5, 55, 12, rate_hz),
        "sweepA": sine_sweep(0.3, 3.0, 15, 45, 30, rate_hz),
        "sweepB": sine_sweep(0.2, 4.0, 10, 50, 30, rate_hz),
    }
    recs = {
        name: logged_run(plant, ref, rate_hz, seed=100 * seed + i, quantum_um=0.1, name=name)
        for i, (name, ref) in enumerate(refs.items())
    }
    held = recs.pop("sweepB")
    return list(recs.values()), held


@recorded
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="seeds (default 0 1 2)")
    parser.add_argument(
        "--rates",
        type=float,
        nargs="+",
        default=[100.0, 2000.0, 10000.0],
        help="log rates, Hz (default 100 2000 10000)",
    )
    parser.add_argument("--quick", action="store_true", help="100 Hz, seed 0, 3 epochs: a smoke run")
    args = parser.parse_args()
    rates, seeds, epochs = ([100.0], [0], 3) if args.quick else (args.rates, args.seeds, None)
    spread: dict[tuple[float, str], list[float]] = {}
    for rate in rates:
        for seed in seeds:
            train_recs, held = logs(rate, seed)
            train = TrainConfig(seed=seed) if epochs is None else TrainConfig(seed=seed, epochs=epochs)
            start = time.perf_counter()
            est = ClosedLSTM(train=train, prefer_simple=True).fit(train_recs, progress=False)
            fit_s = time.perf_counter() - start
            models = dict(est.candidates_)
            keep = ~assess_recording(held).exclude_mask
            out = score_closed_loop(
                models, [held], [(0, slice(0, held.n))], masks=[keep], held_out="the held-out sweep"
            )
            rows = [[r.name, f"{r.rms_error:.4f}", f"{r.percent_of_rms:.2f}"] for r in out.rows]
            inner = est.validation_
            print(f"\n{rate:g} Hz, seed {seed}: trained in {fit_s:.0f} s; held-out blocks of the training logs:")
            print(inner.format())
            print(f"\n{rate:g} Hz, seed {seed}: kept {est.selected_}; the held-out sweep ({held.n} samples):")
            print("| inverse | rms error µm | % of reference rms |")
            print("|---|---|---|")
            for r in rows:
                print(f"| {' | '.join(r)} |")
            for r in out.rows:
                spread.setdefault((rate, r.name), []).append(r.rms_error)
            spread.setdefault((rate, f"kept: {est.selected_}"), []).append(out.row(est.selected_).rms_error)
            for r in inner.rows:
                spread.setdefault((rate, f"{r.name} (held-out blocks)"), []).append(r.rms_error)
    summary = []
    for (rate, name), errs in sorted(spread.items()):
        e = np.asarray(errs)
        summary.append([f"{rate:g}", name, len(e), f"{e.mean():.4f}", f"{e.min():.4f}", f"{e.max():.4f}"])
    print(f"\nover seeds {seeds}: rms error µm")
    print("| log rate Hz | inverse | seeds | mean | min | max |")
    print("|---|---|---|---|---|---|")
    for row in summary:
        print("| " + " | ".join(str(v) for v in row) + " |")
    table("validation over seeds, µm rms", ["log rate Hz", "inverse", "seeds", "mean", "min", "max"], summary)


if __name__ == "__main__":
    main()
