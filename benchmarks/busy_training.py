"""Training time on an idle machine and beside one CPU-bound process, and their ratio.

Usage: python benchmarks/busy_training.py [--full | --quick] [--threads 1,2] [--seed N]

For each thread count, trains the ``piezotrack train`` default network
(2x64 LSTM, pos+vel, 8/8 ms windows, batch 32, 200-step chunks) on
recordings made as ``piezotrack excite`` makes them, first with the machine
as it is ("idle"), then beside a ``python -c "while True: pass"`` process
("busy"), and prints both wall times, the seconds per epoch and the ratio
busy / idle (issue 10's target: at most 2.5).

Sizes: the default is a representative run (12 recordings of 4 s, 3 epochs:
the per-epoch cost of the default training, with a tenth of its data per
epoch and a few epochs); ``--full`` is the default training itself (40
recordings of 4 s, up to the default bound on epochs (DEFAULT_EPOCHS) with early stopping; minutes per run);
``--quick`` is a check that the script works (4 of 2 s, 1 epoch).
"threads" is TrainConfig.threads; "default" is the library's choice
(piezotrack.learn.training.DEFAULT_THREADS). Run it on an otherwise idle
machine: other load makes "idle" busy too.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time

import torch
from _records import recorded
from default_flow import cli_estimator, recordings

from piezotrack.learn.defaults import DEFAULT_EPOCHS
from piezotrack.learn.training import DEFAULT_THREADS

SIZES = {"quick": (4, 2.0, 1), "default": (12, 4.0, 3), "full": (40, 4.0, DEFAULT_EPOCHS)}


def threads_list(text: str) -> list[int | None]:
    out: list[int | None] = []
    for part in text.split(","):
        part = part.strip()
        if part == "default":
            out.append(None)
            continue
        if not part.isdigit() or int(part) < 1:
            raise argparse.ArgumentTypeError(f"--threads takes whole numbers >= 1 or 'default', got {part!r}")
        out.append(int(part))
    return out


def train_once(recs, epochs: int, threads: int | None, seed: int) -> tuple[float, float, int]:
    """Wall time (s), median epoch time (s) and epochs of one training."""
    est = cli_estimator(recs, seed=seed, epochs=epochs, threads=threads)
    start = time.perf_counter()
    est.fit(recs, progress=False)
    wall = time.perf_counter() - start
    epochs_s = est.history_["epoch_s"]
    return wall, statistics.median(epochs_s), len(epochs_s)


@recorded
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    size = parser.add_mutually_exclusive_group()
    size.add_argument("--full", action="store_true", help="the default training itself (minutes per run)")
    size.add_argument("--quick", action="store_true", help="a tiny check that the script runs")
    parser.add_argument(
        "--threads",
        type=threads_list,
        default=[None],
        help="comma-separated thread counts to compare, e.g. 1,2 ('default': the library's)",
    )
    parser.add_argument("--seed", type=int, default=0, help="data and training seed (default 0)")
    args = parser.parse_args()
    name = "full" if args.full else "quick" if args.quick else "default"
    count, duration, epochs = SIZES[name]
    print(
        f"size {name}: {count} recordings of {duration:g} s, up to {epochs} epochs; "
        f"{os.cpu_count()} CPUs, torch {torch.__version__}, load average "
        f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}"
    )
    start = time.perf_counter()
    recs = recordings(count, duration, seed=args.seed)
    print(f"recorded in {time.perf_counter() - start:.1f} s")
    train_once(recs[:2], 1, 1, args.seed)  # warm-up: first-call costs (allocator, kernels) out of the timings
    print("| threads | idle s | idle s/epoch | busy s | busy s/epoch | ratio (busy / idle) |")
    print("|---|---|---|---|---|---|")
    for threads in args.threads:
        idle, idle_epoch, n_idle = train_once(recs, epochs, threads, args.seed)
        hog = subprocess.Popen([sys.executable, "-c", "while True: pass"])
        try:
            time.sleep(0.5)  # let it take its core
            busy, busy_epoch, n_busy = train_once(recs, epochs, threads, args.seed)
        finally:
            hog.terminate()
            hog.wait()
        label = f"default ({DEFAULT_THREADS})" if threads is None else str(threads)
        note = "" if n_idle == n_busy else f" (epochs {n_idle} / {n_busy})"
        print(f"| {label} | {idle:.1f} | {idle_epoch:.2f} | {busy:.1f} | {busy_epoch:.2f} | {busy / idle:.2f}{note} |")


if __name__ == "__main__":
    main()
