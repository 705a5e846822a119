"""``piezotrack demo`` as a benchmark: its report's tables (Table 3 beside the paper's, the other families).

Usage: python benchmarks/demo_report.py [--out DIR] [--seed N] [--quick]

Runs ``piezotrack demo --out DIR`` (in this process, through the CLI's own ``main``, with
its defaults: excite, record, train a 500 Hz Closed-LSTM, compensate the paper's sines and
the other trajectory families on the reference twin) and prints the ``report.md`` it wrote,
whose tables the record keeps. Without ``--out`` the report goes into a temporary folder.

    python benchmarks/demo_report.py                # the full demo, seed 0 (minutes on 2 cores)
    python benchmarks/demo_report.py --quick        # piezotrack demo --quick: a check that it runs

``--quick`` is ``piezotrack demo --quick``: its numbers mean nothing.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from _records import recorded, value
from default_flow import cli


@recorded
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", metavar="DIR", help="the demo's report folder (default: a temporary folder)")
    parser.add_argument("--seed", type=int, default=0, help="the demo's seed (default 0)")
    parser.add_argument("--quick", action="store_true", help="piezotrack demo --quick: checks that it runs")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="pzdemo-") as tmp:
        out = Path(args.out or tmp)
        start = time.perf_counter()
        cli("demo", "--out", str(out), "--seed", str(args.seed), "--no-progress", *(["--quick"] if args.quick else []))
        wall = time.perf_counter() - start
        report = (out / "report.md").read_text(encoding="utf-8").splitlines()
        # its headings as plain lines: the record's tables are titled by them, the results page heads them itself
        print("\n".join(line.lstrip("#").strip() if line.startswith("#") else line for line in report))
    print(f"(piezotrack demo took {wall:.0f} s wall)")
    value("demo wall time", round(wall, 1), "s")


if __name__ == "__main__":
    main()
