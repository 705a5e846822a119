"""Trajectory data files: delimited text, MATLAB ``.mat`` (v5 to v7.3), ``.npz`` and HDF5.

The exchange format is CSV with one header row and one row per sample. The
columns are ``time_s`` (required), ``desired_um``, ``reference_um``,
``actual_um`` and, where known, ``true_um``, ``voltage_V`` and ``trajectory``
(an id, integer or string, when several trajectories share one file; the rows
of one trajectory are contiguous). A file carries only the columns it has;
other numeric columns are read as signals under their own name, and text
columns nothing maps are left out. In ``.mat``, ``.npz`` and HDF5 files the
variables have the same names and are vectors (1-D, row or column).

A column becomes a signal by losing its unit suffix (``actual_um`` ->
``actual``, ``voltage_V`` -> ``voltage``), see
:func:`piezotrack.trajectory.column_name`. Files in other layouts are read
with :class:`~piezotrack.io.layout.ReadOptions`: a mapping from their names to
these (``{"t": "time_s"}``), the names of a headerless file's columns, columns
to ignore, the delimiter and decimal comma, the time unit or the sample rate,
and the units of the signals (converted to µm and V on reading). The layouts
are described in ``docs/file_formats.md``.

The format readers live in :mod:`.csv_read`, :mod:`.arrays_read` and
:mod:`.hdf5_read`, the names and the shared checks in :mod:`.columns` and
:mod:`.names`, units in :mod:`.units` and :mod:`.convert`; this module reads
(checks the values, splits a file into trajectories) and writes.

Every problem found on reading raises :class:`~piezotrack.errors.DataError`
naming the file, the column and the row: ``data row k`` counts data rows from
1 (in a text file the line number, header included, follows in brackets).
"""

from __future__ import annotations

import csv
import logging
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from piezotrack.errors import ConfigError, DataError
from piezotrack.io.arrays_read import read_mat, read_npz, table_from_arrays
from piezotrack.io.atomic import atomic_write
from piezotrack.io.columns import (
    HDF5_SUFFIXES,
    ID_COLUMN,
    KNOWN_COLUMNS,
    READ_SUFFIXES,
    SIGNAL_OF_COLUMN,
    TEXT_SUFFIXES,
    TIME_COLUMN,
    WRITE_SUFFIXES,
    PathLike,
    Table,
    check_mapping,
    check_required,
    column_label,
    is_real,
    listing,
    parse_mapping,
)
from piezotrack.io.convert import convert
from piezotrack.io.csv_read import read_csv
from piezotrack.io.hdf5_read import read_hdf5
from piezotrack.io.layout import MAX_GAP_STEPS, ReadOptions
from piezotrack.trajectory import Trajectory, column_name

__all__ = [
    "ReadOptions",
    "ID_COLUMN",
    "KNOWN_COLUMNS",
    "READ_SUFFIXES",
    "TIME_COLUMN",
    "WRITE_SUFFIXES",
    "parse_mapping",
    "read_trajectories",
    "read_trajectory",
    "write_trajectories",
    "write_trajectory",
]


logger = logging.getLogger(__name__)

#: Signals whose columns come first when writing, in this order; others follow sorted.
_FIRST_SIGNALS = ("desired", "reference", "actual", "true", "voltage")
_CHUNK = 65536  # rows formatted at a time when writing CSV


# --------------------------------------------------------------------------- reading


def read_trajectories(
    path: PathLike,
    *,
    mapping: Mapping[str, str] | None = None,
    expected_rate_hz: float | None = None,
    rate_tol: float = 1e-3,
    required: Sequence[str] = (),
    options: ReadOptions | None = None,
) -> list[Trajectory]:
    """Read the trajectories in a delimited text, ``.mat``, ``.npz`` or HDF5 file.

    Parameters
    ----------
    path : str or path-like
        The file; its suffix picks the format: ``.csv``, ``.txt``, ``.tsv``, ``.dat``
        (delimited text), ``.mat``, ``.npz``, ``.h5``, ``.hdf5``.
    mapping : mapping of str to str, optional
        From the file's column (variable) names to the known columns, e.g.
        ``{"t": "time_s", "y_meas": "actual_um"}``; see :func:`parse_mapping`. The same
        as ``options.mapping`` (give one of them).
    expected_rate_hz : float, optional
        The sample rate the data must have, Hz (within ``rate_tol``, relative).
    rate_tol : float
        Relative tolerance on each time step against the median step, and on
        the sample rate against ``expected_rate_hz`` and ``options.rate_hz``.
    required : sequence of str
        Signals that must be present, e.g. ``("reference", "actual")``.
    options : ReadOptions, optional
        How to read a file in another layout: names of a headerless file's columns,
        columns to ignore, delimiter, decimal comma, time unit or sample rate, units
        (converted to µm and V on reading); see :class:`~piezotrack.io.ReadOptions`.

    Returns
    -------
    list of Trajectory
        In file order. Each has ``dt`` (s) from the time column (its mean step),
        ``t0`` (s) its first time, and ``name`` its id, or the file stem when the
        file has no ``trajectory`` column (an HDF5 group names its trajectory).

    Raises
    ------
    DataError
        The file is missing or malformed, misses a required column, has the wrong
        rate, or values in an implausible unit.
    ConfigError
        A bad ``mapping``, ``rate_tol``, ``expected_rate_hz``, ``required`` or option.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "run.csv"
    >>> _ = p.write_text("t,y\\n0,1.5\\n0.001,2.5\\n0.002,3.5\\n")
    >>> tr, = read_trajectories(p, mapping={"t": "time_s", "y": "actual_um"})
    >>> tr.name, tr.rate_hz, tr["actual"].tolist()
    ('run', 1000.0, [1.5, 2.5, 3.5])

    A headerless export with an index column, time in ms and positions in mm:

    >>> _ = p.write_text("1;0;0,0015\\n2;0,2;0,0025\\n3;0,4;0,0035\\n")
    >>> opts = ReadOptions(columns="index,time_s,actual_um", ignore="index",
    ...                    time_unit="ms", units={"actual": "mm"})
    >>> tr, = read_trajectories(p, options=opts)
    >>> tr.rate_hz, tr["actual"].round(9).tolist()
    (5000.0, [1.5, 2.5, 3.5])
    """
    path = Path(path)
    required = check_required(required)
    if not (is_real(rate_tol) and 0 <= rate_tol < 1):
        raise ConfigError(f"rate_tol must be a relative tolerance in [0, 1), got {rate_tol!r}")
    if expected_rate_hz is not None and not (is_real(expected_rate_hz) and expected_rate_hz > 0):
        raise ConfigError(f"expected_rate_hz must be a positive sample rate in Hz, got {expected_rate_hz!r}")
    if options is not None and not isinstance(options, ReadOptions):
        raise ConfigError(f"options must be a ReadOptions, got {type(options).__name__}")
    options = (options or ReadOptions()).with_mapping(check_mapping(mapping))
    table = read_table(path, options, required)
    return split_table(path, table, expected_rate_hz, rate_tol, options.rate_hz, options.resample_hz)


def read_table(path: Path, options: ReadOptions, required: tuple[str, ...]) -> Table:
    """The columns of a file, named, converted to s, µm and V, before the value checks."""
    suffix = path.suffix.lower()
    if path.is_dir():
        raise DataError(f"{path}: is a folder, not a data file; give a file ({', '.join(READ_SUFFIXES)})")
    if suffix not in READ_SUFFIXES:
        raise DataError(
            f"{path}: unsupported file type {path.suffix or '(no suffix)'!r}; accepted: {', '.join(READ_SUFFIXES)}"
        )
    if not path.exists():
        raise DataError(f"{path}: no such file")
    try:
        size = path.stat().st_size
    except OSError as exc:
        raise DataError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    if size == 0:
        raise DataError(
            f"{path}: the file is empty; expected a header row such as "
            "'time_s,reference_um,actual_um' and one row per sample"
        )
    try:
        if suffix in TEXT_SUFFIXES:
            table = read_csv(path, options, required)
        elif suffix in HDF5_SUFFIXES:
            table = read_hdf5(path, options, required)
        else:
            members, load = read_mat(path) if suffix == ".mat" else read_npz(path)
            table = table_from_arrays(path, members, options, required, load=load)
            table.layout = "MATLAB file" if suffix == ".mat" else "NumPy .npz archive"
    except PermissionError as exc:
        raise DataError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    if suffix not in TEXT_SUFFIXES:
        unused = [
            key
            for key, value in (
                ("columns", options.columns),
                ("delimiter", options.delimiter),
                ("decimal", options.decimal),
            )
            if value
        ]
    else:
        unused = ["axis"] if options.axis is not None else []
    if unused:
        where = "for .mat, .npz and HDF5 files only" if unused == ["axis"] else "for delimited text files only"
        note = f"{', '.join(unused)}: {where}; not used here"
        logger.info("%s: %s", path, note)
        table.notes.append(note)
    return convert(path, table, options)


def read_trajectory(path: PathLike, **read: Any) -> Trajectory:
    """Read a file that holds exactly one trajectory.

    ``read`` takes the keywords of :func:`read_trajectories` (``mapping``,
    ``expected_rate_hz``, ``rate_tol``, ``required``, ``options``).

    Raises
    ------
    DataError
        As :func:`read_trajectories`, or when the file holds several trajectories.
    """
    found = read_trajectories(path, **read)
    if len(found) != 1:
        names = ", ".join(repr(tr.name) for tr in found[:5]) + (", ..." if len(found) > 5 else "")
        raise DataError(
            f"{path}: holds {len(found)} trajectories ({names}) but one was expected; "
            "use read_trajectories to read them all"
        )
    return found[0]


def split_table(
    path: Path,
    table: Table,
    expected_rate_hz: float | None,
    rate_tol: float,
    rate_hz: float | None = None,
    resample_hz: float | None = None,
) -> list[Trajectory]:
    """Value checks, then one Trajectory per run of ids.

    ``rate_hz`` is the sample rate the reader was told (``--rate``); a time column
    must agree with it. ``resample_hz`` resamples each run onto a uniform grid
    (linear interpolation), see :class:`~piezotrack.io.ReadOptions`.
    """
    columns, where = table.columns, table.where
    if len(columns) == 1:
        raise DataError(f"{path}: has only the {TIME_COLUMN} column; expected signals such as actual_um")
    first_bad = None
    for name, col in columns.items():
        finite = np.isfinite(col)
        if not finite.all():
            row = int(np.argmin(finite))
            if first_bad is None or row < first_bad[1]:
                first_bad = (name, row)
    if first_bad is not None:
        name, row = first_bad
        raise DataError(
            f"{path}: column {_label(table, name)}, {where(row)}: value "
            f"{float(columns[name][row])!r} is not "
            "finite; every value must be a finite number (no NaN or inf)"
        )
    time = columns[TIME_COLUMN]
    n = time.shape[0]
    if table.ids is None:
        runs = [(0, n, path.stem)]
    else:
        codes, names = table.ids
        starts = np.flatnonzero(codes[1:] != codes[:-1]) + 1
        bounds = [0, *starts.tolist(), n]
        seen: set[int] = set()
        runs = []
        for a, b in zip(bounds[:-1], bounds[1:], strict=True):
            code = int(codes[a])
            if code in seen:
                raise DataError(
                    f"{path}: column {ID_COLUMN}, {where(a)}: trajectory {names[code]!r} "
                    "appears again after other trajectories; the rows of one trajectory must "
                    f"be contiguous (sort the file by {ID_COLUMN}, keeping time order)"
                )
            seen.add(code)
            runs.append((a, b, names[code]))
    out = []
    for a, b, name in runs:
        label = f" (trajectory {name!r})" if table.ids is not None else ""
        t = time[a:b]
        if b - a < 2:
            raise DataError(
                f"{path}: column {TIME_COLUMN}, {where(a)}{label}: only one sample; "
                "a trajectory needs at least two to know its sample time"
            )
        steps = np.diff(t)
        if not (steps > 0).all():
            i = int(np.argmin(steps > 0))
            raise DataError(
                f"{path}: column {TIME_COLUMN}, {where(a + i + 1)}{label}: time "
                f"{float(t[i + 1]) + table.time_offset!r} s does not come after "
                f"{float(t[i]) + table.time_offset!r} s; time must be strictly increasing"
            )
        median = float(np.median(steps))
        # Time stamps are no finer than their float64 rounding: absolute times (1.7e9 s
        # since 1970) carry about 2e-7 s of it, which a 1e-4 s step must be allowed.
        slack = 4.0 * float(np.spacing(abs(table.time_offset) + max(abs(float(t[0])), abs(float(t[-1])))))
        off = np.abs(steps - median) > rate_tol * median + slack
        signals = {SIGNAL_OF_COLUMN.get(col, col): values[a:b] for col, values in columns.items() if col != TIME_COLUMN}
        if resample_hz is not None:
            t, signals = _resample(path, table, t, signals, median, resample_hz, label, a, where)
        elif off.any():
            i = int(np.argmax(off))
            nice = _nice_rate(1.0 / median)
            raise DataError(
                f"{path}: column {TIME_COLUMN}, {where(a + i + 1)}{label}: the time step "
                f"into this row is {steps[i]:.9g} s but the median step is {median:.9g} s "
                f"(relative tolerance {rate_tol:g}); sampling must be uniform: resample with "
                f"resample_hz={nice:g} (linear interpolation onto a uniform grid), or resample "
                "the data onto a uniform grid yourself",
                suggest={"resample_hz": f"{nice:g}"},
            )
        if t.shape[0] < 2:
            raise DataError(
                f"{path}: column {TIME_COLUMN}{label}: resampled at {resample_hz:g} Hz the "
                "trajectory has one sample; give a higher resample_hz"
            )
        dt = float(t[-1] - t[0]) / (t.shape[0] - 1) if resample_hz is None else 1.0 / resample_hz
        if rate_hz is not None and abs(1 / dt - rate_hz) > rate_tol * rate_hz:
            ratio = rate_hz * dt
            hint, suggest = f", or give rate_hz={1 / dt:.9g}", {"rate_hz": f"{1 / dt:.9g}"}
            for unit, factor in (("ms", 1e-3), ("us", 1e-6)):
                if abs(ratio * factor - 1) < 0.01:
                    hint = f", or read the time column in {unit} (time_unit={unit!r})"
                    suggest = {"time_unit": unit}
            raise DataError(
                f"{path}: column {_label(table, TIME_COLUMN)}{label}: the time column gives "
                f"{1 / dt:.9g} Hz (dt = {dt:.6g} s) but the sample rate given (rate_hz) is "
                f"{rate_hz:.9g} Hz (relative tolerance {rate_tol:g}); they must agree: leave "
                f"rate_hz out to use the time column{hint}",
                suggest=suggest,
            )
        if expected_rate_hz is not None and abs(1 / dt - expected_rate_hz) > (rate_tol * expected_rate_hz):
            raise DataError(
                f"{path}: column {TIME_COLUMN}{label}: the data are sampled at "
                f"{1 / dt:.9g} Hz (dt = {dt:.6g} s) but {expected_rate_hz:.9g} Hz is expected "
                f"(relative tolerance {rate_tol:g}); resample the data to "
                f"{expected_rate_hz:.9g} Hz (resample_hz={expected_rate_hz:.9g}: linear "
                f"interpolation, no anti-alias filter), or pass the plant/model made for {1 / dt:.9g} Hz",
                suggest={"resample_hz": f"{expected_rate_hz:.9g}"},
            )
        _warn_rate(path, table, 1.0 / dt, label, rate_hz)
        out.append(Trajectory(dt, signals, t0=float(t[0]) + table.time_offset, name=name))
    return out


#: Below this loop rate, Hz, a recording is more likely time in ms read as s.
PLAUSIBLE_RATE_HZ = 20.0


def _warn(path: Path, table: Table, text: str, suggest: dict[str, str]) -> None:
    if all(text != known for known, _ in table.warnings):
        logger.warning("%s: %s", path, text)
        table.warnings.append((text, dict(suggest)))


def _warn_rate(path: Path, table: Table, rate: float, label: str, given: float | None) -> None:
    """A warning when the loop rate is implausibly slow for a piezo stage's closed loop."""
    if rate >= PLAUSIBLE_RATE_HZ:
        return
    if given is not None:
        hint, suggest = "check the rate given (rate_hz)", {"rate_hz": f"{rate * 1000:g}"}
    else:
        unit = table.time_unit
        nxt = {"s": "ms", "ms": "us"}.get(unit)
        if nxt is None:
            return
        hint = f"if the time column is in {nxt}, read it with time_unit={nxt!r} (then {rate * 1000:.6g} Hz)"
        suggest = {"time_unit": nxt}
    _warn(
        path,
        table,
        f"column {TIME_COLUMN}{label}: the sample rate is {rate:.6g} Hz, which is "
        f"slow for a piezo stage's loop (below {PLAUSIBLE_RATE_HZ:g} Hz); {hint}",
        suggest,
    )


def _nice_rate(rate: float) -> float:
    """``rate`` rounded to two significant digits (70.4 -> 70, 10416 -> 10000)."""
    if not (math.isfinite(rate) and rate > 0):
        return 1.0
    digits = 1 - math.floor(math.log10(rate))
    return float(round(rate, digits))


def _resample(path, table, t, signals, median, rate, label, a, where):
    """Linear interpolation of ``signals`` (on times ``t``) onto ``t[0] + k / rate``."""
    steps = np.diff(t)
    gaps = steps > MAX_GAP_STEPS * median
    if gaps.any():
        i = int(np.argmax(gaps))
        raise DataError(
            f"{path}: column {TIME_COLUMN}, {where(a + i + 1)}{label}: a gap of {steps[i]:.6g} s "
            f"after time {float(t[i]) + table.time_offset:.9g} s, {steps[i] / median:.3g} times the "
            f"median step ({median:.6g} s); resampling would interpolate over it and invent data "
            f"(gaps over {MAX_GAP_STEPS:g} median steps are refused): split the recording at the "
            "gap, or cut it out"
        )
    count = int(math.floor((float(t[-1]) - float(t[0])) * rate * (1 + 1e-12))) + 1
    grid = float(t[0]) + np.arange(count) / rate
    out = {name: np.interp(grid, t, values) for name, values in signals.items()}
    text = (
        f"column {TIME_COLUMN}{label}: resampled by linear interpolation onto a uniform "
        f"{rate:g} Hz grid (step {1 / rate:.6g} s) from steps of {float(steps.min()):.6g} s to "
        f"{float(steps.max()):.6g} s (median {median:.6g} s); {t.shape[0]} samples -> {count}"
    )
    logger.warning("%s: %s", path, text)
    table.notes.append(text)
    return grid, out


def _label(table: Table, col: str) -> str:
    return column_label(table.sources.get(col, col), col)


# --------------------------------------------------------------------------- writing


def write_trajectories(
    path: PathLike, trajectories: Sequence[Trajectory], *, signals: Sequence[str] | None = None
) -> None:
    """Write trajectories to a ``.csv`` or ``.npz`` file, atomically.

    Columns come in the order ``time_s, desired_um, reference_um, actual_um,
    true_um, voltage_V``, then the other signals sorted by column name; with
    more than one trajectory a ``trajectory`` id column comes first, holding
    the names (or 0, 1, ... when none is named). Signal values are written with
    the shortest text that reads back to the same float64; times are written to
    about 1e-9 of a sample step.

    Parameters
    ----------
    path : str or path-like
        The file; its suffix (``.csv`` or ``.npz``) picks the format.
    trajectories : sequence of Trajectory
        All with the same signals, each with at least two samples, all finite.
    signals : sequence of str, optional
        The signals to write, in this order; all of each trajectory's by default.

    Raises
    ------
    DataError
        Unsupported suffix, differing signals, non-finite values, clashing names.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "a.csv"
    >>> write_trajectories(p, [Trajectory(0.5, {"actual": [0.1, 0.2]}, name="a")])
    >>> print(p.read_text(), end="")
    time_s,actual_um
    0,0.1
    0.5,0.2
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in WRITE_SUFFIXES:
        raise DataError(
            f"cannot write {path}: unsupported file type {path.suffix or '(no suffix)'!r}; "
            f"accepted: {', '.join(WRITE_SUFFIXES)}"
        )
    if isinstance(trajectories, Trajectory):
        raise DataError("write_trajectories takes a list of trajectories; use write_trajectory")
    trajs = list(trajectories)
    if not trajs:
        raise DataError(f"cannot write {path}: no trajectories given")
    for tr in trajs:
        if not isinstance(tr, Trajectory):
            raise TypeError(f"expected Trajectory objects, got {type(tr).__name__}")
    order = _signal_order(path, trajs, signals)
    ids = _write_ids(path, trajs) if len(trajs) > 1 else None
    for k, tr in enumerate(trajs):
        who = f"trajectory {k + 1} ({tr.name!r})"
        if tr.n < 2:
            raise DataError(
                f"cannot write {path}: {who} has {tr.n} samples; at least two are needed "
                "for the sample time to be read back"
            )
        if not math.isfinite(tr.t0):
            raise DataError(f"cannot write {path}: {who} has t0 = {tr.t0!r}; it must be finite")
        for signal in order:
            finite = np.isfinite(tr.signals[signal])
            if not finite.all():
                i = int(np.argmin(finite))
                raise DataError(
                    f"cannot write {path}: {who}, signal {signal}, sample {i + 1} is "
                    f"{float(tr.signals[signal][i])!r}; files hold finite numbers only"
                )
    header = ([ID_COLUMN] if ids else []) + [TIME_COLUMN] + [column_name(s) for s in order]
    if suffix == ".csv":
        _write_csv(path, trajs, order, header, ids)
    else:
        arrays: dict[str, np.ndarray] = {}
        if ids:
            arrays[ID_COLUMN] = np.repeat(np.array(ids), [tr.n for tr in trajs])
        arrays[TIME_COLUMN] = np.concatenate([tr.time for tr in trajs])
        for signal in order:
            arrays[column_name(signal)] = np.concatenate([tr.signals[signal] for tr in trajs])
        with atomic_write(path, "wb") as handle:
            np.savez(handle, **arrays)


def write_trajectory(path: PathLike, trajectory: Trajectory, *, signals: Sequence[str] | None = None) -> None:
    """Write one trajectory (no ``trajectory`` column); see :func:`write_trajectories`."""
    if not isinstance(trajectory, Trajectory):
        raise TypeError(f"expected a Trajectory, got {type(trajectory).__name__}")
    write_trajectories(path, [trajectory], signals=signals)


def _signal_order(path: Path, trajs: list[Trajectory], signals: Sequence[str] | None) -> list[str]:
    first = trajs[0]
    if signals is None:
        for k, tr in enumerate(trajs[1:], 2):
            if set(tr.signals) != set(first.signals):
                raise DataError(
                    f"cannot write {path}: trajectory {k} ({tr.name!r}) has signals "
                    f"{sorted(tr.signals)} but trajectory 1 ({first.name!r}) has "
                    f"{sorted(first.signals)}; all trajectories in one file need the same "
                    "signals (pass signals=... to write a common subset)"
                )
        rest = sorted((s for s in first.signals if s not in _FIRST_SIGNALS), key=column_name)
        order = [s for s in _FIRST_SIGNALS if s in first.signals] + rest
    else:
        if isinstance(signals, str):
            raise DataError(f"signals must be a sequence of signal names, got {signals!r}")
        order = list(signals)
        for k, tr in enumerate(trajs, 1):
            missing = [s for s in order if s not in tr.signals]
            if missing:
                raise DataError(
                    f"cannot write {path}: trajectory {k} ({tr.name!r}) has no signal(s) "
                    f"{', '.join(missing)}; it has: {listing(tr.signals)}"
                )
    columns = [TIME_COLUMN, ID_COLUMN]
    for signal in order:
        col = column_name(signal)
        bad = not signal or signal != signal.strip() or any(c in signal for c in ',"\r\n')
        if bad or col in SIGNAL_OF_COLUMN and SIGNAL_OF_COLUMN[col] != signal:
            raise DataError(
                f"cannot write {path}: signal name {signal!r} would not read back as itself; "
                "use a plain name (no commas, quotes, newlines, unit suffix or outer spaces)"
            )
        if col in columns:
            raise DataError(f"cannot write {path}: signal {signal!r} clashes with column {col}")
        columns.append(col)
    return order


def _write_ids(path: Path, trajs: list[Trajectory]) -> list[str]:
    names = [tr.name for tr in trajs]
    if not any(names):
        return [str(k) for k in range(len(trajs))]
    for k, name in enumerate(names):
        if not name or name != name.strip() or "\n" in name or "\r" in name:
            raise DataError(
                f"cannot write {path}: trajectory {k + 1} has name {name!r}; when several "
                "trajectories share a file each needs a non-empty name without outer spaces "
                "or newlines (or leave all names empty)"
            )
        if names.index(name) != k:
            raise DataError(
                f"cannot write {path}: trajectories {names.index(name) + 1} and {k + 1} are "
                f"both named {name!r}; names must be unique to share a file"
            )
    return names


def _time_format(tr: Trajectory) -> str:
    """``%.<p>g`` with enough digits to resolve about 1e-9 of a step."""
    span = max(abs(tr.t0), abs(tr.t0 + tr.dt * (tr.n - 1)))
    digits = math.ceil(math.log10(max(span / tr.dt, 1.0))) + 9
    return f"%.{min(17, max(10, digits))}g"


def _write_csv(path: Path, trajs: list[Trajectory], order: list[str], header: list[str], ids: list[str] | None) -> None:
    with atomic_write(path, "w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(header)
        for k, tr in enumerate(trajs):
            fmt = _time_format(tr)
            time = tr.time
            for start in range(0, tr.n, _CHUNK):
                stop = min(start + _CHUNK, tr.n)
                parts: list[list[str]] = [[ids[k]] * (stop - start)] if ids else []
                parts.append([fmt % t for t in time[start:stop].tolist()])
                for signal in order:
                    parts.append(list(map(repr, tr.signals[signal][start:stop].tolist())))
                writer.writerows(zip(*parts, strict=True))
