"""What piezotrack sees in a data file: :func:`inspect_file` and its :class:`FileReport`.

The columns and what each is read as (or why it is left out), the units and the
conversions applied, the sample rate and its jitter, per-signal ranges, NaNs,
the trajectories, the problems that would make reading refuse the file, and
which commands could use it. The ``piezotrack inspect`` command prints it.

Examples
--------
>>> import tempfile, pathlib
>>> p = pathlib.Path(tempfile.mkdtemp()) / "run.csv"
>>> _ = p.write_text("t;y_mm\\n0;0,001\\n0,5;0,002\\n1;0,003\\n")
>>> report = inspect_file(p, ReadOptions(mapping={"t": "time_s", "y_mm": "actual_mm"}))
>>> report.rate_hz, report.signals[0].signal, report.signals[0].max
(2.0, 'actual', 3.0)
>>> [c.command for c in report.commands if c.usable]
[]
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from piezotrack.errors import DataError
from piezotrack.io.columns import ID_COLUMN, SIGNAL_OF_COLUMN, TIME_COLUMN, PathLike
from piezotrack.io.files import read_table, split_table
from piezotrack.io.layout import ReadOptions
from piezotrack.io.names import suggest_mapping
from piezotrack.trajectory import SIGNAL_UNITS

__all__ = ["ColumnReport", "CommandUse", "FileReport", "SignalStats", "TrajectoryReport", "inspect_file"]

#: What each command needs, in signals; ``identify`` is an open-loop identification
#: (voltage in, position out).
COMMAND_NEEDS: dict[str, tuple[str, ...]] = {
    "train": ("reference", "actual"),
    "compensate": ("desired",),
    "evaluate": ("desired", "actual"),
    "simulate": ("reference",),
    "identify (open loop)": ("voltage", "actual"),
}


@dataclasses.dataclass(frozen=True)
class ColumnReport:
    """One column (variable, dataset) of the file and how it is read."""

    source: str  # the file's name
    column: str | None  # ours, or None when left out
    role: str  # "time", "signal actual", "trajectory id", or why it is left out
    unit: str  # the unit it is read in ("" when none)
    conversion: str  # e.g. "x1000 to um", or ""


@dataclasses.dataclass(frozen=True)
class SignalStats:
    """Range of one signal over the whole file, after conversion (µm, V)."""

    signal: str
    unit: str
    min: float
    max: float
    rms: float
    nans: int  # non-finite values (NaN or inf)


@dataclasses.dataclass(frozen=True)
class TrajectoryReport:
    """One trajectory: its name, samples, duration (s), rate (Hz) and jitter."""

    name: str
    n: int
    duration_s: float
    rate_hz: float
    jitter: float  # max |step - median step| / median step


@dataclasses.dataclass(frozen=True)
class CommandUse:
    """Whether a command could use the file, and what it lacks."""

    command: str
    usable: bool
    missing: tuple[str, ...]


@dataclasses.dataclass(frozen=True)
class FileReport:
    """What piezotrack sees in a data file; see :func:`inspect_file`."""

    path: str
    layout: str
    columns: tuple[ColumnReport, ...]
    conversions: tuple[str, ...]
    n_samples: int
    rate_hz: float  # NaN when the trajectories differ or time is not increasing
    jitter: float  # the largest over the trajectories
    duration_s: float  # summed over the trajectories
    signals: tuple[SignalStats, ...]
    trajectories: tuple[TrajectoryReport, ...]
    problems: tuple[str, ...]
    commands: tuple[CommandUse, ...]
    #: Read options that would fix a problem or place more columns, by keyword (as
    #: :attr:`piezotrack.errors.PiezotrackError.suggest`): ``{"mapping": "Position [mm]=actual_mm"}``.
    suggest: dict[str, str] = dataclasses.field(default_factory=dict)
    #: Readings that look implausible (a slow loop, a stroke of a few nm), each with the
    #: read options that would fix it (keyword -> value).
    warnings: tuple[tuple[str, dict[str, str]], ...] = ()


def _runs(table, n: int, default: str) -> list[tuple[int, int, str]]:
    if table.ids is None:
        return [(0, n, default)]
    codes, names = table.ids
    starts = [0, *(np.flatnonzero(codes[1:] != codes[:-1]) + 1).tolist(), n]
    return [(a, b, names[int(codes[a])]) for a, b in zip(starts[:-1], starts[1:], strict=True)]


def inspect_file(path: PathLike, options: ReadOptions | None = None) -> FileReport:
    """Read ``path`` as the other commands would, and report what is in it.

    Parameters
    ----------
    path : str or path-like
        A data file (any format :func:`~piezotrack.io.read_trajectories` reads).
    options : ReadOptions, optional
        How to read it.

    Returns
    -------
    FileReport
        Values that reading would refuse (NaNs, non-uniform time) are reported in
        ``problems`` rather than raised.

    Raises
    ------
    DataError
        If the file cannot be read at all (no such file, no header, bad field, an
        implausible unit, ...): the message says what to pass.
    """
    path = Path(path)
    options = options or ReadOptions()
    table = read_table(path, options, ())
    time = table.columns[TIME_COLUMN]
    n = int(time.shape[0])
    problems: list[str] = []
    suggest: dict[str, str] = {}
    try:
        trajs = split_table(path, table, None, 1e-3, options.rate_hz, options.resample_hz)
    except DataError as exc:
        problems.append(str(exc))
        suggest.update(exc.suggest)
        trajs = None
    runs = _runs(table, n, path.stem)
    reports = []
    for a, b, name in runs:
        t = time[a:b]
        with np.errstate(all="ignore"):  # inf - inf, inf / inf: described, not raised
            steps = np.diff(t)
            finite = steps[np.isfinite(steps)]
            span = float(t[-1] - t[0]) if b - a > 1 else 0.0
            if finite.size and np.median(finite) > 0:
                median = float(np.median(finite))
                jitter = float(np.max(np.abs(finite - median)) / median)
            else:
                jitter = float("nan")
            rate = (b - a - 1) / span if np.isfinite(span) and span > 0 else float("nan")
        if b - a > 1 and not (np.isfinite(span) and span > 0):
            label = f" (trajectory {name!r})" if table.ids is not None else ""
            problems.append(
                f"{path}: column {TIME_COLUMN}{label}: the time column does not advance to a finite "
                f"later time (first {float(t[0]) + table.time_offset!r} s, last "
                f"{float(t[-1]) + table.time_offset!r} s), so it gives no sample rate; time must "
                "increase from row to row"
            )
        reports.append(TrajectoryReport(name, b - a, span, rate, jitter))
    if trajs is not None:
        reports = [
            TrajectoryReport(tr.name, tr.n, tr.dt * (tr.n - 1), tr.rate_hz, r.jitter)
            for tr, r in zip(trajs, reports, strict=True)
        ]
    rates = [r.rate_hz for r in reports]
    same = bool(all(np.isfinite(rates)) and np.ptp(rates) <= 1e-6 * max(rates))
    signals = []
    for col, values in table.columns.items():
        if col == TIME_COLUMN:
            continue
        signal = SIGNAL_OF_COLUMN.get(col, col)
        good = values[np.isfinite(values)]
        signals.append(
            SignalStats(
                signal,
                SIGNAL_UNITS.get(signal, ""),
                float(good.min()) if good.size else float("nan"),
                float(good.max()) if good.size else float("nan"),
                float(np.sqrt(np.mean(good**2))) if good.size else float("nan"),
                int(values.size - good.size),
            )
        )
    present = {s.signal for s in signals}
    found = [*table.sources.values(), *(source for source, _ in table.ignored)]
    mapping = suggest_mapping(found, options)
    if mapping is not None and "mapping" not in suggest:
        suggest["mapping"] = mapping
    commands = tuple(
        CommandUse(cmd, not problems and set(needs) <= present, tuple(s for s in needs if s not in present))
        for cmd, needs in COMMAND_NEEDS.items()
    )
    return FileReport(
        path=str(path),
        layout=table.layout,
        columns=_columns(table, options),
        conversions=tuple(table.notes),
        n_samples=n,
        rate_hz=float(np.mean(rates)) if same else float("nan"),
        jitter=float(max(r.jitter for r in reports)),
        duration_s=float(sum(r.duration_s for r in reports)),
        signals=tuple(signals),
        trajectories=tuple(reports),
        problems=tuple(problems),
        commands=commands,
        suggest=suggest,
        warnings=tuple(table.warnings),
    )


def _columns(table, options: ReadOptions) -> tuple[ColumnReport, ...]:
    out = []
    for col, source in table.sources.items():
        if col == TIME_COLUMN:
            unit = table.declared.get(col) or options.time_unit or "s"
            conv = "" if unit == "s" else "to s"
            out.append(ColumnReport(source, col, "time", unit, conv))
        elif col == ID_COLUMN:
            out.append(ColumnReport(source, col, "trajectory id", "", ""))
        else:
            signal = SIGNAL_OF_COLUMN.get(col, col)
            native = SIGNAL_UNITS.get(signal, "")
            unit = options.units.get(signal) or table.declared.get(col) or native
            conv = "" if unit == native else f"to {native}"
            role = f"signal {signal}" if native else f"signal {signal} (no unit known)"
            out.append(ColumnReport(source, col, role, unit, conv))
    if table.ids is not None and ID_COLUMN not in table.sources:
        out.append(ColumnReport("(group names)", ID_COLUMN, "trajectory id", "", ""))
    if TIME_COLUMN not in table.sources and options.rate_hz is not None:
        out.append(ColumnReport("(none)", TIME_COLUMN, f"time from rate_hz {options.rate_hz:g} Hz", "s", ""))
    for source, why in table.ignored:
        out.append(ColumnReport(source, None, why, "", ""))
    return tuple(out)
