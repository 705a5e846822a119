"""The CLI default flow at other loop rates: excite -> train -> compensate -> simulate, no extra flags.

For each loop rate a plant TOML sets ``[sampling] rate_hz`` and raises
``substeps`` so the twin keeps integrating in 10 µs steps (the PI gains stay
the reference twin's: its loop is stable and tracks alike at 2, 5 and 20 kHz).
Then, exactly as a user would type them (run in this process):

    piezotrack excite     --out train.csv --plant P --seed S
    piezotrack train      --data train.csv --out model.ptk --seed S
    piezotrack compensate --model model.ptk --desired sines.csv --out ref.csv
    piezotrack simulate   --reference ref.csv --out run.csv --plant P --seed S

with the paper's sines 30 + 30 sin(w t) µm, w = 5, 15, 30, 50 rad/s, four
periods plus 50 ms; the erms of the measured position over periods 2-4 is
printed beside plain PI (the same sines given straight to the loop).

    python benchmarks/loop_rates.py                   # 2, 5 and 20 kHz, seed 0
    python benchmarks/loop_rates.py --rates 1000 5000 --seed 3
    python benchmarks/loop_rates.py --rates 2000 --quick  # a check that it runs

``--quick``: ``excite --count 2 --duration 1``, ``train --epochs 1``, two sine periods and
``compensate --allow-extrapolation``; its numbers mean nothing.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
from _records import recorded
from default_flow import cli

from piezotrack.analysis.metrics import tracking_errors
from piezotrack.experiments.demo import TAIL_S, sine_desired
from piezotrack.experiments.paper import SINE_OMEGAS_RAD_S
from piezotrack.io import read_trajectories, write_trajectories
from piezotrack.learn.model_file import load_model

PERIODS = 4
#: Twin integration step kept at the reference twin's 10 µs, s.
INTEGRATION_STEP_S = 1e-5


def _erms(desired_file: Path, run_file: Path, rate: float) -> list[float]:
    figures = []
    for d, r in zip(read_trajectories(desired_file), read_trajectories(run_file), strict=True):
        yd = d["desired"]
        end = yd.shape[0] - int(round(TAIL_S * rate))
        w = float(d.name.split()[1])
        figures.append(tracking_errors(yd[:end], r["actual"][:end], dt=d.dt, skip_s=2 * np.pi / w).erms_um)
    return figures


#: ``--quick``'s additions to excite, train and compensate.
QUICK = {
    "excite": ("--count", "2", "--duration", "1"),
    "train": ("--epochs", "1"),
    "compensate": ("--allow-extrapolation",),
}


def one_rate(rate: float, seed: int, folder: Path, quick: bool = False) -> dict:
    plant = folder / f"plant_{rate:g}.toml"
    substeps = max(1, int(round(1 / (rate * INTEGRATION_STEP_S))))
    plant.write_text(f"[sampling]\nrate_hz = {rate:.1f}\nsubsteps = {substeps}\n")
    train, model = folder / f"train_{rate:g}.csv", folder / f"model_{rate:g}.ptk"
    sines, ref, run, pid = (folder / f"{n}_{rate:g}.csv" for n in ("sines", "ref", "run", "pid"))
    extra = QUICK if quick else {}
    periods = 2 if quick else PERIODS
    write_trajectories(sines, [sine_desired(w, rate, periods) for w in SINE_OMEGAS_RAD_S], signals=["desired"])
    start = time.perf_counter()
    cli("excite", "--out", str(train), "--plant", str(plant), "--seed", str(seed), *extra.get("excite", ()))
    excite_s = time.perf_counter() - start
    start = time.perf_counter()
    cli(
        "train",
        "--data",
        str(train),
        "--out",
        str(model),
        "--seed",
        str(seed),
        "--no-progress",
        *extra.get("train", ()),
    )
    train_s = time.perf_counter() - start
    cli("compensate", "--model", str(model), "--desired", str(sines), "--out", str(ref), *extra.get("compensate", ()))
    cli("simulate", "--reference", str(ref), "--out", str(run), "--plant", str(plant), "--seed", str(seed))
    pid_ref = folder / f"pidref_{rate:g}.csv"
    write_trajectories(
        pid_ref,
        [d.with_signals(reference=d["desired"]).without("desired") for d in read_trajectories(sines)],
        signals=["reference"],
    )
    cli("simulate", "--reference", str(pid_ref), "--out", str(pid), "--plant", str(plant), "--seed", str(seed))
    spec = load_model(model).spec
    return {
        "rate": rate,
        "substeps": substeps,
        "decimation": spec.decimation,
        "window": (spec.past, spec.future),
        "filter_hz": load_model(model).meta.get("input_filter_hz"),
        "lstm": _erms(sines, run, rate),
        "pid": _erms(sines, pid, rate),
        "excite_s": excite_s,
        "train_s": train_s,
    }


@recorded
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rates", type=float, nargs="+", default=[2000.0, 5000.0, 20000.0], help="loop rates, Hz")
    parser.add_argument("--seed", type=int, default=0, help="seed of excite, train and simulate (default 0)")
    parser.add_argument("--keep", metavar="DIR", help="keep the files in DIR instead of a temporary folder")
    parser.add_argument("--quick", action="store_true", help="tiny data, one epoch: checks that it runs")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="pzrates-") as tmp:
        folder = Path(args.keep or tmp)
        folder.mkdir(parents=True, exist_ok=True)
        rows = []
        for rate in args.rates:
            rows.append(one_rate(rate, args.seed, folder, args.quick))
            r = rows[-1]
            print(f"{rate:g} Hz done: train {r['train_s']:.0f} s", flush=True)
    head = " | ".join(f"w={w:g}" for w in SINE_OMEGAS_RAD_S)
    print(f"\nmeasured erms (µm) over periods 2-{2 if args.quick else PERIODS}, seed {args.seed}; Closed-LSTM (PID)")
    print(f"| loop rate | model rate | window | input filter | {head} | train s |")
    print("|---|---|---|---|" + "---|" * len(SINE_OMEGAS_RAD_S) + "---|")
    for r in rows:
        cells = " | ".join(f"{a:.4f} ({p:.3f})" for a, p in zip(r["lstm"], r["pid"], strict=True))
        print(
            f"| {r['rate'] / 1e3:g} kHz | {r['rate'] / r['decimation']:g} Hz | {r['window'][0]},{r['window'][1]} "
            f"steps | {r['filter_hz']:g} Hz | {cells} | {r['train_s']:.0f} |"
        )
    worst = max(max(r["lstm"]) for r in rows)
    print(f"\nworst Closed-LSTM erms over all rates and sines: {worst:.4f} µm")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
