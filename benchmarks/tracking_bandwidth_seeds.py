"""Issue 11's fast-tracking figures over seeds: mean (min-max) of several tracking_bandwidth.json files.

Usage: python benchmarks/tracking_bandwidth_seeds.py OUT_SEED0/tracking_bandwidth.json OUT_SEED1/... [...]

Each file comes from ``python benchmarks/tracking_bandwidth.py --seed S --out OUT_SEEDS`` (with
``--no-baselines`` for PID and Closed-LSTM alone). Prints, for every test, the true-position erms
in % of the desired rms of each method the files share, as mean (min-max) over the files, and
for Closed-LSTM whether the issue's target (at most 2 % on the 10 µm sines at 20, 50, 75 Hz, the
5 µm sines at 100 and 150 Hz and the band-limited trajectories) holds on every seed.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from _records import recorded, table

from piezotrack.experiments.seed_stats import Spread

#: (test name, frequency Hz) of the issue's "at most 2 %" list.
TARGETS = {
    ("sine 10 µm", 20.0),
    ("sine 10 µm", 50.0),
    ("sine 10 µm", 75.0),
    ("sine 5 µm", 100.0),
    ("sine 5 µm", 150.0),
    ("band-limited 5 µm", 20.0),
    ("band-limited 5 µm", 50.0),
    ("band-limited 5 µm", 100.0),
}
LIMIT_PERCENT = 2.0


@recorded
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("files", nargs="+", type=Path, help="tracking_bandwidth.json of each seed")
    args = parser.parse_args()
    reports = [json.loads(p.read_text(encoding="utf-8")) for p in args.files]
    methods = [
        m for m in reports[0]["rows"][0]["erms_percent"] if all(m in r["rows"][0]["erms_percent"] for r in reports)
    ]
    keys = [(row["test"], row["frequency_hz"]) for row in reports[0]["rows"]]
    for report, path in zip(reports, args.files, strict=True):
        if [(row["test"], row["frequency_hz"]) for row in report["rows"]] != keys:
            raise SystemExit(f"{path} has other tests than {args.files[0]}; compare runs of the same code")
    seeds = tuple(range(len(reports)))
    print(f"{len(reports)} runs: " + ", ".join(str(p) for p in args.files))
    print(
        f"true-position erms, % of the desired rms, mean (min-max) over the runs; "
        f"'ok' where Closed-LSTM is at most {LIMIT_PERCENT:g} % on every run"
    )
    print(f"{'test':<20} {'f Hz':>6} | " + " | ".join(f"{m:>21}" for m in methods) + " | target")
    missed = 0
    figures = []
    for j, (test, f) in enumerate(keys):
        cells = []
        for m in methods:
            cells.append(Spread(seeds, tuple(r["rows"][j]["erms_percent"][m] for r in reports)).cell(2))
        mark = ""
        if (test, f) in TARGETS:
            worst = max(r["rows"][j]["erms_percent"]["Closed-LSTM"] for r in reports)
            mark = "ok" if worst <= LIMIT_PERCENT else f"MISS ({worst:.2f})"
            missed += worst > LIMIT_PERCENT
        print(f"{test:<20} {f:6.3g} | " + " | ".join(f"{c:>21}" for c in cells) + f" | {mark}")
        figures.append([test, f, *cells, mark])
    table(
        "true-position erms, % of the desired rms, mean (min-max) over the runs",
        ["test", "f Hz", *methods, "target"],
        figures,
    )
    print(f"\n{len(TARGETS) - missed} of {len(TARGETS)} targets met on every run")


if __name__ == "__main__":
    main()
