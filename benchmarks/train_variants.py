"""The CLI default flow with one `train` (or `excite`) setting changed at a time: which change buys what.

Usage: python benchmarks/train_variants.py [--seeds 0,1,2] [--variants NAME=FLAGS[|EXCITE FLAGS];...] [--workdir DIR]

For each seed s, ``piezotrack excite --out train.csv --seed s`` once, then for each variant
``piezotrack train --data train.csv --seed s FLAGS`` (the default flow of
``benchmarks/seed_spread.py`` with the variant's flags added); a variant whose flags hold a
``|`` gives what follows it to ``excite`` instead (``count-80=|--count 80``: twice the
recordings; that seed's data are recorded once per distinct excite flags), then the paper's sines
30 + 30 sin(w t) µm compensated and run on the default twin (noise seed 0; four periods,
the first skipped). Printed: the true-position erms (µm) of each sine per variant and
seed, then each variant's mean and worst over the seeds, and its training time.

The default variants: ``default`` (no flag), ``epochs-80`` (the bound before 120),
``window-6`` (6 ms windows instead of 8). ``--reuse --workdir DIR`` scores the models an earlier
run left in DIR and trains only the missing ones (each training's time is written beside its
model, ``NAME-SEED.ptk.seconds``), so variants can be added to a run. ``--quick``: two tiny
recordings, one epoch: a check that the script runs (its figures mean nothing).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from _records import recorded
from default_flow import QUICK_EXCITE, QUICK_TRAIN, cli, train_once, workdir_or_scratch
from seed_spread import score, tests

DEFAULT_VARIANTS = "default=;epochs-80=--epochs 80;window-6=--window 6,6"


def parse_variants(text: str) -> dict[str, tuple[list[str], list[str]]]:
    """``"a=--x 1;b=|--count 8"`` -> {"a": (["--x", "1"], []), "b": ([], ["--count", "8"])}: (train, excite) flags."""
    out = {}
    for part in filter(None, (p.strip() for p in text.split(";"))):
        name, _, flags = part.partition("=")
        train, _, excite = flags.partition("|")
        out[name.strip()] = (train.split(), excite.split())
    return out


@recorded
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", default="0,1,2", help="comma-separated seeds (default 0,1,2)")
    parser.add_argument("--variants", default=DEFAULT_VARIANTS, help=f"NAME=FLAGS;... (default {DEFAULT_VARIANTS!r})")
    parser.add_argument("--workdir", type=Path, default=None, help="keep the data and models here")
    parser.add_argument("--quick", action="store_true", help="tiny sizes: checks the script, figures mean nothing")
    parser.add_argument(
        "--reuse",
        action="store_true",
        help="with --workdir: score the models an earlier run left there (NAME-SEED.ptk) instead of training them "
        "again; their training time is the one that run wrote beside them (NAME-SEED.ptk.seconds), else unknown",
    )
    args = parser.parse_args()
    if args.reuse and args.workdir is None:
        parser.error("--reuse needs --workdir (the folder of the earlier run)")
    seeds = [int(s) for s in args.seeds.split(",") if s.strip()]
    variants = parse_variants(args.variants)
    excite, quick = (QUICK_EXCITE, QUICK_TRAIN) if args.quick else ((), ())
    cases = [c for c in tests(2 if args.quick else 4) if c[0].startswith("sine")]
    workdir, _scratch = workdir_or_scratch(args.workdir, "train-variants-")
    true: dict[str, dict[int, list[float]]] = {name: {} for name in variants}
    seconds: dict[str, list[float]] = {name: [] for name in variants}
    for seed in seeds:
        data_of: dict[tuple[str, ...], Path] = {}
        for name, (flags, excite_flags) in variants.items():
            model = workdir / f"{name}-{seed}.ptk"

            def train(flags=flags, key=tuple(excite_flags), model=model, seed=seed, data_of=data_of) -> None:
                if key not in data_of:
                    data_of[key] = workdir / f"train-{seed}-{len(data_of)}.csv"
                    cli("excite", "--out", str(data_of[key]), "--seed", str(seed), *excite, *key)
                cli("train", "--data", str(data_of[key]), "--out", str(model), "--seed", str(seed), "--no-progress",
                    *flags, *quick)  # fmt: skip

            seconds[name].append(train_once(model, train, reuse=args.reuse))
            result = score(model, cases, allow_extrapolation=args.quick)
            true[name][seed] = [result[c[0]]["true"]["erms_um"] for c in cases]
            print(f"seed {seed}, {name}: " + ", ".join(f"{v:.4f}" for v in true[name][seed]), flush=True)
    names = [c[0] for c in cases]
    print(
        f"\ntrue-position erms (µm) of the paper's sines, default flow with one train setting changed; seeds {seeds}\n"
    )
    print(f"| variant | train flags | seed | {' | '.join(names)} | train s |")
    print("|---|---|---|" + "---|" * len(names) + "---|")
    for name, (flags, excite_flags) in variants.items():
        shown = " ".join(flags + ([f"(excite {' '.join(excite_flags)})"] if excite_flags else [])) or "(defaults)"
        for i, seed in enumerate(seeds):
            cells = " | ".join(f"{v:.4f}" for v in true[name][seed])
            print(f"| {name} | {shown} | {seed} | {cells} | {seconds[name][i]:.0f} |")
        table = np.array([true[name][s] for s in seeds])
        print(f"| {name} | {shown} | mean | {' | '.join(f'{v:.4f}' for v in table.mean(0))} | "
              f"{np.mean(seconds[name]):.0f} |")  # fmt: skip
        print(f"| {name} | {shown} | worst | {' | '.join(f'{v:.4f}' for v in table.max(0))} | "
              f"{max(seconds[name]):.0f} |")  # fmt: skip


if __name__ == "__main__":
    main()
