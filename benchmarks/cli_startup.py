"""Measure how long the light CLI commands take to start, beside ``import numpy``.

Usage: python benchmarks/cli_startup.py [--runs N]

Runs each command N times (default 7) in a fresh interpreter, with this
interpreter and its PYTHONPATH, and prints the median and the fastest wall
time of each: ``piezotrack plant show``, ``piezotrack simulate --help`` and
``python -c "import numpy"`` (the floor for any command that reads data).
The targets are under 1 s for the two commands on a 2-core machine.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import sys
import time

from _records import recorded, table

COMMANDS = {
    "piezotrack plant show": [sys.executable, "-m", "piezotrack", "plant", "show"],
    "piezotrack simulate --help": [sys.executable, "-m", "piezotrack", "simulate", "--help"],
    'python -c "import numpy"': [sys.executable, "-c", "import numpy"],
}


def wall_times(argv: list[str], runs: int) -> list[float]:
    """Seconds per run of ``argv`` (output discarded; a failing command is an error)."""
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, check=True)
        times.append(time.perf_counter() - start)
    return times


@recorded
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=7, help="runs per command (default 7)")
    args = parser.parse_args()
    if args.runs < 1:
        parser.error(f"--runs must be >= 1, got {args.runs}")
    print(f"python {platform.python_version()} on {platform.machine()}, {os.cpu_count()} CPUs, {args.runs} runs each")
    print(f"{'command':<30} {'median s':>9} {'fastest s':>10}")
    rows = []
    for label, argv in COMMANDS.items():
        times = wall_times(argv, args.runs)
        print(f"{label:<30} {statistics.median(times):>9.3f} {min(times):>10.3f}")
        rows.append([label, round(statistics.median(times), 3), round(min(times), 3)])
    table(f"start-up wall time, {args.runs} runs each", ["command", "median s", "fastest s"], rows)


if __name__ == "__main__":
    main()
