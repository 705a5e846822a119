"""The README's results table carries the figures of its records, so it cannot drift from them.

Each row of the table (one test sine) must show the PI loop's erms of the
``baselines_sines`` record and the Closed-LSTM ranges (measured and true position,
min-max over the seeds) of the ``seed_spread`` record, and the seeds the header names
must be the seeds that record ran over.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
RECORDS = ROOT / "benchmarks" / "records"


def readme_table(text: str) -> tuple[str, dict[int, list[str]]]:
    """The results table's header line and its rows by w (rad/s), cells stripped."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("| w (rad/s) |"))
    rows = {}
    for line in lines[start + 2 :]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip("|").split("|")]
        rows[int(cells[0])] = cells
    return lines[start], rows


def expected() -> tuple[str, dict[tuple[int, str], str]]:
    """The seeds seed_spread ran over, and each cell the records give, by (w, column)."""
    spread = json.loads((RECORDS / "seed_spread.json").read_text(encoding="utf-8"))
    seeds = re.search(r"over seeds \[([\d, ]+)\]", spread["output"]).group(1).split(", ")
    table = spread["tables"][0]
    col = table["columns"].index("erms_um mean (min-max)")
    cells = {}
    for row in table["rows"]:
        sine = re.fullmatch(r"sine (\d+) rad/s", row[0])
        if sine:
            low, high = re.search(r"\((\S+)-(\S+)\)", row[col]).groups()
            cells[(int(sine.group(1)), row[1])] = f"{low}–{high} µm"
    baselines = json.loads((RECORDS / "baselines_sines.json").read_text(encoding="utf-8"))["tables"][0]
    pid = baselines["columns"].index("PID erms")
    for row in baselines["rows"]:
        cells[(int(row[0]), "PI loop")] = f"{row[pid]:.4f} µm"
    return f"seeds {seeds[0]}–{seeds[-1]}", cells


def mismatches(text: str) -> list[str]:
    """What in the README's results table differs from its records."""
    header, rows = readme_table(text)
    seeds, cells = expected()
    wrong = [] if seeds in header else [f"the header names other seeds than {seeds}: {header}"]
    if set(rows) != {5, 15, 30, 50}:
        wrong.append(f"rows for w = {sorted(rows)}, not the paper's four sines")
    for w, row in rows.items():
        for column, index in (("PI loop", 1), ("measured", 2), ("true", 3)):
            if row[index] != cells.get((w, column)):
                wrong.append(f"w = {w}, {column}: README {row[index]!r}, record {cells.get((w, column))!r}")
    return wrong


def test_the_readme_results_are_the_records():
    assert mismatches((ROOT / "README.md").read_text(encoding="utf-8")) == []


def test_one_changed_digit_is_caught():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    _, rows = readme_table(text)
    cell = rows[50][3]
    digit = cell[-4]  # the last digit of the range's upper end, before " µm"
    changed = text.replace(cell, cell[:-4] + ("1" if digit != "1" else "2") + cell[-3:], 1)
    assert len(mismatches(changed)) == 1
