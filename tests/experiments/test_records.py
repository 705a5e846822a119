"""Benchmark records (benchmarks/_records.py) and the pages rendered from them (benchmarks/render_results.py)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"


@pytest.fixture
def records(monkeypatch):
    monkeypatch.syspath_prepend(str(BENCHMARKS))
    import _records

    return _records


@pytest.fixture
def render(monkeypatch):
    monkeypatch.syspath_prepend(str(BENCHMARKS))
    import render_results

    return render_results


def fake_record(**changes) -> dict:
    record = {
        "schema": 1,
        "script": "fake_bench",
        "command": "python benchmarks/fake_bench.py --size 3",
        "argv": ["--size", "3"],
        "quick": False,
        "commit": "0123456789abcdef0123456789abcdef01234567",
        "tracked_files_changed": 2,
        "date": "2026-12-22T00:00:00+00:00",
        "wall_s": 12.5,
        "machine": {"platform": "Linux-test", "processor": "x86_64", "cpu_count": 2, "python": "3.12.0"},
        "load": {
            "start": [3.5, 3.0, 2.0],
            "end": [4.1, 3.2, 2.1],
            "cpu_count": 2,
            "idle": False,
            "rule": "idle when ...",
        },
        "note": "shared with other jobs",
        "tables": [{"title": "speed", "columns": ["size", "seconds"], "rows": [["3", "0.25"], ["4", "0.5"]]}],
        "values": {"throughput": {"value": 1.75, "unit": "M samples/s"}},
        "output": "| size | seconds |\n|---|---|\n| 3 | 0.25 |\n",
    }
    record.update(changes)
    return record


def test_pipe_tables_are_parsed_with_their_title(records):
    text = "size quick: 4 recordings\n\n| threads | idle s |\n|---|---|\n| 1 | 2.5 |\n| 2 | 1.5 |\ndone\n"
    assert records.parse_pipe_tables(text) == [
        {"title": "size quick: 4 recordings", "columns": ["threads", "idle s"], "rows": [["1", "2.5"], ["2", "1.5"]]}
    ]
    assert records.parse_pipe_tables("a | b\nno table here") == []


def test_renderer_writes_a_page_per_record_and_an_index(tmp_path, render):
    folder = tmp_path / "records"
    folder.mkdir()
    (folder / "fake_bench.json").write_text(json.dumps(fake_record()))
    (folder / "fake_bench.quick.json").write_text(
        json.dumps(fake_record(quick=True, load={**fake_record()["load"], "idle": True}))
    )
    out = tmp_path / "results"
    out.mkdir()
    stale = out / "gone_bench.md"
    stale.write_text(render.MARK + "\n\n# an old page\n")
    kept = out / "hand_written.md"
    kept.write_text("# not ours\n")
    written = render.render(folder, out)
    assert sorted(p.name for p in written) == ["benchmarks.md", "fake_bench.md", "fake_bench.quick.md"]
    assert not stale.exists() and kept.exists()
    page = (out / "fake_bench.md").read_text()
    assert page.startswith(render.MARK)
    source = f"From `{folder / 'fake_bench.json'}`, command `python benchmarks/fake_bench.py --size 3`."
    assert page.count(source) == 3  # the table, the figures, the printed output: each says where it came from
    assert "| size | seconds |\n|---|---|\n| 3 | 0.25 |\n| 4 | 0.5 |" in page
    assert "| throughput | 1.75 | M samples/s |" in page
    assert "**under load**: 1-minute load average 3.5 at the start and 4.1 at the end on 2 CPUs" in page
    assert "`0123456789abcdef0123456789abcdef01234567` with 2 tracked file(s) changed" in page
    assert "Note: shared with other jobs" in page
    quick = (out / "fake_bench.quick.md").read_text()
    assert "its numbers mean nothing" in quick and "idle: 1-minute load average" in quick
    index = (out / render.INDEX).read_text()
    assert "[fake_bench](fake_bench.md)" in index and "[fake_bench (quick)](fake_bench.quick.md)" in index
    assert "under load" in index and "0123456789" in index


def test_renderer_refuses_another_schema(tmp_path, render):
    (tmp_path / "x.json").write_text(json.dumps(fake_record(schema=99)))
    with pytest.raises(SystemExit, match="schema 99"):
        render.render(tmp_path, tmp_path / "out")


def test_idle_rule(records):
    assert records.idle([0.3, 0.1, 0.1], [1.4, 0.5, 0.2], 2)
    assert not records.idle([0.6, 0.1, 0.1], [1.0, 0.5, 0.2], 2)
    assert not records.idle([0.1, 0.1, 0.1], [1.6, 0.5, 0.2], 2)


def _run(script: str, *argv: str, folder: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PIEZOTRACK_RECORDS_DIR": str(folder), "PIEZOTRACK_RECORD_NOTE": "from the test"}
    return subprocess.run(
        [sys.executable, str(BENCHMARKS / script), *argv], capture_output=True, text=True, env=env, timeout=300
    )


def test_a_cheap_benchmark_writes_its_record(tmp_path):
    """cli_startup.py at its smallest size: the record holds its figures, command, commit, machine and load."""
    done = _run("cli_startup.py", "--runs", "1", folder=tmp_path)
    assert done.returncode == 0, done.stderr
    record = json.loads((tmp_path / "cli_startup.json").read_text())
    assert record["schema"] == 1 and record["script"] == "cli_startup"
    assert record["command"] == "python benchmarks/cli_startup.py --runs 1"
    assert record["commit"] is None or len(record["commit"]) == 40
    assert record["machine"]["cpu_count"] == os.cpu_count()
    load = record["load"]
    assert len(load["start"]) == 3 and len(load["end"]) == 3 and isinstance(load["idle"], bool)
    assert load["cpu_count"] == os.cpu_count() and "per CPU" in load["rule"]
    assert record["note"] == "from the test"
    (startup,) = record["tables"]
    assert startup["columns"] == ["command", "median s", "fastest s"]
    assert [row[0] for row in startup["rows"]] == [
        "piezotrack plant show",
        "piezotrack simulate --help",
        'python -c "import numpy"',
    ]
    assert all(isinstance(row[1], float) and row[1] > 0 for row in startup["rows"])
    assert "median s" in record["output"]  # the printed output, as printed
    assert "median s" in done.stdout  # still printed too


def test_help_and_failures_write_no_record(tmp_path):
    assert _run("cli_startup.py", "--help", folder=tmp_path).returncode == 0
    assert _run("cli_startup.py", "--runs", "0", folder=tmp_path).returncode != 0
    assert list(tmp_path.iterdir()) == []


#: Files in benchmarks/ that are no benchmark script: the helpers and the renderer.
NOT_RECORDED = {"_records.py", "render_results.py", "default_flow.py"}


def test_every_benchmark_script_writes_a_record():
    scripts = sorted(p for p in BENCHMARKS.glob("*.py") if p.name not in NOT_RECORDED)
    assert len(scripts) >= 16
    unwired = [p.name for p in scripts if "\n@recorded\ndef main(" not in p.read_text(encoding="utf-8")]
    assert not unwired, f"benchmark scripts that write no record: {unwired}"


def test_committed_renders_only_tracked_records(tmp_path, render):
    """--committed: the repository's own records folder, less the records git does not track."""
    out = tmp_path / "pages"
    render.render(BENCHMARKS / "records", out, committed=True)
    tracked = render._tracked(BENCHMARKS / "records")
    assert {p.name for p in out.glob("*.md")} == {render.INDEX} | {p.stem + ".md" for p in tracked}
