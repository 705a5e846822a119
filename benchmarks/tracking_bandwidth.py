"""Tracking at and above the closed loop's bandwidth: erms (% of the desired rms) against frequency.

Usage: python benchmarks/tracking_bandwidth.py [--quick] [--out DIR] [--seed N] [--threads N]
                                              [--count N] [--duration S] [--epochs N] [--model FILE]
       python benchmarks/tracking_bandwidth.py --replot DIR/tracking_bandwidth.json [--out DIR]

For PID (the plain PI loop), PI-PISMC, Open-LSTM and Closed-LSTM on the ``reference_fast``
preset (the reference twin's physics with the declared speed and acceleration that physics
allows), the tests of :mod:`piezotrack.experiments.tracking_bandwidth`:

* sines 30 + 10 sin(2 pi f t) µm at f = 8, 20, 50, 75 Hz and 30 + 5 sin(2 pi f t) µm at
  f = 100, 150 Hz, and the same frequencies at 2 µm (a second amplitude);
* band-limited random trajectories (flat spectrum to 20, 50, 100 Hz, 5 µm peak; seeds the
  training never used);
* the paper's sines 30 + 30 sin(w t) µm, w = 5, 15, 30, 50 rad/s (erms also in µm in the JSON,
  to hold beside the default model's figures in the README);

the true-position erms as a percentage of the desired motion's rms about its mean (first
max(0.5 s, one period) not scored: the twin starts with virgin hysteresis, see SETTLE_S in
piezotrack.experiments.tracking_bandwidth), with each frequency also in multiples of the loop's
measured -3 dB bandwidth (piezotrack.analysis.frequency_response.measure). Prints the table, writes
it as JSON and a figure (PNG) into --out.

The Closed-LSTM is trained by the CLI flow with the fast-tracking settings:

    piezotrack excite --out fast.npz --count 40 --duration 4 --bandwidth-hz 200 --amplitude-um 2:10 \\
        --plant reference_fast
    piezotrack train --data fast.npz --out fast.ptk --model-rate 2000 --window 6,6 \\
        --interpolation cubic

A "*" marks a test outside the model's training envelope (tracked anyway, extrapolating).
--quick: tiny data, one epoch and a short test list, to check that it runs (its numbers mean
nothing). --replot: draw the figure again from a run's JSON (no training, no tests), e.g. for
docs/tracking_bandwidth.png after the figure changed.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import time
from pathlib import Path

from _records import discard, parse_pipe_tables, recorded, table

from piezotrack.baselines import PIPISMC
from piezotrack.baselines.open_lstm import OpenLSTM
from piezotrack.cli import main as cli
from piezotrack.experiments import tracking_bandwidth as tb
from piezotrack.experiments.figures import save_figure
from piezotrack.learn.closed_lstm import ClosedLSTM
from piezotrack.learn.defaults import DEFAULT_EPOCHS
from piezotrack.learn.model_file import load_model
from piezotrack.learn.training import TrainConfig
from piezotrack.twin import TwinPlant


def train_closed_lstm(out: Path, args: argparse.Namespace) -> Path:
    """excite and train from the command line, as the README's fast-tracking flow."""
    data, model = out / "fast.npz", out / "fast.ptk"
    seed, threads = args.seed, args.threads
    count, duration, epochs = (
        ("4", "0.5", "1") if args.quick else (str(args.count), str(args.duration), str(args.epochs))
    )
    lo, hi = tb.FAST_AMPLITUDE_UM
    argv = [
        "excite",
        "--out",
        str(data),
        "--count",
        count,
        "--duration",
        duration,
        "--bandwidth-hz",
        f"{tb.FAST_BANDWIDTH_HZ:g}",
        "--amplitude-um",
        f"{lo:g}:{hi:g}",
        "--plant",
        tb.FAST_PRESET,
        "--seed",
        str(seed),
    ]
    if cli(argv) != 0:
        raise SystemExit("excite failed")
    past, future = tb.FAST_WINDOW_MS
    argv = [
        "train",
        "--data",
        str(data),
        "--out",
        str(model),
        "--model-rate",
        f"{tb.FAST_MODEL_RATE_HZ:g}",
        "--window",
        f"{past:g},{future:g}",
        "--interpolation",
        tb.FAST_INTERPOLATION,
        "--epochs",
        epochs,
        "--seed",
        str(seed),
        "--threads",
        str(threads),
        "--no-progress",
    ]
    if cli(argv) != 0:
        raise SystemExit("train failed")
    return model


def replot(report: Path, out: Path) -> None:
    """The figure of a written run, drawn again from its JSON."""
    data = json.loads(report.read_text(encoding="utf-8"))
    rows = tuple(tb.BandwidthRow(**row) for row in data["rows"])
    result = tb.TrackingBandwidth(data["bandwidth_hz"], rows, tuple(rows[0].erms_percent), {})
    out.mkdir(parents=True, exist_ok=True)
    path = save_figure(tb.figure(result), out / "tracking_bandwidth.png")
    print(f"wrote {path} from {report}")


@recorded
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="tiny data, one epoch: checks that it runs")
    parser.add_argument("--out", default="tracking_bandwidth_out", help="folder for data, model, table, figure")
    parser.add_argument("--seed", type=int, default=0, help="seed of the excitation, training and twin noise")
    parser.add_argument("--threads", type=int, default=1, help="torch threads for training")
    parser.add_argument("--count", type=int, default=40, help="excitation trajectories (default 40)")
    parser.add_argument("--duration", type=float, default=4.0, help="each, s (default 4)")
    parser.add_argument(
        "--epochs",
        type=int,
        default=DEFAULT_EPOCHS,
        help=f"most training epochs (default {DEFAULT_EPOCHS}, piezotrack train's)",
    )
    parser.add_argument(
        "--no-baselines",
        action="store_true",
        help="PID and Closed-LSTM only (no PI-PISMC, no Open-LSTM training): for more seeds",
    )
    parser.add_argument(
        "--model",
        default=None,
        metavar="FILE",
        help="score this fast model (made by the commands above) instead of training one",
    )
    parser.add_argument(
        "--replot",
        default=None,
        metavar="JSON",
        help="only draw the figure again from this tracking_bandwidth.json, into --out",
    )
    args = parser.parse_args()
    if args.replot:
        discard()  # a redrawn figure is no new measurement
        replot(Path(args.replot), Path(args.out))
        return
    logging.basicConfig(level=logging.WARNING)
    start = time.perf_counter()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    config = tb.fast_plant_config()

    def plant() -> TwinPlant:
        twin = TwinPlant(config)
        twin.reset(seed=args.seed)
        return twin

    bw = tb.measure_loop(config, args.seed).bandwidth_hz
    print(f"closed loop (PI) -3 dB bandwidth: {bw:.1f} Hz")

    model_path = Path(args.model) if args.model else train_closed_lstm(out, args)
    model = load_model(model_path)
    closed = ClosedLSTM.from_model(model)
    baselines = {}
    if not args.no_baselines:
        baselines["PI-PISMC"] = PIPISMC(seed=args.seed).fit(plant())
        # Open-LSTM: its own open-loop excitation, with the Closed-LSTM's budget of data and epochs
        open_train = (
            TrainConfig(epochs=1, seq_len=100, batch_size=8, seed=args.seed, threads=args.threads)
            if args.quick
            else TrainConfig(epochs=args.epochs, seed=args.seed, threads=args.threads)
        )
        baselines["Open-LSTM"] = OpenLSTM(
            train=open_train,
            count=4 if args.quick else args.count,
            duration_s=0.5 if args.quick else args.duration,
            seed=args.seed,
        ).fit(plant(), progress=False)
    print(
        f"Closed-LSTM: {model_path} (model rate {1 / model.model_dt:g} Hz, window {model.spec.past},"
        f"{model.spec.future} steps, {model.spec.interpolation} interpolation); envelope |v| <= "
        f"{model.envelope.velocity_um_s:.0f} µm/s, |a| <= {model.envelope.acceleration_um_s2:.3g} µm/s^2"
    )

    methods = {"PID": None, **baselines, "Closed-LSTM": closed}
    result = tb.run_tests(config, methods, closed=closed, seed=args.seed, bandwidth_hz=bw, short=args.quick)
    print()
    print(tb.table_text(result))
    report = {
        "bandwidth_hz": bw,
        "quick": args.quick,
        "model": str(model_path),
        "plant": tb.FAST_PRESET,
        "model_spec": dataclasses.asdict(model.spec),
        "rows": result.as_dict()["rows"],
    }
    (out / "tracking_bandwidth.json").write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    save_figure(tb.figure(result), out / "tracking_bandwidth.png")
    for found in parse_pipe_tables(tb.table_markdown(result)):
        table(
            f"true-position erms, % of the desired rms (* outside the envelope); -3 dB bandwidth {bw:.1f} Hz",
            found["columns"],
            found["rows"],
        )
    print(
        f"\nwrote {out / 'tracking_bandwidth.json'} and {out / 'tracking_bandwidth.png'} "
        f"({time.perf_counter() - start:.0f} s)"
    )


if __name__ == "__main__":
    main()
