"""Reading the CSV exchange format into a :class:`~piezotrack.io.columns.Table`.

A fast path through ``np.loadtxt``; where anything is off, a slow row-by-row
path that names the row, line and column at fault.
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from piezotrack.errors import DataError
from piezotrack.io.columns import ID_COLUMN, Table, check_columns, check_sources, is_number


def _nonblank(row: Sequence[str]) -> bool:
    return any(field.strip() for field in row)


def _open_text(path: Path):
    return open(path, newline="", encoding="utf-8-sig")  # noqa: SIM115


def read_csv(path: Path, mapping: dict[str, str], required: tuple[str, ...]) -> Table:
    try:
        return _read_csv_text(path, mapping, required)
    except UnicodeDecodeError as exc:
        raise DataError(f"{path}: is not UTF-8 text ({exc}); save the CSV as UTF-8") from None


def _read_csv_text(path: Path, mapping: dict[str, str], required: tuple[str, ...]) -> Table:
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
    check_sources(path, mapping, found)
    names = [mapping.get(name, name) for name in found]
    check_columns(path, names, found, required)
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
    return Table(columns, ids, where)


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
            if not is_number(row[j]):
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
