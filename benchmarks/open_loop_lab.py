"""The lab-like open-loop file through the CLI with read options only: identify, then feed forward.

Usage: python benchmarks/open_loop_lab.py [--seeds 0,1,2] [--epochs N] [--hidden N]

The recording of ``tests/cli/test_identify_feedforward_lab.py`` (a bipolar 5 kHz open-loop
twin, seed 1: 3.3 s at rest, a ringing -87 V step, then a 1 Hz ±150 V sine), written as a
lab writes it (headerless, ';', decimal commas, time in ms). As a new user would, with the
read options and nothing else: ``piezotrack identify --method pi`` and ``--method
open-lstm`` on the first 7 s (rest, step and sine as they are), then ``piezotrack
feedforward`` of the held-out measured displacement (with its sensor noise, 4 decimals).
Printed: the feed-forward voltage's error against the voltage that was applied, V rms,
over the held-out 3 s, and the window ``identify`` chose for Open-LSTM. The PI model is
deterministic (one row); Open-LSTM over the training seeds (mean, min, max).

``--epochs`` and ``--hidden`` default to ``identify``'s own defaults (no flag is passed).
"""

from __future__ import annotations

import argparse
import re
import tempfile
import time
from pathlib import Path

import numpy as np
from _records import recorded
from default_flow import cli as run

from piezotrack.experiments import lab_logs
from piezotrack.io import read_trajectories

SPLIT_S = 7.0


@recorded
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", default="0,1,2", help="Open-LSTM training seeds (default 0,1,2)")
    parser.add_argument("--epochs", type=int, default=None, help="Open-LSTM epochs (default: identify's)")
    parser.add_argument("--hidden", type=int, default=None, help="Open-LSTM units (default: identify's)")
    args = parser.parse_args()
    seeds = [int(s) for s in args.seeds.split(",") if s.strip()]
    sizes = [
        *(["--epochs", str(args.epochs)] if args.epochs else []),
        *(["--hidden", str(args.hidden)] if args.hidden else []),
    ]
    t, v, y = lab_logs.open_loop_lab_recording()
    k = int(round(SPLIT_S * lab_logs.OPEN_LOOP_RATE_HZ))
    applied = v[k:]
    read = ("--columns", "time_s,voltage_V,actual_um", *lab_logs.OPEN_LOOP_LAB_READ)
    rows: list[tuple[str, str, float, float]] = []
    started = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        lab_logs.write_open_loop_lab_file(d / "stack.csv", t[:k], v[:k], y[:k])
        lab_logs.write_open_loop_lab_file(d / "rest.csv", t[k:], y[k:])

        def feed(model: Path) -> float:
            out = d / "volts.csv"
            run("feedforward", "--model", str(model), "--desired", str(d / "rest.csv"), "--out", str(out),
                "--columns", "time_s,desired_um", *lab_logs.OPEN_LOOP_LAB_READ)  # fmt: skip
            (ran,) = read_trajectories(out)
            return float(np.sqrt(np.mean(np.square(ran["voltage"] - applied))))

        t0 = time.perf_counter()
        run("identify", "--data", str(d / "stack.csv"), "--method", "pi", "--out", str(d / "pi.ptk"), *read)
        rows.append(("pi", "-", feed(d / "pi.ptk"), time.perf_counter() - t0))
        for seed in seeds:
            t0 = time.perf_counter()
            model = d / f"lstm{seed}.ptk"
            printed = run("identify", "--data", str(d / "stack.csv"), "--method", "open-lstm", "--out", str(model),
                          *read, *sizes, "--seed", str(seed), "--no-progress")  # fmt: skip
            chose = re.search(r"^window: (\S+ ms)", printed, re.M)
            rows.append((f"open-lstm, seed {seed}", chose.group(1) if chose else "as given", feed(model), 0.0))
            rows[-1] = (*rows[-1][:3], time.perf_counter() - t0)
    given = f" (sizes: {' '.join(sizes)})" if sizes else ""
    print(
        f"Lab-like open-loop file, identify on 0-{SPLIT_S:g} s then feedforward of the held-out "
        f"{(v.size - k) / lab_logs.OPEN_LOOP_RATE_HZ:g} s, read options only{given}; "
        "V rms against the applied voltage\n"
    )
    print("| model | window chosen | V rms | s |")
    print("|---|---|---|---|")
    for name, window, err, seconds in rows:
        print(f"| {name} | {window} | {err:.3f} | {seconds:.1f} |")
    lstm = [r[2] for r in rows if r[0].startswith("open-lstm")]
    if lstm:
        print(
            f"\nOpen-LSTM over seeds {', '.join(map(str, seeds))}: mean {np.mean(lstm):.3f} V rms "
            f"(min {min(lstm):.3f}, max {max(lstm):.3f}); PI inverse {rows[0][2]:.3f} V rms; "
            f"whole run {time.perf_counter() - started:.0f} s"
        )


if __name__ == "__main__":
    main()
