"""Open-LSTM's feed-forward at the start and the end of a trajectory, on the lab test's data.

Usage: python benchmarks/open_lstm_ends.py [--seeds 0,1,2] [--epochs 40] [--hidden 16] [--smooth-hz 20]

The recording of ``tests/cli/test_identify_feedforward_lab.py`` (a bipolar 5 kHz open-loop
twin, seed 1: 3.3 s at rest, a ringing -87 V step, then a 1 Hz ±150 V sine), written as the
same lab file; ``piezotrack identify --method open-lstm`` on its first 7 s for each training
seed, then the feed-forward of the held-out measured displacement (smoothed at
``--smooth-hz``) against the voltage that was applied, V rms, overall and in the first and
last 0.2 s:

* before: ``initial_state="rest", final_state="rest"`` (the network from its rest state, the
  preview stopped dead at the end: the old behaviour);
* after: the defaults (``"auto"``: the trajectory's own first cycle before it, its own last
  cycle after it);
* other continuations of the end, for comparison: the point mirror about the last sample,
  the deceleration to rest of :meth:`InverseModel.extend_end` (Closed-LSTM's), each with the
  cycle lead-in.

The held-out 3 s start and end near a zero crossing of the sine (where a point mirror is
exact); a second table crops it so that it starts and ends at four phases 45° apart (2.25 s
to 3 s long) and takes the mean over them.
"""

from __future__ import annotations

import argparse
import logging
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from _records import recorded

from piezotrack.baselines.identify import load_feedforward
from piezotrack.baselines.open_lstm import OpenLSTM, continuation, lead_in
from piezotrack.cli import main as cli
from piezotrack.experiments.lab_logs import (
    OPEN_LOOP_LAB_READ,
    OPEN_LOOP_RATE_HZ,
    open_loop_lab_recording,
    write_open_loop_lab_file,
)
from piezotrack.learn.training import low_pass

SPLIT_S = 7.0
EDGE_S = 0.2


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


def with_ends(ol: OpenLSTM, raw: np.ndarray, smooth_hz: float, tail_of: Callable) -> np.ndarray:
    """The voltage with the cycle lead-in and the end continued by ``tail_of(ol, raw, smoothed)``."""
    dt = ol.model_.loop_dt
    samples = ol._end_samples(smooth_hz)
    pad = min(raw.size - 1, samples)
    mirror = 2 * raw[0] - raw[pad:0:-1], 2 * raw[-1] - raw[-2 : -2 - pad : -1]
    detect = low_pass(np.concatenate([mirror[0], raw, mirror[1]]), dt, smooth_hz)[pad : pad + raw.size]
    lead, _ = lead_in(raw, samples, step=ol.model_.spec.decimation, detect=detect)
    tail = tail_of(ol, raw, detect, samples)
    z = low_pass(np.concatenate([lead, raw, tail]), dt, smooth_hz)
    return ol.voltage_of(z)[lead.size : lead.size + raw.size]


def tail_mirror(ol, raw, detect, samples):
    k = min(samples, raw.size - 1)
    return np.clip(2 * raw[-1] - raw[-2 : -2 - k : -1], *ol.model_.envelope.stroke_um)


def tail_deceleration(ol, raw, detect, samples):
    return ol.model_.extend_end(detect)[raw.size :]


def tail_cycle(ol, raw, detect, samples):
    return continuation(raw, samples, detect=detect)[0]


def variants(ol: OpenLSTM, smooth_hz: float) -> dict[str, Callable[[np.ndarray], np.ndarray]]:
    def ff(initial, final):
        return lambda y: ol.feedforward(y, smooth_hz=smooth_hz, initial_state=initial, final_state=final)

    return {
        "before: rest / rest": ff("rest", "rest"),
        "after: auto / auto (cycle / cycle)": ff("auto", "auto"),
        "cycle / cycle, outside feedforward": lambda y: with_ends(ol, y, smooth_hz, tail_cycle),
        "cycle / point mirror": lambda y: with_ends(ol, y, smooth_hz, tail_mirror),
        "cycle / deceleration to rest": lambda y: with_ends(ol, y, smooth_hz, tail_deceleration),
        "cycle / rest": ff("cycle", "rest"),
        "rest / cycle": ff("rest", "cycle"),
    }


def stats(values: list[float]) -> str:
    return f"{np.mean(values):.2f} ({min(values):.2f}-{max(values):.2f})"


@recorded
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", default="0,1,2", help="training seeds (default 0,1,2)")
    parser.add_argument("--epochs", type=int, default=40, help="training epochs (default 40, as the lab test)")
    parser.add_argument("--hidden", type=int, default=16, help="LSTM units (default 16, as the lab test)")
    parser.add_argument("--smooth-hz", type=float, default=20.0, help="smoothing of the displacement (default 20)")
    args = parser.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    logging.getLogger("piezotrack").setLevel(logging.ERROR)  # the mid-cycle warning on every call
    t, v, y = open_loop_lab_recording()
    k = int(round(SPLIT_S * OPEN_LOOP_RATE_HZ))
    edge = int(round(EDGE_S * OPEN_LOOP_RATE_HZ))
    held_y, held_v = np.round(y[k:], 4), v[k:]  # the desired as the lab file holds it (4 decimals)
    crops = [(int(round(s * OPEN_LOOP_RATE_HZ)), int(round(s * OPEN_LOOP_RATE_HZ))) for s in (0.0, 0.125, 0.25, 0.375)]
    rows: dict[str, dict[str, list[float]]] = {}
    started = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        write_open_loop_lab_file(d / "stack.csv", t[:k], v[:k], y[:k])
        for seed in seeds:
            model = d / f"lstm{seed}.ptk"
            code = cli(
                [
                    "identify",
                    "--data",
                    str(d / "stack.csv"),
                    "--method",
                    "open-lstm",
                    "--out",
                    str(model),
                    "--columns",
                    "time_s,voltage_V,actual_um",
                    *OPEN_LOOP_LAB_READ,
                    "--epochs",
                    str(args.epochs),
                    "--hidden",
                    str(args.hidden),
                    "--threads",
                    "1",
                    "--seed",
                    str(seed),
                    "--no-progress",
                ]
            )
            if code:
                raise SystemExit(f"identify failed for seed {seed}")
            ol = load_feedforward(model).method
            for name, ff in variants(ol, args.smooth_hz).items():
                row = rows.setdefault(name, {})
                e = ff(held_y) - held_v
                for key, part in (("all", e), ("first", e[:edge]), ("middle", e[edge:-edge]), ("last", e[-edge:])):
                    row.setdefault(key, []).append(rms(part))
                crop = {"all": [], "first": [], "last": []}
                for a, b in crops:
                    yc, vc = held_y[a : held_y.size - b], held_v[a : held_v.size - b]
                    ec = ff(yc) - vc
                    crop["all"].append(rms(ec))
                    crop["first"].append(rms(ec[:edge]))
                    crop["last"].append(rms(ec[-edge:]))
                for key, vals in crop.items():
                    row.setdefault(f"phases {key}", []).append(float(np.mean(vals)))
    print(
        f"\nOpen-LSTM on the lab test's held-out 3 s ({args.epochs} epochs, {args.hidden} units, "
        f"smooth {args.smooth_hz:g} Hz), V rms against the applied voltage; mean (min-max) over seeds "
        f"{', '.join(map(str, seeds))}; initial / final state\n"
    )
    print("| start / end | all | first 0.2 s | middle | last 0.2 s |")
    print("|---|---|---|---|---|")
    for name, row in rows.items():
        print(
            f"| {name} | {stats(row['all'])} | {stats(row['first'])} | {stats(row['middle'])} | {stats(row['last'])} |"
        )
    print("\nCropped to start and end at 4 phases 45 degrees apart (mean over the crops; mean (min-max) over seeds)\n")
    print("| start / end | all | first 0.2 s | last 0.2 s |")
    print("|---|---|---|---|")
    for name, row in rows.items():
        print(f"| {name} | {stats(row['phases all'])} | {stats(row['phases first'])} | {stats(row['phases last'])} |")
    print(f"\n{time.perf_counter() - started:.0f} s")


if __name__ == "__main__":
    main()
