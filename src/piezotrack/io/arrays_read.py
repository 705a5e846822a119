"""Reading MATLAB ``.mat`` (v5 through scipy, v7.3 through h5py) and ``.npz`` files.

Each variable is a vector (1-D, row or column) named like a CSV column, or,
with ``ReadOptions.axis``, an array of several axes (shape (n, k) or (k, n))
of which one axis is read. The readers first list what each variable
*declares* (shape and type, from the ``.npy`` header of an ``.npz`` member,
scipy's ``whosmat`` or an HDF5 dataset's header) and read only the variables
that are needed, after charging them to the file's memory budget
(:mod:`piezotrack.io.budget`); :func:`table_from_arrays` turns them into a
:class:`~piezotrack.io.columns.Table`.
"""

from __future__ import annotations

import dataclasses
import logging
import zipfile
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np

from piezotrack.errors import DataError
from piezotrack.io.budget import Budget
from piezotrack.io.columns import ID_COLUMN, KNOWN_COLUMNS, TIME_COLUMN, Table, check_bare, check_sources, column_label
from piezotrack.io.layout import ReadOptions
from piezotrack.io.names import resolve_names
from piezotrack.trajectory import column_name

logger = logging.getLogger(__name__)

_OBJECT = np.dtype(object)
_TEXT = np.dtype("U1")


@dataclasses.dataclass(frozen=True)
class Declared:
    """A variable as the file declares it, before it is read: shape (as MATLAB or numpy
    gives it) and dtype (object for cell arrays and structs, str for char arrays)."""

    shape: tuple[int, ...]
    dtype: np.dtype


#: Reads the named variables: names -> {name: array}.
Loader = Callable[[Sequence[str]], dict[str, np.ndarray]]


def _loaded(raw: Mapping[str, np.ndarray]) -> tuple[dict[str, Declared], Loader]:
    """Declarations and a loader for arrays already in memory."""
    arrays = {k: np.asarray(v) for k, v in raw.items()}
    members = {k: Declared(a.shape, a.dtype) for k, a in arrays.items()}
    return members, lambda names: {k: arrays[k] for k in names}


# --------------------------------------------------------------------------- .mat


_MAT_CLASSES = {
    "double": "f8",
    "single": "f4",
    "int8": "i1",
    "uint8": "u1",
    "int16": "i2",
    "uint16": "u2",
    "int32": "i4",
    "uint32": "u4",
    "int64": "i8",
    "uint64": "u8",
    "logical": "?",
    "char": "U1",
}


def read_mat(path: Path) -> tuple[dict[str, Declared], Loader]:
    """The variables of a MAT-file as declared, and a loader that reads some of them."""
    import h5py

    if h5py.is_hdf5(str(path)):
        return _read_mat73(path)
    import scipy.io

    try:
        found = scipy.io.whosmat(str(path))
    except NotImplementedError:  # scipy's answer to v7.3 files
        return _read_mat73(path)
    except Exception as exc:  # noqa: BLE001 - any failure means "not a MAT file we can read"
        raise DataError(
            f"{path}: cannot be read as a MATLAB file ({exc}); save it with MATLAB's "
            "save (v5, v7 or v7.3) or export a CSV"
        ) from None
    members = {
        name: Declared(tuple(int(s) for s in shape), np.dtype(_MAT_CLASSES.get(cls, "O")))
        for name, shape, cls in found
        if not name.startswith("__")
    }

    def load(names: Sequence[str]) -> dict[str, np.ndarray]:
        if not names:
            return {}
        try:
            raw = scipy.io.loadmat(str(path), squeeze_me=False, chars_as_strings=True, variable_names=list(names))
        except Exception as exc:  # noqa: BLE001
            raise DataError(
                f"{path}: cannot be read as a MATLAB file ({exc}); save it with MATLAB's "
                "save (v5, v7 or v7.3) or export a CSV"
            ) from None
        missing = [n for n in names if n not in raw]
        if missing:
            raise DataError(f"{path}: variable {missing[0]} is listed but cannot be read; corrupt file?")
        return {n: raw[n] for n in names}

    return members, load


def _read_mat73(path: Path) -> tuple[dict[str, Declared], Loader]:
    """Root datasets of a v7.3 (HDF5) MAT-file, transposed back to MATLAB's shapes."""
    import h5py

    def matlab_class(dataset: h5py.Dataset) -> str:
        value = dataset.attrs.get("MATLAB_class", b"")
        return value.decode("ascii", "replace") if isinstance(value, bytes) else str(value)

    def declared(dataset: h5py.Dataset) -> Declared:
        if dataset.attrs.get("MATLAB_empty", 0):
            return Declared((0,), np.dtype("f8"))
        shape = tuple(int(s) for s in dataset.shape[::-1])
        if h5py.check_dtype(ref=dataset.dtype) is not None:
            return Declared(shape, _OBJECT)
        if matlab_class(dataset) == "char":
            return Declared(shape[:-1] if len(shape) > 1 else (1,), _TEXT)
        return Declared(shape, dataset.dtype)

    def value(handle: h5py.File, dataset: h5py.Dataset) -> np.ndarray:
        if dataset.attrs.get("MATLAB_empty", 0):
            return np.zeros(0)
        data = np.asarray(dataset[()]).T
        if h5py.check_dtype(ref=dataset.dtype) is not None:  # a cell array
            cell = np.empty(data.shape, dtype=object)
            for index in np.ndindex(data.shape):
                cell[index] = value(handle, handle[data[index]])
            return cell
        if matlab_class(dataset) == "char":
            return np.array(["".join(map(chr, row)) for row in np.atleast_2d(data)])
        return data

    def failed(exc: Exception) -> DataError:
        return DataError(
            f"{path}: cannot be read as a MATLAB v7.3 (HDF5) file ({exc}); "
            "save it again with MATLAB's save or export a CSV"
        )

    try:
        with h5py.File(path, "r") as handle:
            members = {
                key: declared(obj)
                for key, obj in handle.items()
                if isinstance(obj, h5py.Dataset) and not key.startswith("#")
            }
    except (OSError, KeyError, ValueError) as exc:
        raise failed(exc) from None

    def load(names: Sequence[str]) -> dict[str, np.ndarray]:
        try:
            with h5py.File(path, "r") as handle:
                return {key: value(handle, handle[key]) for key in names}
        except (OSError, KeyError, ValueError) as exc:
            raise failed(exc) from None

    return members, load


# --------------------------------------------------------------------------- .npz


def _npy_header(handle) -> tuple[tuple[int, ...], np.dtype]:
    """Shape and dtype from the ``.npy`` header at the start of ``handle`` (no data read)."""
    fmt = np.lib.format
    version = fmt.read_magic(handle)
    if version == (1, 0):
        shape, _, dtype = fmt.read_array_header_1_0(handle)
    elif version == (2, 0):
        shape, _, dtype = fmt.read_array_header_2_0(handle)
    else:  # version 3.0 (utf-8 field names): the private reader, when this numpy has it
        reader = getattr(fmt, "_read_array_header", None)
        if reader is None:
            raise ValueError(f".npy format version {version} is not supported")
        shape, _, dtype = reader(handle, version)
    return tuple(int(s) for s in shape), np.dtype(dtype)


def read_npz(path: Path) -> tuple[dict[str, Declared], Loader]:
    """The arrays of an ``.npz`` archive as their ``.npy`` headers declare them, and a loader.

    Only the header of each member is decompressed here; a member whose header
    declares more data than the archive's directory says it holds is refused
    when it is needed.
    """
    try:
        with open(path, "rb") as handle:
            magic = handle.read(6)
    except OSError as exc:
        raise DataError(f"{path}: cannot be read as an .npz archive ({exc.strerror or exc})") from None
    if magic == b"\x93NUMPY":
        raise DataError(f"{path}: is a single .npy array, not an .npz archive of named arrays")

    def failed(exc: Exception) -> DataError:
        return DataError(f"{path}: cannot be read as an .npz archive ({exc})")

    members: dict[str, Declared] = {}
    infos: dict[str, zipfile.ZipInfo] = {}
    try:
        with zipfile.ZipFile(path) as archive:
            for info in archive.infolist():
                if info.is_dir():
                    continue
                name = info.filename[:-4] if info.filename.endswith(".npy") else info.filename
                if not info.filename.endswith(".npy"):
                    members[name] = Declared((), np.dtype("S1"))  # np.load gives such members as bytes
                    continue
                with archive.open(info) as handle:
                    try:
                        members[name] = Declared(*_npy_header(handle))
                    except (ValueError, SyntaxError, EOFError) as exc:
                        raise DataError(
                            f"{path}: member {info.filename} is not a readable .npy array ({exc}); corrupt archive?"
                        ) from None
                infos[name] = info
    except DataError:
        raise
    except (OSError, EOFError, zipfile.BadZipFile, zipfile.LargeZipFile, ValueError, RuntimeError) as exc:
        raise failed(exc) from None

    def load(names: Sequence[str]) -> dict[str, np.ndarray]:
        out: dict[str, np.ndarray] = {}
        try:
            with zipfile.ZipFile(path) as archive:
                for name in names:
                    decl = members[name]
                    if name not in infos:
                        out[name] = np.asarray(archive.read(name))
                        continue
                    if decl.dtype.kind == "O":
                        raise DataError(
                            f"{path}: variable {name} holds Python objects, which are not loaded "
                            "(unsafe); store numbers or strings"
                        )
                    info = infos[name]
                    count = 1
                    for size in decl.shape:
                        count *= size
                    if info.file_size < count * decl.dtype.itemsize:
                        raise DataError(
                            f"{path}: member {info.filename} declares shape {decl.shape} of "
                            f"{decl.dtype} ({count * decl.dtype.itemsize} bytes) but holds "
                            f"{info.file_size} bytes; the archive is truncated or corrupt"
                        )
                    with archive.open(info) as handle:
                        out[name] = np.lib.format.read_array(handle, allow_pickle=False)
        except DataError:
            raise
        except (OSError, EOFError, zipfile.BadZipFile, ValueError, RuntimeError) as exc:
            raise failed(exc) from None
        return out

    return members, load


# --------------------------------------------------------------------------- vectors


def _vector_length(shape: tuple[int, ...]) -> int | None:
    """Samples of a vector (1-D, row or column, or 1x1) of ``shape``, else None."""
    if len(shape) <= 1:
        return int(shape[0]) if shape else 1
    if len(shape) == 2 and min(shape) <= 1:
        return max(shape) if min(shape) == 1 else 0
    return None


def _axes_layout(shape: tuple[int, ...], n: int | None) -> tuple[int, int] | None:
    """For a 2-D array of several axes: (the dimension that counts samples, the number of axes).

    The sample dimension is the one as long as the time column (``n``), else the longer.
    """
    if len(shape) != 2 or min(shape) <= 1:
        return None
    rows, cols = shape
    if n is not None and (rows == n) != (cols == n):
        return (0, cols) if rows == n else (1, rows)
    return (0, cols) if rows >= cols else (1, rows)


def _is_numeric(decl: Declared) -> bool:
    return decl.dtype.kind in "biuf"


def _as_vector(value: object) -> np.ndarray | None:
    """A 1-D view of a vector (1-D, row or column, or 1x1), else None."""
    arr = np.asarray(value)
    if arr.ndim <= 1:
        return arr.reshape(-1)
    if arr.ndim == 2 and min(arr.shape) <= 1:
        return arr.reshape(-1)
    return None


def _not_a_vector(path: Path, kind: str, label: str, shape: tuple[int, ...], n: int | None) -> DataError:
    """The error for a wanted variable of ``shape`` that is no vector (with a hint when it holds several axes)."""
    if len(shape) == 2 and min(shape) > 1:
        dim = _axes_layout(shape, n)
        axes = dim[1] if dim else min(shape)
        return DataError(
            f"{path}: {kind} {label} has shape {shape}; expected a vector (1-D, or a row "
            f"or column) with one value per sample. If it holds {axes} axes of one signal: "
            f"a model serves one axis, pick one with axis=N (0 to {axes - 1}, counted from 0)",
            suggest={"axis": "0"},
        )
    return DataError(
        f"{path}: {kind} {label} has shape {shape}; expected a vector "
        "(1-D, or a row or column) with one value per sample"
    )


def _measure(
    path: Path, kind: str, name: str, label: str, decl: Declared, axis: int | None, n: int | None, wanted: bool
) -> tuple[int | None, tuple[int, int] | None, str]:
    """A variable's samples (None: not a numeric vector) and, for one axis of several, its layout
    (see :func:`_axes_layout`); the third item, when not empty, is why it is ignored.

    A wanted variable that cannot be read as a signal is an error instead.
    """
    shape = decl.shape
    length = _vector_length(shape)
    layout = None
    if length is None and axis is not None:
        layout = _axes_layout(shape, n)
        if layout is not None:
            length = shape[layout[0]]
            if axis >= layout[1]:
                if wanted:
                    raise DataError(
                        f"{path}: {kind} {label} has shape {shape}: {layout[1]} axes of "
                        f"{length} samples, but axis={axis} is asked; axes count from 0, so "
                        f"give axis=0 to {layout[1] - 1}",
                        suggest={"axis": "0"},
                    )
                return None, None, f"ignored (shape {shape}, no axis {axis})"
    if length is not None and name != ID_COLUMN and not _is_numeric(decl):
        if wanted:
            what = "Python objects or a cell array" if decl.dtype.kind == "O" else f"dtype {decl.dtype}"
            raise DataError(f"{path}: {kind} {label} is not numeric ({what}); store real numbers")
        length = None
    if length is None and wanted:
        raise _not_a_vector(path, kind, label, shape, n)
    return length, layout, ""


@dataclasses.dataclass
class _Selection:
    """The variables that become columns: ours -> the file's (``chosen``), those kept (ours -> their
    layout, None for a vector), those ignored and why, the samples ``n`` and the column that set it."""

    chosen: dict[str, str]
    ignored: list[tuple[str, str]]
    keep: dict[str, tuple[int, int] | None] = dataclasses.field(default_factory=dict)
    n: int | None = None
    first: str = ""


def _select(
    path: Path, members: Mapping[str, Declared], wanted: set[str], selection: _Selection, axis: int | None, kind: str
) -> None:
    """Measure every chosen variable, the time column first (it sets the length; without one, the first
    known signal), and keep in ``selection`` the signal vectors of that length."""
    chosen = selection.chosen
    order = [TIME_COLUMN] if TIME_COLUMN in chosen else []
    order += [name for name in chosen if name in wanted and name != TIME_COLUMN]
    for name in [*order, *(name for name in chosen if name not in order)]:
        decl = members[chosen[name]]
        label = column_label(chosen[name], name)
        n = selection.n
        length, layout, why = _measure(path, kind, name, label, decl, axis, n, name in wanted)
        if why:
            selection.ignored.append((chosen[name], why))
            continue
        if n is None and length is not None:
            n = selection.n = length
            selection.first = name
        if length is None or length != n:
            if name in wanted:
                raise DataError(
                    f"{path}: variables have inconsistent lengths: {selection.first} has {n} "
                    f"samples but {label} has shape {decl.shape}; every variable needs one value "
                    "per sample time"
                )
            logger.debug("%s: ignoring %s %s, shape %s", path, kind, name, decl.shape)
            selection.ignored.append((chosen[name], f"ignored (shape {decl.shape}, not a signal vector)"))
            continue
        check_bare(path, name)
        selection.keep[name] = layout


def _read_vectors(
    path: Path, members: Mapping[str, Declared], selection: _Selection, load: Loader, axis: int | None, kind: str
) -> tuple[dict[str, np.ndarray], list[str]]:
    """Load the kept variables and take the vector (or the axis) of each: ours -> vector, and the notes."""
    chosen, n = selection.chosen, selection.n
    arrays = load([chosen[name] for name in selection.keep])
    vectors: dict[str, np.ndarray] = {}
    notes = []
    for name, layout in selection.keep.items():
        value = np.asarray(arrays[chosen[name]])
        if value.shape != members[chosen[name]].shape and value.dtype.kind not in "OUS":
            raise DataError(
                f"{path}: {kind} {chosen[name]} declares shape {members[chosen[name]].shape} but "
                f"reads as {value.shape}; corrupt file?"
            )
        if layout is None:
            vec = _as_vector(value)
        else:
            vec = value[:, axis] if layout[0] == 0 else value[axis, :]
            notes.append(f"{name}: {kind} {chosen[name]} has {layout[1]} axes; axis {axis} read (axis=)")
        if vec is None or vec.shape[0] != n:
            raise DataError(f"{path}: {kind} {chosen[name]} has shape {value.shape}; expected a vector of {n} samples")
        vectors[name] = vec
    return vectors, notes


def _float_columns(vectors: Mapping[str, np.ndarray]) -> tuple[dict[str, np.ndarray], float]:
    """The vectors as float64 columns, and the time offset taken off integer time stamps."""
    offset = 0.0
    columns = {}
    for name, vec in vectors.items():
        if name == TIME_COLUMN and vec.dtype.kind in "iu" and vec.size and int(vec.max()) < 2**63:
            # integer time stamps (epoch microseconds): subtract the first in integers, so
            # the steps stay exact in float64; the offset becomes the trajectories' t0
            ints = vec.astype(np.int64)
            offset = float(ints[0])
            columns[name] = (ints - ints[0]).astype(np.float64)
        else:
            columns[name] = vec.astype(np.float64)
    return columns, offset


def table_from_arrays(
    path: Path,
    raw: Mapping[str, np.ndarray | Declared],
    options: ReadOptions,
    required: tuple[str, ...],
    *,
    where: Callable[[int], str] | None = None,
    load: Loader | None = None,
    budget: Budget | None = None,
    kind: str = "variable",
) -> Table:
    """Name, select, budget and read the variables of an array file.

    ``raw`` maps each variable's name to its array, or, with ``load``, to its
    :class:`Declared` shape and dtype; only the variables that become columns are
    then read (``load(names)``), after :meth:`Budget.charge`. ``kind`` names them
    in messages (``"variable"``, ``"dataset"``).
    """
    if load is None:
        raw, load = _loaded(raw)  # type: ignore[arg-type]
    members: dict[str, Declared] = dict(raw)  # type: ignore[arg-type]
    budget = budget or Budget(path)
    found = list(members)
    if not found:
        raise DataError(
            f"{path}: holds no variables; expected vectors named {TIME_COLUMN}, reference_um, actual_um, ..."
        )
    check_sources(path, options.mapping, found)
    decls = list(members.values())
    axis = options.axis

    def is_text(j: int) -> bool:
        decl = decls[j]
        if not _is_numeric(decl):
            return True
        return _vector_length(decl.shape) is None and (axis is None or _axes_layout(decl.shape, None) is None)

    names = resolve_names(path, found, options, required, numbers=False, is_text=is_text, check_all=False)
    # Known columns and required ones must be vectors; other variables (a scalar Ts, a
    # matrix of gains) are left out, as are vectors of another length than time_s.
    wanted = {*KNOWN_COLUMNS, *(column_name(s) for s in required), *dict(names.declared)}
    chosen = {col: src for col, src in zip(names.columns, found, strict=True) if col is not None}
    selection = _Selection(chosen, list(names.ignored))
    _select(path, members, wanted, selection, axis, kind)
    n = selection.n
    if n == 0 or n is None:
        empty = selection.first if n == 0 else "every signal"
        raise DataError(f"{path}: {empty} is empty; the file holds no samples")
    for name in selection.keep:
        decl = members[chosen[name]]
        budget.charge(f"{kind} {column_label(chosen[name], name)}", decl.shape, decl.dtype)
    vectors, notes = _read_vectors(path, members, selection, load, axis, kind)
    ids = _ids_of(path, vectors.pop(ID_COLUMN)) if ID_COLUMN in vectors else None
    columns, offset = _float_columns(vectors)
    return Table(
        columns,
        ids,
        where or (lambda row: f"data row {row + 1}"),
        sources={k: v for k, v in chosen.items() if k in columns or k == ID_COLUMN},
        declared=dict(names.declared),
        ignored=selection.ignored,
        notes=notes,
        time_offset=offset,
    )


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
            f"{path}: variable {ID_COLUMN}, data row {row + 1}: ids must be finite numbers or strings, got {vec[row]!r}"
        )
    unique, codes = np.unique(vec, return_inverse=True)
    names = [str(int(u)) if float(u).is_integer() else repr(float(u)) for u in unique]
    return codes, names
