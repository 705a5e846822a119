"""Files with a trajectory id column: the fast path gives what the careful one gives, and refuses what it refuses."""

from __future__ import annotations

import numpy as np
import pytest

import piezotrack.io.csv_read as csv_read
from piezotrack.errors import DataError
from piezotrack.io import read_trajectories


def _rows(ids_first: bool, quote: bool = False, pad: str = "") -> list[str]:
    rows = []
    for k, name in enumerate(("runA", "runB", "runA2")):
        for i in range(40):
            t, r, y = i * 1e-4, 10 + k + 0.01 * i, 10.001 + k + 0.01 * i
            label = f'"{name}"' if quote else f"{pad}{name}{pad}"
            rows.append(f"{label},{t:.6g},{r:.6g},{y:.6g}" if ids_first else f"{t:.6g},{r:.6g},{y:.6g},{label}")
    return rows


def _write(path, rows, ids_first=True):
    header = "trajectory,time_s,reference_um,actual_um" if ids_first else "time_s,reference_um,actual_um,trajectory"
    path.write_text(header + "\n" + "\n".join(rows) + "\n")
    return path


def _both(path, monkeypatch):
    fast = read_trajectories(path)
    with monkeypatch.context() as m:
        m.setattr(csv_read, "_fast_ids", lambda *a: None)
        careful = read_trajectories(path)
    return fast, careful


@pytest.mark.parametrize("ids_first", [True, False])
@pytest.mark.parametrize("style", [{}, {"quote": True}, {"pad": " "}])
def test_the_fast_path_reads_what_the_converters_read(tmp_path, monkeypatch, ids_first, style):
    path = _write(tmp_path / "runs.csv", _rows(ids_first, **style), ids_first)
    fast, careful = _both(path, monkeypatch)
    assert [t.name for t in fast] == [t.name for t in careful] == ["runA", "runB", "runA2"]
    for a, b in zip(fast, careful, strict=True):
        np.testing.assert_array_equal(a["actual"], b["actual"])
        np.testing.assert_array_equal(a["reference"], b["reference"])
        assert a.dt == b.dt


def test_ids_are_coded_across_blocks_in_order_of_first_appearance(tmp_path, monkeypatch):
    monkeypatch.setattr(csv_read, "_BLOCK", 7)  # ids spanning many blocks
    path = _write(tmp_path / "runs.csv", _rows(True))
    assert [t.name for t in read_trajectories(path)] == ["runA", "runB", "runA2"]


@pytest.mark.parametrize(
    "bad, what",
    [
        ("runB,0.0049,11.5,11.5,99", "5 fields"),  # one field too many: never silently dropped
        ("runB,0.0049,11.5", "3 fields"),  # one too few
        ("runB,0.0049,11.5,abc", "abc"),  # not a number
    ],
)
def test_a_malformed_row_is_refused_with_its_line(tmp_path, bad, what):
    rows = _rows(True)
    rows[50] = bad
    path = _write(tmp_path / "runs.csv", rows)
    with pytest.raises(DataError, match=what) as err:
        read_trajectories(path)
    assert "line 52" in str(err.value)
