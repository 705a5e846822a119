"""Every benchmark's figures as a stored record: value, command, commit, machine, load.

A benchmark script wires itself in with two lines::

    from _records import recorded

    @recorded
    def main() -> None:
        ...

:func:`recorded` runs ``main`` with its standard output copied into the record, and on
success writes ``benchmarks/records/<script>.json`` (or into ``$PIEZOTRACK_RECORDS_DIR``):
the command line, the git commit (and whether tracked files differed from it), the date,
the machine (platform, processor, CPU count, Python), the load averages at the start and
the end beside the CPU count and whether that counts as idle (:func:`idle`), the wall
time, the printed output, and the figures: every pipe table the script printed
(``| a | b |`` rows under a ``|---|`` line) is parsed into a table, and a script may add
its own with :func:`table` and :func:`value` (or write none with :func:`discard`). A
``--quick`` run (a check that the script runs, whose numbers mean nothing) is written as
``<script>.quick.json``. A note for the
record (e.g. what else ran on the machine) can be given in ``$PIEZOTRACK_RECORD_NOTE``.
``benchmarks/render_results.py`` renders the records into ``docs/results/``.

A failing or interrupted run (an exception, a non-zero exit) writes nothing, and
``--help`` writes nothing.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import functools
import io
import json
import os
import platform
import re
import shlex
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

__all__ = ["IDLE_RULE", "Record", "current", "discard", "idle", "parse_pipe_tables", "recorded", "table", "value"]

#: Version of the record layout; the renderer refuses records of another.
SCHEMA = 1

#: Where records go unless ``$PIEZOTRACK_RECORDS_DIR`` says otherwise.
RECORDS_DIR = Path(__file__).resolve().parent / "records"

#: The repository the commit is read from.
REPO = Path(__file__).resolve().parent.parent

#: When a machine counts as idle, in words (:func:`idle` implements it).
IDLE_RULE = (
    "idle when the 1-minute load average was at most 0.25 per CPU at the start, and at most 0.25 per CPU "
    "plus 1 (the benchmark's own process) at the end"
)

_active: list[Record] = []


def idle(load_start: Sequence[float], load_end: Sequence[float], cpus: int) -> bool:
    """Whether the machine was idle by :data:`IDLE_RULE` (1-minute load averages, CPU count).

    >>> idle((0.1, 0.2, 0.3), (1.2, 0.5, 0.3), 2)
    True
    >>> idle((3.9, 3.0, 2.5), (4.8, 3.2, 2.6), 2)
    False
    """
    return load_start[0] <= 0.25 * cpus and load_end[0] <= 0.25 * cpus + 1.0


def _git(*args: str) -> str | None:
    try:
        done = subprocess.run(["git", "-C", str(REPO), *args], capture_output=True, text=True, timeout=20)
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout.strip() if done.returncode == 0 else None


def _loadavg() -> list[float]:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:  # not on this platform
        return []


_SEPARATOR = re.compile(r"^\|(\s*:?-{3,}:?\s*\|)+\s*$")


def _cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def parse_pipe_tables(text: str) -> list[dict[str, Any]]:
    """Every Markdown pipe table in ``text``: ``{"title", "columns", "rows"}`` each, cells as printed.

    The title is the nearest non-empty line above the table that is not part of it (or "").

    >>> t = parse_pipe_tables("sizes\\n| a | b |\\n|---|---|\\n| 1 | 2 |\\n\\ndone")
    >>> t == [{"title": "sizes", "columns": ["a", "b"], "rows": [["1", "2"]]}]
    True
    """
    lines = text.splitlines()
    out = []
    i = 0
    while i < len(lines) - 1:
        if lines[i].lstrip().startswith("|") and _SEPARATOR.match(lines[i + 1].strip()):
            columns = _cells(lines[i])
            title = next((lines[j].strip() for j in range(i - 1, -1, -1) if lines[j].strip()), "")
            rows, j = [], i + 2
            while j < len(lines) and lines[j].lstrip().startswith("|"):
                rows.append(_cells(lines[j]))
                j += 1
            out.append({"title": title, "columns": columns, "rows": rows})
            i = j
        else:
            i += 1
    return out


class _Tee(io.TextIOBase):
    """Writes to the real stream and keeps a copy."""

    def __init__(self, stream: Any) -> None:
        self.stream, self.copy = stream, io.StringIO()

    def write(self, text: str) -> int:
        self.copy.write(text)
        return self.stream.write(text)

    def flush(self) -> None:
        self.stream.flush()

    def isatty(self) -> bool:
        return self.stream.isatty()

    @property
    def encoding(self) -> str:  # type: ignore[override]
        return getattr(self.stream, "encoding", "utf-8")


class Record:
    """One run of a benchmark script, filled in while it runs and written when it ends."""

    def __init__(self, script: str | os.PathLike, argv: Sequence[str]) -> None:
        self.script = Path(script).resolve()
        self.argv = list(argv)
        self.started = _dt.datetime.now(_dt.timezone.utc)
        self.load_start = _loadavg()
        self.clock = time.perf_counter()
        self.tables: list[dict[str, Any]] = []
        self.values: dict[str, dict[str, Any]] = {}
        self.keep = True

    @property
    def name(self) -> str:
        return self.script.stem

    @property
    def quick(self) -> bool:
        return "--quick" in self.argv

    def command(self) -> str:
        try:
            where = self.script.relative_to(REPO)
        except ValueError:
            where = self.script
        return shlex.join(["python", str(where), *self.argv])

    def as_dict(self, output: str) -> dict[str, Any]:
        cpus = os.cpu_count() or 1
        load_end = _loadavg()
        status = _git("status", "--porcelain", "--untracked-files=no")
        return {
            "schema": SCHEMA,
            "script": self.name,
            "command": self.command(),
            "argv": self.argv,
            "quick": self.quick,
            "commit": _git("rev-parse", "HEAD"),
            "tracked_files_changed": None if status is None else len(status.splitlines()),
            "date": self.started.isoformat(timespec="seconds"),
            "wall_s": round(time.perf_counter() - self.clock, 3),
            "machine": {
                "platform": platform.platform(),
                "processor": platform.processor() or platform.machine(),
                "cpu_count": cpus,
                "python": platform.python_version(),
            },
            "load": {
                "start": self.load_start,
                "end": load_end,
                "cpu_count": cpus,
                "idle": idle(self.load_start, load_end, cpus) if self.load_start and load_end else None,
                "rule": IDLE_RULE,
            },
            "note": os.environ.get("PIEZOTRACK_RECORD_NOTE", ""),
            "tables": [*self.tables, *parse_pipe_tables(output)],
            "values": self.values,
            "output": output,
        }

    def path(self) -> Path:
        folder = Path(os.environ.get("PIEZOTRACK_RECORDS_DIR") or RECORDS_DIR)
        return folder / (f"{self.name}.quick.json" if self.quick else f"{self.name}.json")

    def write(self, output: str) -> Path:
        path = self.path()
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(self.as_dict(output), indent=1, default=_jsonable) + "\n", encoding="utf-8")
        tmp.replace(path)
        return path


def _jsonable(x: Any) -> Any:
    if hasattr(x, "item"):  # numpy scalars
        return x.item()
    if hasattr(x, "tolist"):
        return x.tolist()
    return str(x)


def current() -> Record | None:
    """The record of the running benchmark (None outside :func:`recorded`)."""
    return _active[-1] if _active else None


def discard() -> None:
    """Write no record for this run (e.g. a mode that only redraws a figure from an earlier run)."""
    rec = current()
    if rec is not None:
        rec.keep = False


def table(title: str, columns: Sequence[str], rows: Sequence[Sequence[Any]]) -> None:
    """Add a table of figures to the running benchmark's record (nothing outside :func:`recorded`)."""
    rec = current()
    if rec is not None:
        rec.tables.append({"title": title, "columns": list(columns), "rows": [list(r) for r in rows]})


def value(name: str, x: Any, unit: str = "") -> None:
    """Add one named figure (with its unit) to the running benchmark's record."""
    rec = current()
    if rec is not None:
        rec.values[name] = {"value": x, "unit": unit}


def recorded(main: Callable[..., Any]) -> Callable[..., Any]:
    """Run ``main`` as a recorded benchmark: stdout copied, the record written when it succeeds."""
    script = sys.modules[main.__module__].__dict__.get("__file__") or sys.argv[0]

    @functools.wraps(main)
    def run(*args: Any, **kwargs: Any) -> Any:
        argv = list(args[0]) if args and args[0] is not None else sys.argv[1:]
        rec = Record(script, argv)
        tee = _Tee(sys.stdout)
        _active.append(rec)
        try:
            with contextlib.redirect_stdout(tee):
                result = main(*args, **kwargs)
        except SystemExit as exc:
            if exc.code not in (0, None) or "--help" in rec.argv or "-h" in rec.argv:
                raise
            result = 0
        finally:
            _active.pop()
        if result not in (0, None) or not rec.keep:
            return result
        path = rec.write(tee.copy.getvalue())
        print(f"record: {path}", file=sys.stderr)
        return result

    return run
