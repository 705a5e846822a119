"""Trajectory data files: CSV, MATLAB ``.mat`` (v5 to v7.3) and ``.npz``.

The exchange format is CSV with one header row and one row per sample. The
columns are ``time_s`` (required), ``desired_um``, ``reference_um``,
``actual_um`` and, where known, ``true_um``, ``voltage_V`` and ``trajectory``
(an id, integer or string, when several trajectories share one file; the rows
of one trajectory are contiguous). A file carries only the columns it has;
other numeric columns are read as signals under their own name. In ``.mat``
and ``.npz`` files the variables have the same names and are vectors (1-D,
row or column).

A column becomes a signal by losing its unit suffix (``actual_um`` ->
``actual``, ``voltage_V`` -> ``voltage``), see
:func:`piezotrack.trajectory.column_name`. Files with other names are read
with a mapping from their names to these, e.g. ``{"t": "time_s"}``.

Every problem found on reading raises :class:`~piezotrack.errors.DataError`
naming the file, the column and the row: ``data row k`` counts data rows from
1 (in a CSV file the line number, header included, follows in brackets).
"""

from __future__ import annotations

import csv
import dataclasses
import logging
import math
import os
import zipfile
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np

from piezotrack.errors import ConfigError, DataError
from piezotrack.io.atomic import atomic_write
from piezotrack.trajectory import SIGNAL_UNITS, Trajectory, column_name

logger = logging.getLogger(__name__)

TIME_COLUMN = "time_s"
ID_COLUMN = "trajectory"
#: Signals whose columns come first when writing, in this order; others follow sorted.
_FIRST_SIGNALS = ("desired", "reference", "actual", "true", "voltage")
_SIGNAL_OF_COLUMN = {column_name(s): s for s in SIGNAL_UNITS}
#: Column names with a meaning: time, the known signals, the trajectory id.
KNOWN_COLUMNS: tuple[str, ...] = (TIME_COLUMN, *_SIGNAL_OF_COLUMN, ID_COLUMN)
READ_SUFFIXES = (".csv", ".mat", ".npz")
WRITE_SUFFIXES = (".csv", ".npz")
_CHUNK = 65536  # rows formatted at a time when writing CSV

PathLike = str | os.PathLike


# --------------------------------------------------------------------------- mapping


def parse_mapping(text: str) -> dict[str, str]:
    """Parse a column mapping written as ``NAME=COLUMN`` pairs separated by commas.

    Parameters
    ----------
    text : str
        E.g. ``"t=time_s,y_meas=actual_um"``; an empty string gives ``{}``.

    Returns
    -------
    dict of str to str
        From the names in a file to the known columns (:data:`KNOWN_COLUMNS`).

    Raises
    ------
    ConfigError
        On bad syntax, a name given twice, or a target that is not a known column.

    Examples
    --------
    >>> parse_mapping("t=time_s, y_meas=actual_um")
    {'t': 'time_s', 'y_meas': 'actual_um'}
    """
    mapping: dict[str, str] = {}
    if not text.strip():
        return mapping
    for item in text.split(","):
        source, sep, target = (part.strip() for part in item.partition("="))
        if not (sep and source and target) or "=" in target:
            raise ConfigError(
                f"bad column mapping item {item.strip()!r} in {text!r}: write NAME=COLUMN "
                "pairs separated by commas, e.g. 't=time_s,y_meas=actual_um'"
            )
        if source in mapping:
            raise ConfigError(f"column mapping {text!r} maps {source!r} twice; give it once")
        mapping[source] = target
    return _check_mapping(mapping)


def _check_mapping(mapping: Mapping[str, str] | None) -> dict[str, str]:
    if mapping is None:
        return {}
    if not isinstance(mapping, Mapping):
        raise ConfigError(
            f"mapping must be a dict from your column names to ours, got {type(mapping).__name__}"
        )
    targets: dict[str, str] = {}
    for source, target in mapping.items():
        if not isinstance(source, str) or not isinstance(target, str):
            raise ConfigError(f"column mapping {source!r}: {target!r} must map a str to a str")
        if target not in KNOWN_COLUMNS:
            hint = ""
            if target in SIGNAL_UNITS:
                hint = f" (did you mean {column_name(target)!r}?)"
            raise ConfigError(
                f"column mapping {source}={target}: {target!r} is not a known column{hint}; "
                f"known columns: {', '.join(KNOWN_COLUMNS)}"
            )
        if target in targets:
            raise ConfigError(
                f"column mapping sends both {targets[target]!r} and {source!r} to {target!r}; "
                "map one name to each column"
            )
        targets[target] = source
    return dict(mapping)


# --------------------------------------------------------------------------- reading


@dataclasses.dataclass
class _Table:
    """Columns read from a file, before the checks on their values."""

    columns: dict[str, np.ndarray]  # by our column name, float64, time included
    ids: tuple[np.ndarray, list[str]] | None  # codes per row and the name of each code
    where: Callable[[int], str]  # 0-based data row -> "data row k (line l)"


def read_trajectories(
    path: PathLike,
    *,
    mapping: Mapping[str, str] | None = None,
    expected_rate_hz: float | None = None,
    rate_tol: float = 1e-3,
    required: Sequence[str] = (),
) -> list[Trajectory]:
    """Read the trajectories in a ``.csv``, ``.mat`` or ``.npz`` file.

    Parameters
    ----------
    path : str or path-like
        The file; its suffix picks the format.
    mapping : mapping of str to str, optional
        From the file's column (variable) names to the known columns, e.g.
        ``{"t": "time_s", "y_meas": "actual_um"}``; see :func:`parse_mapping`.
    expected_rate_hz : float, optional
        The sample rate the data must have, Hz (within ``rate_tol``, relative).
    rate_tol : float
        Relative tolerance on each time step against the median step, and on
        the sample rate against ``expected_rate_hz``.
    required : sequence of str
        Signals that must be present, e.g. ``("reference", "actual")``.

    Returns
    -------
    list of Trajectory
        In file order. Each has ``dt`` (s) from the time column (its mean step),
        ``t0`` (s) its first time, and ``name`` its id, or the file stem when the
        file has no ``trajectory`` column.

    Raises
    ------
    DataError
        The file is malformed, misses a required column, or has the wrong rate.
    ConfigError
        A bad ``mapping``, ``rate_tol``, ``expected_rate_hz`` or ``required``.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "run.csv"
    >>> _ = p.write_text("t,y\\n0,1.5\\n0.001,2.5\\n0.002,3.5\\n")
    >>> tr, = read_trajectories(p, mapping={"t": "time_s", "y": "actual_um"})
    >>> tr.name, tr.rate_hz, tr["actual"].tolist()
    ('run', 1000.0, [1.5, 2.5, 3.5])
    """
    path = Path(path)
    mapping = _check_mapping(mapping)
    required = _check_required(required)
    if not (_is_real(rate_tol) and 0 <= rate_tol < 1):
        raise ConfigError(f"rate_tol must be a relative tolerance in [0, 1), got {rate_tol!r}")
    if expected_rate_hz is not None and not (_is_real(expected_rate_hz) and expected_rate_hz > 0):
        raise ConfigError(
            f"expected_rate_hz must be a positive sample rate in Hz, got {expected_rate_hz!r}"
        )
    suffix = path.suffix.lower()
    if suffix not in READ_SUFFIXES:
        raise DataError(
            f"{path}: unsupported file type {path.suffix or '(no suffix)'!r}; "
            f"accepted: {', '.join(READ_SUFFIXES)}"
        )
    if path.stat().st_size == 0:
        raise DataError(
            f"{path}: the file is empty; expected a header row such as "
            "'time_s,reference_um,actual_um' and one row per sample"
        )
    if suffix == ".csv":
        table = _read_csv(path, mapping, required)
    else:
        raw = _read_mat(path) if suffix == ".mat" else _read_npz(path)
        table = _table_from_arrays(path, raw, mapping, required)
    return _split(path, table, expected_rate_hz, rate_tol)


def read_trajectory(
    path: PathLike,
    *,
    mapping: Mapping[str, str] | None = None,
    expected_rate_hz: float | None = None,
    rate_tol: float = 1e-3,
    required: Sequence[str] = (),
) -> Trajectory:
    """Read a file that holds exactly one trajectory; see :func:`read_trajectories`.

    Raises
    ------
    DataError
        As :func:`read_trajectories`, or when the file holds several trajectories.
    """
    found = read_trajectories(
        path,
        mapping=mapping,
        expected_rate_hz=expected_rate_hz,
        rate_tol=rate_tol,
        required=required,
    )
    if len(found) != 1:
        names = ", ".join(repr(tr.name) for tr in found[:5]) + (", ..." if len(found) > 5 else "")
        raise DataError(
            f"{path}: holds {len(found)} trajectories ({names}) but one was expected; "
            "use read_trajectories to read them all"
        )
    return found[0]


def _check_required(required: Sequence[str]) -> tuple[str, ...]:
    if isinstance(required, str) or not all(isinstance(r, str) for r in required):
        raise ConfigError(
            f"required must be a tuple of signal names such as ('reference', 'actual'), "
            f"got {required!r}"
        )
    # Column names are accepted too ("actual_um" means the signal "actual").
    return tuple(_SIGNAL_OF_COLUMN.get(r, r) for r in required if r != TIME_COLUMN)


def _is_real(value: object) -> bool:
    return isinstance(value, int | float | np.integer | np.floating) and math.isfinite(value)


def _listing(names: Iterable[str]) -> str:
    names = list(names)
    shown = ", ".join(names[:20]) + (f", ... ({len(names)} in all)" if len(names) > 20 else "")
    return shown or "none"


def _check_columns(
    path: Path, columns: Sequence[str], found: Sequence[str], required: tuple[str, ...]
) -> None:
    """Checks on column names: duplicates, bare signal names, time and required columns."""
    seen: set[str] = set()
    for name in columns:
        if name in seen:
            raise DataError(
                f"{path}: column {name} appears twice (after mapping, if any); "
                "each column must appear once"
            )
        seen.add(name)
        _check_bare(path, name)
    if TIME_COLUMN not in seen:
        hint = ""
        if found and all(_is_number(name) for name in found):
            hint = " The first line looks like data: the file needs a header row."
        elif len(found) == 1 and any(d in found[0] for d in ";\t"):
            hint = " The header looks delimited by ';' or tabs: use commas."
        raise DataError(
            f"{path}: no {TIME_COLUMN} column (time in seconds); found columns: "
            f"{_listing(found)}. Name the time column {TIME_COLUMN} or pass "
            f"mapping={{'<your name>': '{TIME_COLUMN}'}}.{hint}"
        )
    missing = [column_name(s) for s in required if column_name(s) not in seen]
    if missing:
        raise DataError(
            f"{path}: missing required column(s) {', '.join(missing)}; found columns: "
            f"{_listing(found)}. Add them or map your names to them with mapping=..."
        )


def _check_bare(path: Path, name: str) -> None:
    """A known signal's name without its unit suffix leaves the unit unsaid."""
    if name in SIGNAL_UNITS:
        raise DataError(
            f"{path}: column {name!r} has no unit suffix; name it {column_name(name)!r} "
            f"or pass mapping={{{name!r}: {column_name(name)!r}}} if it is in "
            f"{SIGNAL_UNITS[name]}"
        )


def _check_sources(path: Path, mapping: Mapping[str, str], found: Sequence[str]) -> None:
    absent = [name for name in mapping if name not in found]
    if absent:
        raise DataError(
            f"{path}: the column mapping names {', '.join(map(repr, absent))}, which the file "
            f"does not have; found columns: {_listing(found)}"
        )


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _nonblank(row: Sequence[str]) -> bool:
    return any(field.strip() for field in row)


def _open_text(path: Path):
    return open(path, newline="", encoding="utf-8-sig")  # noqa: SIM115


def _read_csv(path: Path, mapping: dict[str, str], required: tuple[str, ...]) -> _Table:
    try:
        return _read_csv_text(path, mapping, required)
    except UnicodeDecodeError as exc:
        raise DataError(f"{path}: is not UTF-8 text ({exc}); save the CSV as UTF-8") from None


def _read_csv_text(path: Path, mapping: dict[str, str], required: tuple[str, ...]) -> _Table:
    header: list[str] | None = None
    with _open_text(path) as handle:
        reader = csv.reader(handle)
        for row in reader:
            if _nonblank(row):
                header = row
                break
        header_line = reader.line_num
        has_data = any(_nonblank(row) for row in reader)
    if header is None:
        raise DataError(
            f"{path}: the file is empty; expected a header row such as "
            "'time_s,reference_um,actual_um' and one row per sample"
        )
    found = [name.strip() for name in header]
    for k, name in enumerate(found, 1):
        if not name:
            raise DataError(
                f"{path}: header (line {header_line}) column {k} has no name; "
                "every column needs a name such as time_s"
            )
    _check_sources(path, mapping, found)
    names = [mapping.get(name, name) for name in found]
    _check_columns(path, names, found, required)
    if not has_data:
        raise DataError(
            f"{path}: has a header row but no data rows; expected one row per sample "
            f"under the header {','.join(found)}"
        )
    id_index = names.index(ID_COLUMN) if ID_COLUMN in names else None
    parsed = _csv_fast(path, header_line, len(names), id_index)
    if parsed is None:
        parsed = _csv_slow(path, header_line, names)
    matrix, id_names, where = parsed
    if where is None:

        def where(row: int) -> str:
            return f"data row {row + 1} (line {_csv_line_of(path, header_line, row)})"

    columns = {name: matrix[:, j] for j, name in enumerate(names) if j != id_index}
    ids = None
    if id_index is not None:
        ids = (matrix[:, id_index].astype(np.int64), id_names)
        for code, name in enumerate(id_names):
            if not name:
                row = int(np.argmax(ids[0] == code))
                raise DataError(
                    f"{path}: column {ID_COLUMN}, {where(row)}: the trajectory id is empty; "
                    "give every row the id of its trajectory"
                )
    return _Table(columns, ids, where)


def _csv_fast(path: Path, header_line: int, width: int, id_index: int | None):
    """Parse with ``np.loadtxt``; None where anything is off (the slow path then explains)."""
    codes: dict[str, int] = {}

    def code_of(text: str) -> float:
        return float(codes.setdefault(text.strip(), len(codes)))

    try:
        matrix = np.loadtxt(
            path,
            delimiter=",",
            comments=None,
            quotechar='"',
            skiprows=header_line,
            ndmin=2,
            dtype=np.float64,
            encoding="utf-8",
            converters=None if id_index is None else {id_index: code_of},
        )
    except ValueError:
        return None
    if matrix.ndim != 2 or matrix.shape[1] != width or matrix.shape[0] == 0:
        return None
    return matrix, list(codes), None


def _csv_slow(path: Path, header_line: int, names: list[str]):
    """Parse with the csv module, raising a DataError at the first bad field."""
    rows: list[list[str]] = []
    lines: list[int] = []
    with _open_text(path) as handle:
        reader = csv.reader(handle)
        for row in reader:
            if reader.line_num > header_line and _nonblank(row):
                rows.append(row)
                lines.append(reader.line_num)

    def where(row: int) -> str:
        return f"data row {row + 1} (line {lines[row]})"

    for k, row in enumerate(rows):
        if len(row) != len(names):
            raise DataError(
                f"{path}: {where(k)} has {len(row)} fields but the header has {len(names)} "
                f"columns ({','.join(names)}); every row needs one value per column"
            )
    matrix = np.empty((len(rows), len(names)))
    codes: dict[str, int] = {}
    failed = False
    for j, name in enumerate(names):
        if name == ID_COLUMN:
            matrix[:, j] = [codes.setdefault(row[j].strip(), len(codes)) for row in rows]
            continue
        try:
            matrix[:, j] = np.fromiter((float(row[j]) for row in rows), float, len(rows))
        except ValueError:
            failed = True
    numeric = [j for j, name in enumerate(names) if name != ID_COLUMN]
    for k, row in enumerate(rows if failed else ()):  # the first row with a non-number
        for j in numeric:
            if not _is_number(row[j]):
                raise DataError(
                    f"{path}: column {names[j]}, {where(k)}: {row[j]!r} is not a number; "
                    "numeric columns need decimal numbers such as 1.5 or -2e-3"
                )
    return matrix, list(codes), where


def _csv_line_of(path: Path, header_line: int, row: int) -> int:
    """Line number (from 1, header included) of the 0-based data row ``row``."""
    count = -1
    with _open_text(path) as handle:
        reader = csv.reader(handle)
        for fields in reader:
            if reader.line_num > header_line and _nonblank(fields):
                count += 1
                if count == row:
                    return reader.line_num
    return -1


def _read_mat(path: Path) -> dict[str, np.ndarray]:
    import h5py

    if h5py.is_hdf5(str(path)):
        return _read_mat73(path)
    import scipy.io

    try:
        raw = scipy.io.loadmat(str(path), squeeze_me=False, chars_as_strings=True)
    except NotImplementedError:  # scipy's answer to v7.3 files
        return _read_mat73(path)
    except Exception as exc:  # noqa: BLE001 - any failure means "not a MAT file we can read"
        raise DataError(
            f"{path}: cannot be read as a MATLAB file ({exc}); save it with MATLAB's "
            "save (v5, v7 or v7.3) or export a CSV"
        ) from None
    return {key: value for key, value in raw.items() if not key.startswith("__")}


def _read_mat73(path: Path) -> dict[str, np.ndarray]:
    """Root datasets of a v7.3 (HDF5) MAT-file, transposed back to MATLAB's shapes."""
    import h5py

    def value(handle: h5py.File, dataset: h5py.Dataset) -> np.ndarray:
        if dataset.attrs.get("MATLAB_empty", 0):
            return np.zeros(0)
        matlab_class = dataset.attrs.get("MATLAB_class", b"")
        if isinstance(matlab_class, bytes):
            matlab_class = matlab_class.decode("ascii", "replace")
        data = np.asarray(dataset[()]).T
        if h5py.check_dtype(ref=dataset.dtype) is not None:  # a cell array
            cell = np.empty(data.shape, dtype=object)
            for index in np.ndindex(data.shape):
                cell[index] = value(handle, handle[data[index]])
            return cell
        if matlab_class == "char":
            return np.array(["".join(map(chr, row)) for row in np.atleast_2d(data)])
        return data

    try:
        with h5py.File(path, "r") as handle:
            return {
                key: value(handle, obj)
                for key, obj in handle.items()
                if isinstance(obj, h5py.Dataset) and not key.startswith("#")
            }
    except (OSError, KeyError, ValueError) as exc:
        raise DataError(
            f"{path}: cannot be read as a MATLAB v7.3 (HDF5) file ({exc}); "
            "save it again with MATLAB's save or export a CSV"
        ) from None


def _read_npz(path: Path) -> dict[str, np.ndarray]:
    try:
        archive = np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise DataError(f"{path}: cannot be read as an .npz archive ({exc})") from None
    if not isinstance(archive, np.lib.npyio.NpzFile):
        raise DataError(f"{path}: is a single .npy array, not an .npz archive of named arrays")
    out = {}
    with archive:
        for key in archive.files:
            try:
                out[key] = archive[key]
            except ValueError:
                raise DataError(
                    f"{path}: variable {key} holds Python objects, which are not loaded "
                    "(unsafe); store numbers or strings"
                ) from None
    return out


def _as_vector(value: object) -> np.ndarray | None:
    """A 1-D view of a vector (1-D, row or column, or 1x1), else None."""
    arr = np.asarray(value)
    if arr.ndim <= 1:
        return arr.reshape(-1)
    if arr.ndim == 2 and min(arr.shape) <= 1:
        return arr.reshape(-1)
    return None


def _table_from_arrays(
    path: Path, raw: dict[str, np.ndarray], mapping: dict[str, str], required: tuple[str, ...]
) -> _Table:
    found = list(raw)
    if not found:
        raise DataError(
            f"{path}: holds no variables; expected vectors named {TIME_COLUMN}, "
            "reference_um, actual_um, ..."
        )
    _check_sources(path, mapping, found)
    mapped = [mapping.get(name, name) for name in found]
    # Known columns and required ones must be vectors; other variables (a scalar Ts, a
    # matrix of gains) are left out, as are vectors of another length than time_s.
    wanted = {*KNOWN_COLUMNS, *(column_name(s) for s in required)}
    _check_columns(path, [name for name in mapped if name in wanted], found, required)
    arrays = dict(zip(mapped, raw.values(), strict=True))
    n = None
    vectors: dict[str, np.ndarray] = {}
    for name in [TIME_COLUMN, *(name for name in arrays if name != TIME_COLUMN)]:
        shape = np.shape(arrays[name])
        vec = _as_vector(arrays[name])
        if vec is not None and name != ID_COLUMN and vec.dtype.kind not in "biuf":
            if name in wanted:
                raise DataError(
                    f"{path}: variable {name} is not numeric (dtype {vec.dtype}); "
                    "store real numbers"
                )
            vec = None
        if vec is None and name in wanted:
            raise DataError(
                f"{path}: variable {name} has shape {shape}; expected a vector "
                "(1-D, or a row or column) with one value per sample"
            )
        if n is None:
            n = vec.shape[0]
        if vec is None or vec.shape[0] != n:
            if name in wanted:
                raise DataError(
                    f"{path}: variables have inconsistent lengths: {TIME_COLUMN} has {n} "
                    f"samples but {name} has shape {shape}; every variable needs one value "
                    "per sample time"
                )
            logger.debug("%s: ignoring variable %s, shape %s", path, name, shape)
            continue
        _check_bare(path, name)
        vectors[name] = vec
    if n == 0:
        raise DataError(f"{path}: {TIME_COLUMN} is empty; the file holds no samples")
    ids = _ids_of(path, vectors.pop(ID_COLUMN)) if ID_COLUMN in vectors else None
    columns = {name: vec.astype(np.float64) for name, vec in vectors.items()}
    return _Table(columns, ids, lambda row: f"data row {row + 1}")


def _ids_of(path: Path, vec: np.ndarray) -> tuple[np.ndarray, list[str]]:
    """Codes and names of the ids in a ``trajectory`` variable."""
    if vec.dtype.kind == "O":  # a MATLAB cell array: each element a string or a number
        items = [_as_vector(item) for item in vec]
        vec = np.array([item[0] if item is not None and item.size == 1 else "" for item in items])
    if vec.dtype.kind in "US":
        names = np.char.strip(vec.astype(str))
        if not np.char.str_len(names).all():
            row = int(np.argmin(np.char.str_len(names)))
            raise DataError(
                f"{path}: variable {ID_COLUMN}, data row {row + 1}: the trajectory id is "
                "empty; give every sample the id of its trajectory"
            )
        unique, codes = np.unique(names, return_inverse=True)
        return codes, [str(u) for u in unique]
    if vec.dtype.kind not in "biuf" or (vec.dtype.kind == "f" and not np.isfinite(vec).all()):
        row = 0 if vec.dtype.kind != "f" else int(np.argmax(~np.isfinite(vec)))
        raise DataError(
            f"{path}: variable {ID_COLUMN}, data row {row + 1}: ids must be finite numbers "
            f"or strings, got {vec[row]!r}"
        )
    unique, codes = np.unique(vec, return_inverse=True)
    names = [str(int(u)) if float(u).is_integer() else repr(float(u)) for u in unique]
    return codes, names


def _split(
    path: Path, table: _Table, expected_rate_hz: float | None, rate_tol: float
) -> list[Trajectory]:
    """Value checks, then one Trajectory per run of ids."""
    columns, where = table.columns, table.where
    if len(columns) == 1:
        raise DataError(
            f"{path}: has only the {TIME_COLUMN} column; expected signals such as actual_um"
        )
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
            f"{path}: column {name}, {where(row)}: value {float(columns[name][row])!r} is not "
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
                f"{float(t[i + 1])!r} s does not come after {float(t[i])!r} s; "
                "time must be strictly increasing"
            )
        median = float(np.median(steps))
        off = np.abs(steps - median) > rate_tol * median
        if off.any():
            i = int(np.argmax(off))
            raise DataError(
                f"{path}: column {TIME_COLUMN}, {where(a + i + 1)}{label}: the time step "
                f"into this row is {steps[i]:.9g} s but the median step is {median:.9g} s "
                f"(relative tolerance {rate_tol:g}); sampling must be uniform: resample the "
                "data onto a uniform grid"
            )
        dt = float(t[-1] - t[0]) / (b - a - 1)
        if expected_rate_hz is not None and abs(1 / dt - expected_rate_hz) > (
            rate_tol * expected_rate_hz
        ):
            raise DataError(
                f"{path}: column {TIME_COLUMN}{label}: the data are sampled at "
                f"{1 / dt:.9g} Hz (dt = {dt:.6g} s) but {expected_rate_hz:.9g} Hz is expected "
                f"(relative tolerance {rate_tol:g}); resample the data to "
                f"{expected_rate_hz:.9g} Hz, or pass the plant/model made for {1 / dt:.9g} Hz"
            )
        signals = {
            _SIGNAL_OF_COLUMN.get(col, col): values[a:b]
            for col, values in columns.items()
            if col != TIME_COLUMN
        }
        out.append(Trajectory(dt, signals, t0=float(t[0]), name=name))
    return out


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


def write_trajectory(
    path: PathLike, trajectory: Trajectory, *, signals: Sequence[str] | None = None
) -> None:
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
                    f"{', '.join(missing)}; it has: {_listing(tr.signals)}"
                )
    columns = [TIME_COLUMN, ID_COLUMN]
    for signal in order:
        col = column_name(signal)
        bad = not signal or signal != signal.strip() or any(c in signal for c in ',"\r\n')
        if bad or col in _SIGNAL_OF_COLUMN and _SIGNAL_OF_COLUMN[col] != signal:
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


def _write_csv(
    path: Path,
    trajs: list[Trajectory],
    order: list[str],
    header: list[str],
    ids: list[str] | None,
) -> None:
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
