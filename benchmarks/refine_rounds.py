"""Refining with the model in the loop: what each round of ``piezotrack refine`` buys on a fine-sensor stage.

Usage: python benchmarks/refine_rounds.py [--preset short_stroke] [--seeds 0] [--rounds 2] [--count 8]
                                          [--quick] [--workdir DIR]

For each seed s, the CLI default flow on the preset (``piezotrack excite --plant P --seed s``,
``piezotrack train --plant P --seed s``), then ``piezotrack refine --plant P --rounds R
--count N --seed s`` on the model and its training data. Prints each round's table (the
measured and the true erms on the paper's sines scaled to the preset's stroke, µm, and the
measured erms over the preset's sensor noise).

``--quick`` only checks that the script works (4 recordings, 1 epoch, one round of 2): its
figures mean nothing. A full seed trains 1 + R models (minutes each): run it on an idle machine.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from _records import recorded
from default_flow import cli, excite_and_train

from piezotrack.twin import TwinPlant, presets

QUICK_EXCITE = ("--count", "4", "--duration", "1.0")
QUICK_TRAIN = ("--epochs", "1")


@recorded
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="short_stroke", help="the stage (default short_stroke)")
    parser.add_argument("--seeds", default="0", help="comma-separated seeds (default 0)")
    parser.add_argument("--rounds", type=int, default=2, help="refine rounds (default 2)")
    parser.add_argument("--count", type=int, default=8, help="new trajectories per round (default 8)")
    parser.add_argument("--quick", action="store_true", help="a check that the script runs (figures mean nothing)")
    parser.add_argument("--workdir", type=Path, help="keep the recordings and models here (reused when present)")
    args = parser.parse_args()
    seeds = [0] if args.quick else [int(s) for s in args.seeds.split(",")]
    rounds, count = (1, 2) if args.quick else (args.rounds, args.count)
    noise = TwinPlant(presets.load(args.preset)).noise_rms_um
    with tempfile.TemporaryDirectory() as tmp:
        work = args.workdir or Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        for seed in seeds:
            model, _ = excite_and_train(
                work,
                seed,
                excite=("--plant", args.preset, *(QUICK_EXCITE if args.quick else ())),
                train=("--plant", args.preset, *(QUICK_TRAIN if args.quick else ())),
                reuse=args.workdir is not None,
            )
            refine = ["refine", "--model", str(model), "--data", str(work / f"train-{seed}.csv")]
            refine += ["--out", str(work / f"refined-{seed}.ptk"), "--plant", args.preset, "--seed", str(seed)]
            refine += ["--rounds", str(rounds), "--count", str(count), "--no-progress"]
            refine += ["--duration", "1.0", "--epochs", "1"] if args.quick else []
            printed = cli(*refine)
            print(f"## {args.preset}, seed {seed}: {rounds} rounds of {count} new trajectories")
            print(f"(sensor noise {noise:g} µm rms; erms in µm)")
            print()
            print("\n".join(line for line in printed.splitlines() if not line.startswith("wrote ")))
            print()


if __name__ == "__main__":
    main()
