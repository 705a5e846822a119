"""probe_cli.py's issue-24 probes, run as CI would: 0 tracebacks, silent wrong results, hangs,
lost files or unclear refusals.

``probe_cli.py`` is the script beside this test (its name keeps pytest from collecting it as
tests; ``python tests/hardening/probe_cli.py --help`` runs it by hand).

The probes run in a subprocess (the script caps its address space and silences logging, which must not
leak into the test session); together they take about a minute.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().with_name("probe_cli.py")


def test_issue_24_probes_all_behave(tmp_path):
    done = subprocess.run(
        [sys.executable, str(SCRIPT), "--only", "24"], capture_output=True, text=True, cwd=tmp_path, timeout=1200
    )
    report = done.stdout + done.stderr
    assert done.returncode == 0, report[-4000:]
    totals = next(line for line in done.stdout.splitlines() if line.startswith("all "))
    count, ok = (int(v) for v in totals.split()[1:3])
    assert count >= 50 and ok == count, report[-4000:]
