"""Reading MATLAB ``.mat`` (v5 through scipy, v7.3 through h5py) and ``.npz`` files.

Each variable is a vector (1-D, row or column) named like a CSV column;
:func:`table_from_arrays` turns them into a :class:`~piezotrack.io.columns.Table`.
"""

from __future__ import annotations

import logging
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

from piezotrack.errors import DataError
from piezotrack.io.columns import (
    ID_COLUMN,
    KNOWN_COLUMNS,
    TIME_COLUMN,
    Table,
    check_bare,
    check_sources,
    column_label,
)
from piezotrack.io.layout import ReadOptions
from piezotrack.io.names import resolve_names
from piezotrack.trajectory import column_name

logger = logging.getLogger(__name__)



def read_mat(path: Path) -> dict[str, np.ndarray]:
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


def read_npz(path: Path) -> dict[str, np.ndarray]:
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


def _is_numeric_vector(value: object) -> bool:
    vec = _as_vector(value)
    return vec is not None and vec.dtype.kind in "biuf"


def table_from_arrays(
    path: Path,
    raw: dict[str, np.ndarray],
    options: ReadOptions,
    required: tuple[str, ...],
    *,
    where: Callable[[int], str] | None = None,
) -> Table:
    found = list(raw)
    if not found:
        raise DataError(
            f"{path}: holds no variables; expected vectors named {TIME_COLUMN}, "
            "reference_um, actual_um, ..."
        )
    check_sources(path, options.mapping, found)
    values = list(raw.values())
    names = resolve_names(
        path,
        found,
        options,
        required,
        numbers=False,
        is_text=lambda j: not _is_numeric_vector(values[j]),
        check_all=False,
    )
    # Known columns and required ones must be vectors; other variables (a scalar Ts, a
    # matrix of gains) are left out, as are vectors of another length than time_s.
    wanted = {*KNOWN_COLUMNS, *(column_name(s) for s in required), *dict(names.declared)}
    arrays = {
        col: value for col, value in zip(names.columns, values, strict=True) if col is not None
    }
    sources = {
        col: src for col, src in zip(names.columns, found, strict=True) if col is not None
    }
    ignored = list(names.ignored)
    n = None
    vectors: dict[str, np.ndarray] = {}
    order = [TIME_COLUMN] if TIME_COLUMN in arrays else []
    # the time column sets the length; without one (rate_hz), the first known signal
    order += [name for name in arrays if name in wanted and name != TIME_COLUMN]
    for name in [*order, *(name for name in arrays if name not in order)]:
        shape = np.shape(arrays[name])
        label = column_label(sources[name], name)
        vec = _as_vector(arrays[name])
        if vec is not None and name != ID_COLUMN and vec.dtype.kind not in "biuf":
            if name in wanted:
                raise DataError(
                    f"{path}: variable {label} is not numeric (dtype {vec.dtype}); "
                    "store real numbers"
                )
            vec = None
        if vec is None and name in wanted:
            raise DataError(
                f"{path}: variable {label} has shape {shape}; expected a vector "
                "(1-D, or a row or column) with one value per sample"
            )
        if n is None and vec is not None:
            n = vec.shape[0]
            first = name
        if vec is None or vec.shape[0] != n:
            if name in wanted:
                raise DataError(
                    f"{path}: variables have inconsistent lengths: {first} has {n} "
                    f"samples but {label} has shape {shape}; every variable needs one value "
                    "per sample time"
                )
            logger.debug("%s: ignoring variable %s, shape %s", path, name, shape)
            ignored.append((sources[name], f"ignored (shape {shape}, not a signal vector)"))
            continue
        check_bare(path, name)
        vectors[name] = vec
    if n == 0 or n is None:
        empty = first if n == 0 else "every signal"
        raise DataError(f"{path}: {empty} is empty; the file holds no samples")
    ids = _ids_of(path, vectors.pop(ID_COLUMN)) if ID_COLUMN in vectors else None
    columns = {name: vec.astype(np.float64) for name, vec in vectors.items()}
    return Table(
        columns,
        ids,
        where or (lambda row: f"data row {row + 1}"),
        sources={k: v for k, v in sources.items() if k in columns or k == ID_COLUMN},
        declared=dict(names.declared),
        ignored=ignored,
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
            f"{path}: variable {ID_COLUMN}, data row {row + 1}: ids must be finite numbers "
            f"or strings, got {vec[row]!r}"
        )
    unique, codes = np.unique(vec, return_inverse=True)
    names = [str(int(u)) if float(u).is_integer() else repr(float(u)) for u in unique]
    return codes, names
