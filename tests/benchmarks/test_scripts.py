"""Every script in ``benchmarks/`` runs at its smallest size and writes a record of finite figures.

The scripts are found by glob (a new one fails :func:`test_every_script_has_a_smallest_size` until
it is given its smallest-size options in :data:`SMALLEST`); modules whose names start with ``_``
(``_records.py``: tests/experiments/test_records.py) are left out. Each runs as a user runs it,
``python benchmarks/NAME.py ...``, in a subprocess, from a temporary folder, with its record
written into another (``$PIEZOTRACK_RECORDS_DIR``), never into ``benchmarks/records/``. The
helper module (:data:`HELPERS`) is run through the scripts that import it and called directly;
the renderer is run on the committed records and must give ``docs/results/`` unchanged.

The smallest sizes are checks that a script runs: their numbers mean nothing.
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

REPO = Path(__file__).resolve().parents[2]
BENCHMARKS = REPO / "benchmarks"

#: Modules in benchmarks/ that are no script (no ``__main__`` block): imported by scripts, tested below.
HELPERS = {"default_flow.py"}
#: The renderer: run on the committed records by :func:`test_rendering_the_committed_records_changes_no_page`.
RENDERER = "render_results.py"

#: Each benchmark script's smallest size: one or more command lines (an entry whose script is not in
#: this checkout is left out). ``{tmp}`` is the test's own
#: folder, ``{bandwidth}`` the folder of the one ``tracking_bandwidth.py --quick`` run (its model and
#: JSON feed the scripts that read them).
SMALLEST: dict[str, list[list[str]]] = {
    "bad_input_probes.py": [["--only", "24.7"]],
    "baselines_sines.py": [["--trials", "1"]],
    "busy_training.py": [["--quick"]],
    "cli_startup.py": [["--runs", "1"]],
    "closed_lstm_ablations.py": [["--quick"]],
    "compensator_latency.py": [["--steps", "10"]],
    "demo_report.py": [["--quick", "--out", "{tmp}/demo"]],
    "feasibility_checks.py": [["--repeats", "2"]],
    "ilc_from_model.py": [["--quick"]],
    "loop_rates.py": [["--rates", "2000", "--quick"]],
    "open_loop_identify.py": [["--quick"]],
    "open_loop_inverses.py": [["--count", "1", "--epochs", "1", "--seq-len", "50"]],
    "open_loop_lab.py": [["--seeds", "0", "--epochs", "1", "--hidden", "4"]],
    "open_lstm_ends.py": [["--seeds", "0", "--epochs", "1", "--hidden", "4"]],
    "paper_calibrate.py": [
        ["--quick", "--evals", "1"],
        ["--quick", "--tuned", "--evals", "1", "--inner-evals", "1", "--ti-evals", "1"],
    ],
    "paper_preset.py": [["--quick", "--tune", "--evals", "2", "--feedback-only", "--set", "sensor.delay_samples=4"]],
    "preset_error_parts.py": [["{bandwidth}/fast.ptk", "reference_fast"]],
    "refine_rounds.py": [["--quick"]],
    "rig_validation.py": [["--quick"]],
    "seed_spread.py": [["--quick", "--seeds", "0"]],
    "sensor_delay.py": [["--quick"]],
    "slow_state_inputs.py": [["--quick", "--seeds", "0", "--plants", "reference,short_stroke"]],
    "stage_reach.py": [["reference", "--iterations", "1", "--set", "sensor.noise_rms_um=0.02"]],
    "tracking_bandwidth.py": [["--quick", "--out", "{bandwidth}"]],
    "tracking_bandwidth_seeds.py": [["{bandwidth}/tracking_bandwidth.json", "{bandwidth}/tracking_bandwidth.json"]],
    "train_variants.py": [
        ["--quick", "--seeds", "0", "--variants", "default=;epochs-80=--epochs 80;count-3=|--count 3"]
    ],
    "tune_preset.py": [["--quick", "--out", "{tmp}/tune"]],
    "twin_throughput.py": [["--seconds", "0.1", "--batch", "1", "--repeat", "1"]],
}
#: Scripts that need an optional extra: the module that must import.
NEEDS = {"tune_preset.py": ("ray", "optuna")}
#: Longest a script may take at its smallest size, s (a hang, not a slow machine).
TIMEOUT_S = 300


def _files() -> list[str]:
    return sorted(p.name for p in BENCHMARKS.glob("*.py") if not p.name.startswith("_"))


def _is_script(name: str) -> bool:
    return 'if __name__ == "__main__":' in (BENCHMARKS / name).read_text(encoding="utf-8")


def _runs() -> list[tuple[str, int]]:
    return [(name, i) for name in _files() if name in SMALLEST for i in range(len(SMALLEST[name]))]


def run_script(name: str, argv: list[str], cwd: Path, records: Path) -> subprocess.CompletedProcess:
    """``python benchmarks/NAME ARGV`` from ``cwd``, its record going into ``records``."""
    env = {**os.environ, "PIEZOTRACK_RECORDS_DIR": str(records), "PIEZOTRACK_RECORD_NOTE": "tests/benchmarks"}
    return subprocess.run(
        [sys.executable, str(BENCHMARKS / name), *argv],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
    )


_NUMBER = re.compile(r"(?<![\w.])[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|\b(?:nan|inf|infinity)\b", re.IGNORECASE)


def numbers(cell: Any) -> list[float]:
    """The figures in a record's cell: a number, or the numbers written in its text (nan and inf included).

    >>> numbers(0.25), numbers("0.0509 (0.0500-0.0522)"), numbers("n/a"), numbers("nan / 1.5*")
    ([0.25], [0.0509, 0.05, 0.0522], [], [nan, 1.5])
    """
    if isinstance(cell, bool):
        return []
    if isinstance(cell, (int, float)):
        return [float(cell)]
    if isinstance(cell, str):
        return [float(m) for m in _NUMBER.findall(cell)]
    if isinstance(cell, (list, tuple)):
        return [x for c in cell for x in numbers(c)]
    return []


def record_figures(record: dict) -> list[float]:
    """Every figure of a record: its tables' cells and its named values."""
    found = [x for t in record["tables"] for row in t["rows"] for cell in row for x in numbers(cell)]
    return found + [x for v in record["values"].values() for x in numbers(v["value"])]


def check_record(name: str, argv: list[str], records: Path, done: subprocess.CompletedProcess) -> dict:
    """The one record the run wrote, checked: its script and command, and figures, all finite."""
    report = f"{name} {' '.join(argv)}: exit {done.returncode}\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}"
    assert done.returncode == 0, report
    written = sorted(records.glob("*.json"))
    stem = name.removesuffix(".py")
    assert [p.name for p in written] in ([f"{stem}.json"], [f"{stem}.quick.json"]), (written, report)
    record = json.loads(written[0].read_text(encoding="utf-8"))
    assert record["script"] == stem and record["command"].startswith(f"python benchmarks/{name}"), record["command"]
    assert record["quick"] == ("--quick" in argv)
    figures = record_figures(record)
    assert figures, f"{name} recorded no figures: {record['tables']} {record['values']}"
    bad = [x for x in figures if not math.isfinite(x)]
    assert not bad, f"{name} recorded {len(bad)} figure(s) that are not finite: {record['tables']}"
    return record


@pytest.fixture(scope="module")
def bandwidth(tmp_path_factory) -> tuple[Path, Path, subprocess.CompletedProcess]:
    """The one ``tracking_bandwidth.py --quick`` run: its output folder, its records folder, its process."""
    root = tmp_path_factory.mktemp("bandwidth")
    out, records = root / "out", root / "records"
    argv = [a.replace("{bandwidth}", str(out)) for a in SMALLEST["tracking_bandwidth.py"][0]]
    return out, records, run_script("tracking_bandwidth.py", argv, root, records)


def test_every_script_has_a_smallest_size():
    files = _files()
    assert len(files) >= 19, files
    scripts = {n for n in files if _is_script(n)}
    assert set(files) - scripts == HELPERS, "a module without a __main__ block is no script: list it in HELPERS"
    missing = sorted(scripts - set(SMALLEST) - {RENDERER})
    assert not missing, f"give the smallest-size options of {missing} in SMALLEST"
    for helper in HELPERS:
        users = [n for n in SMALLEST if f"from {helper.removesuffix('.py')} import" in (BENCHMARKS / n).read_text()]
        assert users, f"{helper} is imported by no script that runs here"


def test_no_script_changes_the_import_path():
    """What scripts share is imported as the library (or from beside them, for the benchmark plumbing)."""
    for name in _files() + ["_records.py"]:
        text = (BENCHMARKS / name).read_text(encoding="utf-8")
        assert "sys.path" not in text, f"{name} changes sys.path"


@pytest.mark.parametrize(("name", "which"), _runs(), ids=[f"{n}-{i}" for n, i in _runs()])
def test_script_runs_at_its_smallest_size(name, which, tmp_path, request):
    for module in NEEDS.get(name, ()):
        if os.environ.get("PIEZOTRACK_REQUIRE_EXTRAS") != "1":
            pytest.importorskip(module)
    given = SMALLEST[name][which]
    shared = name == "tracking_bandwidth.py" or any("{bandwidth}" in a for a in given)
    out, bandwidth_records, bandwidth_run = request.getfixturevalue("bandwidth") if shared else (None,) * 3
    argv = [a.replace("{tmp}", str(tmp_path)).replace("{bandwidth}", str(out)) for a in given]
    if name == "tracking_bandwidth.py":  # run once by the fixture, its outputs shared
        check_record(name, argv, bandwidth_records, bandwidth_run)
        assert (out / "tracking_bandwidth.json").is_file() and (out / "tracking_bandwidth.png").is_file()
        return
    if shared:
        assert bandwidth_run.returncode == 0, bandwidth_run.stderr[-3000:]
    records = tmp_path / "records"
    record = check_record(name, argv, records, run_script(name, argv, tmp_path, records))
    assert record["note"] == "tests/benchmarks"


def test_the_default_flow_helper(tmp_path):
    """benchmarks/default_flow.py, called directly: the CLI in this process, excite's recordings, train's estimator."""
    code = """
import default_flow as f
assert "[sampling]" in f.cli("plant", "show")
try:
    f.cli("plant", "show", "--set", "sensor.noise=1")
except SystemExit as exc:
    assert "unknown key sensor.noise" in str(exc), exc
else:
    raise AssertionError("a failing command must raise SystemExit")
recs = f.recordings(2, 0.2, seed=3)
assert [r.n for r in recs] == [2000, 2000] and {"reference", "actual"} <= set(recs[0].signals)
again = f.recordings(2, 0.2, seed=3)
assert (recs[1]["actual"] == again[1]["actual"]).all()
est = f.cli_estimator(recs, seed=1, epochs=2, threads=1)
assert est.train.epochs == 2 and est.train.threads == 1 and est.stroke_um[0] < recs[0]["reference"].min()
print("ok")
"""
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=BENCHMARKS, capture_output=True, text=True, timeout=TIMEOUT_S
    )
    assert done.returncode == 0 and done.stdout.strip() == "ok", done.stderr[-3000:]


def test_rendering_the_committed_records_changes_no_page(tmp_path):
    """render_results.py --committed gives docs/results/ as committed: no page is typed or stale."""
    out = tmp_path / "pages"
    done = subprocess.run(
        [sys.executable, str(BENCHMARKS / RENDERER), "--committed", "--out", str(out)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
    )
    assert done.returncode == 0, done.stderr
    results = REPO / "docs" / "results"
    rendered = {p.name: p.read_text(encoding="utf-8") for p in out.glob("*.md")}
    committed = {p.name: p.read_text(encoding="utf-8") for p in results.glob("*.md")}
    assert rendered.keys() == committed.keys()
    changed = sorted(n for n in rendered if rendered[n] != committed[n])
    assert not changed, f"docs/results/ differs from its records: rerun python benchmarks/{RENDERER} --committed"
