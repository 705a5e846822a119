"""Tracking at and above the closed loop's bandwidth: erms (% of the desired rms) against frequency.

Usage: python benchmarks/tracking_bandwidth.py [--quick] [--out DIR] [--seed N] [--threads N]
                                              [--count N] [--duration S] [--epochs N]

For PID (the plain PI loop), PI-PISMC, Open-LSTM and Closed-LSTM on the twin:

* sines 30 + 10 sin(2 pi f t) um at f = 8, 20, 50, 75 Hz and 30 + 5 sin(2 pi f t) um at
  f = 100, 150 Hz, and the same frequencies at 2 um (a second amplitude);
* band-limited random trajectories (flat spectrum to 20, 50, 100 Hz, 5 um peak; seeds the
  training never used);
* the paper's sines 30 + 30 sin(w t) um, w = 5, 15, 30, 50 rad/s (erms also in um in the JSON,
  to hold beside the default model's figures in the README);

the true-position erms as a percentage of the desired motion's rms about its mean (first
max(0.1 s, one period) not scored), with each frequency also in multiples of the loop's
measured -3 dB bandwidth (piezotrack.frequency_response.measure). Prints the table, writes
it as JSON and a figure (PNG) into --out.

The twin is the reference twin with its declared limits raised (velocity 5e4 um/s,
acceleration 1e8 um/s^2; its physics unchanged): the reference twin declares 5000 um/s and
1e6 um/s^2, conventions below what a 5 um sine at 150 Hz needs (4712 um/s, 4.4e6 um/s^2) and
what its compensated reference needs. Its TOML is written into --out (fast_twin.toml).

The Closed-LSTM is trained by the CLI flow with the fast-tracking settings:

    piezotrack excite --out fast.npz --count 40 --duration 4 --bandwidth-hz 150 --amplitude-um 2:10 \\
        --plant fast_twin.toml
    piezotrack train --data fast.npz --out fast.ptk --model-rate 2000 --window 6,6 \\
        --interpolation cubic

A "*" marks a test outside the model's training envelope (tracked anyway, extrapolating).
--quick: tiny data and one epoch, to check that it runs (its numbers mean nothing).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import time
from pathlib import Path

import numpy as np

from piezotrack.baselines import PIPISMC
from piezotrack.baselines.open_lstm import OpenLSTM
from piezotrack.cli import main as cli
from piezotrack.frequency_response import measure
from piezotrack.learn.closed_lstm import ClosedLSTM
from piezotrack.learn.model import ENVELOPE_TOLERANCE
from piezotrack.learn.model_file import load_model
from piezotrack.learn.training import TrainConfig
from piezotrack.trajectories import bandlimited
from piezotrack.trajectory import Trajectory
from piezotrack.twin import TwinPlant
from piezotrack.twin.config import load_config

FAST_TWIN = "[limits]\nvelocity_um_s = 50000.0\nacceleration_um_s2 = 1e8\n"
#: (frequency Hz, amplitude um) of the sines; the issue's five, the paper's 8 Hz, and 2 um at each.
SINES = [(8.0, 10.0), (20.0, 10.0), (50.0, 10.0), (75.0, 10.0), (100.0, 5.0), (150.0, 5.0)]
SMALL = 2.0
BANDS_HZ = (20.0, 50.0, 100.0)
BAND_AMPLITUDE_UM = 5.0
#: Seeds of the band-limited tests: far from those excite draws (SeedSequence spawns).
TEST_SEED = 9_000
#: The paper's sines 30 + 30 sin(w t) um, rad/s (first period skipped, three scored, as baselines_sines.py).
PAPER_OMEGAS = (5.0, 15.0, 30.0, 50.0)
METHODS = ("PID", "PI-PISMC", "Open-LSTM", "Closed-LSTM")


def tests(rate_hz: float, quick: bool) -> list[tuple[str, float, np.ndarray, float]]:
    """(name, frequency Hz, desired um, skip s) of every test."""
    out = []
    sines = SINES if not quick else [SINES[1], SINES[-1]]
    for amps in ([None, SMALL] if not quick else [None]):
        for f, a in sines:
            a = a if amps is None else amps
            period = 1.0 / f
            skip = max(0.1, period)
            duration = skip + max(0.2, 3 * period)
            t = np.arange(int(round(duration * rate_hz))) / rate_hz
            out.append((f"sine {a:g} um", f, 30.0 + a * np.sin(2 * np.pi * f * t), skip))
    for omega in (PAPER_OMEGAS if not quick else ()):  # the paper's sines 30 + 30 sin(w t) um
        period = 2 * np.pi / omega
        t = np.arange(int(round(4 * period * rate_hz))) / rate_hz
        out.append(("paper sine 30 um", omega / (2 * np.pi), 30.0 + 30.0 * np.sin(omega * t), period))
    for i, band in enumerate(BANDS_HZ if not quick else BANDS_HZ[-1:]):
        x = bandlimited(0.6, rate_hz, bandwidth_hz=band, offset_um=30.0, amplitude_um=BAND_AMPLITUDE_UM,
                        seed=TEST_SEED + i)
        out.append((f"band-limited {BAND_AMPLITUDE_UM:g} um", band, x, 0.1))
    return out


def erms_percent(desired: np.ndarray, true: np.ndarray, skip: int) -> float:
    d = desired[skip:]
    return float(100 * np.sqrt(np.mean((true[skip:] - d) ** 2)) / np.std(d))


def train_closed_lstm(out: Path, plant_toml: Path, args: argparse.Namespace) -> Path:
    data, model = out / "fast.npz", out / "fast.ptk"
    seed, threads = args.seed, args.threads
    count, duration, epochs = ("4", "0.5", "1") if args.quick else (str(args.count), str(args.duration),
                                                                     str(args.epochs))
    argv = ["excite", "--out", str(data), "--count", count, "--duration", duration, "--bandwidth-hz", "150",
            "--amplitude-um", "2:10", "--plant", str(plant_toml), "--seed", str(seed)]
    if cli(argv) != 0:
        raise SystemExit("excite failed")
    argv = ["train", "--data", str(data), "--out", str(model), "--model-rate", "2000", "--window", "6,6",
            "--interpolation", "cubic", "--epochs", epochs, "--seed", str(seed), "--threads", str(threads),
            "--no-progress"]
    if cli(argv) != 0:
        raise SystemExit("train failed")
    return model


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="tiny data, one epoch: checks that it runs")
    parser.add_argument("--out", default="tracking_bandwidth_out", help="folder for data, model, table, figure")
    parser.add_argument("--seed", type=int, default=0, help="seed of the excitation, training and twin noise")
    parser.add_argument("--threads", type=int, default=1, help="torch threads for training")
    parser.add_argument("--count", type=int, default=40, help="excitation trajectories (default 40)")
    parser.add_argument("--duration", type=float, default=4.0, help="each, s (default 4)")
    parser.add_argument("--epochs", type=int, default=60, help="most training epochs (default 60)")
    args = parser.parse_args()
    logging.basicConfig(level=logging.WARNING)
    start = time.perf_counter()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    plant_toml = out / "fast_twin.toml"
    plant_toml.write_text(FAST_TWIN, encoding="utf-8")
    config = load_config(plant_toml)

    def plant() -> TwinPlant:
        twin = TwinPlant(config)
        twin.reset(seed=args.seed)
        return twin

    response = measure(plant())
    bw = response.bandwidth_hz
    print(f"closed loop (PI) -3 dB bandwidth: {bw:.1f} Hz")

    model_path = train_closed_lstm(out, plant_toml, args)
    model = load_model(model_path)
    closed = ClosedLSTM.from_model(model)
    pismc = PIPISMC(seed=args.seed).fit(plant())
    # Open-LSTM: its own open-loop excitation, with the Closed-LSTM's budget of data and epochs
    open_train = TrainConfig(epochs=1, seq_len=100, batch_size=8, seed=args.seed, threads=args.threads) \
        if args.quick else TrainConfig(epochs=args.epochs, seed=args.seed, threads=args.threads)
    open_lstm = OpenLSTM(train=open_train, count=4 if args.quick else args.count,
                         duration_s=0.5 if args.quick else args.duration, seed=args.seed).fit(plant(), progress=False)
    print(f"Closed-LSTM: {model_path} (model rate {1 / model.model_dt:g} Hz, window {model.spec.past},"
          f"{model.spec.future} steps, {model.spec.interpolation} interpolation); envelope |v| <= "
          f"{model.envelope.velocity_um_s:.0f} um/s, |a| <= {model.envelope.acceleration_um_s2:.3g} um/s^2")

    rows = []
    header = f"{'test':<22} {'f Hz':>6} {'f/bw':>5} | " + " | ".join(f"{m:>11}" for m in METHODS)
    print("\ntrue-position erms, % of the desired rms about its mean")
    print(header)
    print("-" * len(header))
    rate = 1.0 / plant().dt
    for name, f, yd, skip_s in tests(rate, args.quick):
        desired = Trajectory(1.0 / rate, {"desired": yd}, name=name)
        skip = int(round(skip_s * rate))
        outside = bool(model.envelope.findings(yd, model.loop_dt, tolerance=ENVELOPE_TOLERANCE))
        runs = {
            "PID": plant().run(yd),
            "PI-PISMC": pismc.track(plant(), desired),
            "Open-LSTM": open_lstm.track(plant(), desired, allow_extrapolation=True),
            "Closed-LSTM": closed.track(plant(), desired, allow_extrapolation=True),
        }
        errs = {m: erms_percent(yd, runs[m]["true"], skip) for m in METHODS}
        um = {m: float(np.sqrt(np.mean((runs[m]["true"][skip:] - yd[skip:]) ** 2))) for m in METHODS}
        rows.append({"test": name, "frequency_hz": f, "per_bandwidth": f / bw, "outside_envelope": outside,
                     "erms_percent": errs, "erms_um": um})
        mark = "*" if outside else " "
        print(f"{name:<22} {f:6.3g} {f / bw:5.2f} | " + " | ".join(
            f"{errs[m]:10.2f}{mark if m == 'Closed-LSTM' else ' '}" for m in METHODS))
    report = {"bandwidth_hz": bw, "quick": args.quick, "model": str(model_path),
              "model_spec": dataclasses.asdict(model.spec), "rows": rows}
    (out / "tracking_bandwidth.json").write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    figure(rows, bw, out / "tracking_bandwidth.png")
    print(f"\nwrote {out / 'tracking_bandwidth.json'} and {out / 'tracking_bandwidth.png'} "
          f"({time.perf_counter() - start:.0f} s)")


def figure(rows: list[dict], bw: float, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    kinds = sorted({r["test"] for r in rows})
    for colour, method in zip(("C0", "C1", "C2", "C3"), METHODS, strict=True):
        for marker, kind in zip("osd^v", kinds, strict=False):
            sel = [r for r in rows if r["test"] == kind]
            ax.plot([r["frequency_hz"] for r in sel], [r["erms_percent"][method] for r in sel], marker=marker,
                    color=colour, ls="-" if "sine" in kind else ":",
                    label=f"{method}, {kind}")
    ax.axvline(bw, color="k", lw=0.8, ls="--")
    ax.text(bw, ax.get_ylim()[1], f" -3 dB {bw:.0f} Hz", va="top", fontsize=8)
    ax.axhline(2.0, color="grey", lw=0.8)
    ax.set(xscale="log", yscale="log", xlabel="frequency (band edge), Hz",
           ylabel="true-position erms, % of desired rms", title="Tracking against frequency (twin)")
    ax.legend(fontsize=6, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
