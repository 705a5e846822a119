"""Bad input through the command line: ``tests/hardening/probe_cli.py``'s counts, recorded.

Usage: python benchmarks/bad_input_probes.py [--only PREFIX]

Runs ``python tests/hardening/probe_cli.py`` (a few hundred bad, and a few good, inputs
through ``piezotrack.cli.main``: malformed data files, broken model files, bad desired
trajectories, arguments, plants and paths) in a subprocess, prints what it printed, and
records its table: per cause, how many probes behaved well (refused with a one-line
message, or accepted with a checked output) and how many ended in a traceback, a silent
wrong result, a hang, a lost file, an unclear message or a refused good input.

    python benchmarks/bad_input_probes.py              # every probe (about a minute)
    python benchmarks/bad_input_probes.py --only 24    # the probes of one cause

The probe's exit status (1 if any probe failed) is recorded beside the table.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

from _records import recorded, table, value

PROBE = Path(__file__).resolve().parent.parent / "tests" / "hardening" / "probe_cli.py"


def counts(text: str) -> tuple[list[str], list[list[object]]]:
    """The probe's table (``cause probes ok traceback ...``, one line per cause and "all") as columns and rows."""
    lines = text.splitlines()
    head = next(i for i, line in enumerate(lines) if line.split()[:2] == ["cause", "probes"])
    verdicts = ["ok", "traceback", "silent wrong", "hang", "file lost", "unclear", "refused good input"]
    assert lines[head].split()[2:] == " ".join(verdicts).split(), lines[head]
    rows = []
    for line in lines[head + 1 :]:
        words = line.split()
        if len(words) < len(verdicts) + 2 or not all(w.isdigit() for w in words[-len(verdicts) - 1 :]):
            break
        numbers = [int(w) for w in words[-len(verdicts) - 1 :]]
        rows.append([" ".join(words[: -len(verdicts) - 1]), *numbers])
    return ["cause", "probes", *verdicts], rows


@recorded
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--only", metavar="PREFIX", help="only the probes whose cause starts with PREFIX")
    args = parser.parse_args()
    argv = [] if args.only is None else ["--only", args.only]
    done = subprocess.run([sys.executable, str(PROBE), *argv], capture_output=True, text=True, timeout=1800)
    print(done.stdout, end="")
    if "cause" not in done.stdout:
        raise SystemExit(f"probe_cli.py printed no table (exit {done.returncode}): {done.stderr[-2000:]}")
    columns, rows = counts(done.stdout)
    table("probes per cause and what they gave", columns, rows)
    value("probe_cli.py exit status", done.returncode, "0: no probe failed")


if __name__ == "__main__":
    main()
