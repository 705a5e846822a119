"""Where a sweep keeps its results: one JSON file per trial, one tidy table, its plots.

``DIR/trials/<key>.json`` holds a finished trial's result (written
atomically, so a killed sweep leaves whole files or none); a sweep
restarted on the same ``DIR`` reruns only the trials whose file is missing,
unreadable, for other parameters, or failed. ``DIR/results.csv`` is one row
per trial x trajectory (:data:`~piezotrack.sweep.trial.COLUMNS`).
"""

from __future__ import annotations

import csv
import io
import json
import logging
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from piezotrack.io.atomic import atomic_write_text
from piezotrack.sweep.trial import COLUMNS

__all__ = ["load_done", "read_trial", "trial_path", "write_results", "write_summary", "write_trial"]

log = logging.getLogger(__name__)


def trial_path(out: str | os.PathLike, key: str) -> Path:
    """``DIR/trials/<key>.json``."""
    return Path(out) / "trials" / f"{key}.json"


def write_trial(out: str | os.PathLike, result: Mapping[str, Any]) -> Path:
    """Write one trial's result atomically; NaN becomes null."""
    path = trial_path(out, result["key"])
    atomic_write_text(path, json.dumps(_no_nan(result), indent=1, sort_keys=True) + "\n")
    return path


def _no_nan(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, Mapping):
        return {k: _no_nan(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_no_nan(v) for v in value]
    return value


def read_trial(out: str | os.PathLike, key: str, params: Mapping[str, Any]) -> dict[str, Any] | None:
    """The stored result of trial ``key`` if it is whole, for exactly ``params`` and ok; else None."""
    path = trial_path(out, key)
    try:
        result = json.loads(path.read_text())
    except FileNotFoundError:
        return None
    except (OSError, ValueError) as exc:
        log.warning("%s is unreadable (%s); its trial runs again", path, exc)
        return None
    if (
        not isinstance(result, dict)
        or result.get("key") != key
        or result.get("params") != json.loads(json.dumps(params))
    ):
        log.warning("%s is not the result of this trial's parameters; it runs again", path)
        return None
    if result.get("status") != "ok":
        log.info("%s recorded a failure (%s); it runs again", path, result.get("error"))
        return None
    return result


def load_done(out: str | os.PathLike, trials: Iterable[Any]) -> dict[str, dict[str, Any]]:
    """The trials of ``trials`` already finished under ``out``, by key."""
    done = {}
    for t in trials:
        result = read_trial(out, t.key, t.params)
        if result is not None:
            done[t.key] = result
    return done


def _cell(value: Any) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return ""
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


def write_results(out: str | os.PathLike, results: Sequence[Mapping[str, Any]]) -> Path:
    """``DIR/results.csv``: every row of ``results`` (in order), written atomically."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(COLUMNS)
    for result in results:
        for row in result["rows"]:
            writer.writerow([_cell(row.get(c)) for c in COLUMNS])
    path = Path(out) / "results.csv"
    atomic_write_text(path, buffer.getvalue())
    return path


def write_summary(out: str | os.PathLike, results: Sequence[Mapping[str, Any]]) -> Path:
    """``DIR/summary.md``: per plant, method label, settings and trajectory, the mean over seeds of
    the measured erms, plain PID's erms, how many times below PID it is, and erms over the
    sensor-noise rms (the noise floor)."""
    groups: dict[tuple, list[Mapping[str, Any]]] = {}
    failed: dict[tuple, int] = {}
    for result in results:
        for row in result["rows"]:
            group = (row["plant"], row["label"], row["settings"], row["trajectory"])
            if row.get("status") == "ok":
                groups.setdefault(group, []).append(row)
            else:
                failed[group] = failed.get(group, 0) + 1
                groups.setdefault(group, [])
    lines = [
        "| plant | method | settings | trajectory | seeds ok | erms (µm) | PID erms (µm) | x below PID | "
        "erms / noise rms |",
        "|---|---|---|---|---|---|---|---|---|",
    ]

    def mean(rows: list, key: str) -> float:
        values = [float(r[key]) for r in rows if r.get(key) is not None and math.isfinite(float(r[key]))]
        return sum(values) / len(values) if values else math.nan

    for group, rows in groups.items():
        erms, pid = mean(rows, "erms_um"), mean(rows, "pid_erms_um")
        noise = mean(rows, "noise_rms_um")
        below = pid / erms if erms > 0 else math.nan
        settings = "" if group[2] == "{}" else group[2].replace("|", "/")
        ok = f"{len(rows)}" + (f" ({failed[group]} failed)" if group in failed else "")
        lines.append(
            f"| {group[0]} | {group[1]} | {settings} | {group[3]} | {ok} | {_cell(erms)} | {_cell(pid)} | "
            f"{_cell(below)} | {_cell(erms / noise if noise > 0 else math.nan)} |"
        )
    path = Path(out) / "summary.md"
    atomic_write_text(path, "\n".join(lines) + "\n")
    return path
