"""Reading delimited text (CSV, ``;``, tab, whitespace) into a :class:`~piezotrack.io.columns.Table`.

The dialect (delimiter, decimal comma, header row or not) is detected from the
first rows unless :class:`~piezotrack.io.layout.ReadOptions` gives it. The data
are parsed in blocks of lines through ``np.loadtxt``; a block that does not
parse is parsed again field by field, which names the row, line and column at
fault. So a bad field costs one block of careful parsing, not the whole file,
and memory stays near the size of the result.
"""

from __future__ import annotations

import csv
import dataclasses
import itertools
import logging
import re
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from piezotrack.errors import DataError
from piezotrack.io.columns import ID_COLUMN, Table, check_sources, column_label, listing, shorten
from piezotrack.io.layout import ReadOptions
from piezotrack.io.names import resolve_names

logger = logging.getLogger(__name__)

_BLOCK = 65536  # lines parsed per np.loadtxt call
_SNIFF = 50  # non-blank lines looked at to detect the dialect
# A decimal number as np.loadtxt reads it. Python's float() also takes '3_0.5' (30.5)
# and non-ASCII digits, which no lab export means: the careful path refuses them too.
_NUMBER = re.compile(r"\s*[+-]?(?:(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|nan|inf|infinity)\s*", re.IGNORECASE | re.ASCII)
_DECIMAL_COMMA = re.compile(r"\s*[+-]?\d+,\d+(?:[eE][+-]?\d+)?\s*", re.ASCII)
# In a decimal-comma file a '.' is a thousands separator, and only as such: groups of three
# digits after a first group of one to three (1.234,5; 30.001; -12.345.678), no exponent.
# A space (or a no-break or thin space) between such groups is one too (1 234,5).
_THOUSANDS = re.compile(r"\s*[+-]?[1-9]\d{0,2}(?:\.\d{3})+(?:,\d*)?\s*", re.ASCII)
_SPACED = re.compile(r"\s*[+-]?[1-9]\d{0,2}(?:[ \u00a0\u202f]\d{3})+(?:,\d*)?\s*")
_GROUP_SPACES = str.maketrans("", "", " \u00a0\u202f")
_DELIMITER_NAMES = {",": "','", ";": "';'", "\t": "tab", " ": "whitespace"}


def strict_float(text: str, decimal: str = ".") -> float:
    """A decimal number, or ValueError; no underscores, no non-ASCII digits.

    >>> strict_float("-2e-3"), strict_float("1,5", ",")
    (-0.002, 1.5)
    >>> strict_float("3_0.5")
    Traceback (most recent call last):
    ...
    ValueError: '3_0.5' is not a decimal number

    With a decimal comma a '.' separates thousands (groups of three digits):

    >>> strict_float("1.234,5", ","), strict_float("30.001", ","), strict_float("0,0001", ",")
    (1234.5, 30001.0, 0.0001)
    >>> strict_float("1.23,4", ",")
    Traceback (most recent call last):
    ...
    ValueError: '1.23,4' has a '.' that is not a thousands separator
    """
    if decimal == "," and "." in text:
        if not _THOUSANDS.fullmatch(text):
            raise ValueError(f"{text!r} has a '.' that is not a thousands separator")
        text = text.replace(".", "")
    elif decimal == "," and _SPACED.fullmatch(text):
        text = text.strip().translate(_GROUP_SPACES)
    s = text.replace(",", ".") if decimal == "," else text
    if not _NUMBER.fullmatch(s):
        raise ValueError(f"{text!r} is not a decimal number")
    return float(s)


def is_strict_number(text: str, decimal: str = ".") -> bool:
    try:
        strict_float(text, decimal)
    except ValueError:
        return False
    return True


def _open_text(path: Path):
    return open(path, newline="", encoding="utf-8-sig")  # noqa: SIM115


def _lines(handle) -> Iterator[tuple[int, str]]:
    """(line number from 1, text) of the non-blank lines."""
    for number, line in enumerate(handle, 1):
        if line.strip():
            yield number, line.rstrip("\r\n")


def _split(line: str, delimiter: str) -> list[str]:
    if delimiter == " ":
        return line.split()
    if '"' not in line:
        return line.split(delimiter)
    try:
        return next(csv.reader([line], delimiter=delimiter))
    except csv.Error:  # a quoted field longer than csv's field size limit (131072 characters)
        return _split_quoted(line, delimiter)


def _split_quoted(line: str, delimiter: str) -> list[str]:
    """The fields of ``line`` as ``csv.reader`` splits them, without its field size limit.

    >>> _split_quoted('1,"a,b",2', ",")
    ['1', 'a,b', '2']
    """
    fields: list[str] = []
    field: list[str] = []
    quoted = False
    k = 0
    while k < len(line):
        c = line[k]
        if quoted:
            if c == '"' and line[k + 1 : k + 2] == '"':
                field.append('"')
                k += 1
            elif c == '"':
                quoted = False
            else:
                field.append(c)
        elif c == '"' and not field:
            quoted = True
        elif c == delimiter:
            fields.append("".join(field))
            field = []
        else:
            field.append(c)
        k += 1
    fields.append("".join(field))
    return fields


def _rows(lines: list[str], delimiter: str) -> Iterator[list[str]]:
    """The fields of each line (``csv.reader`` when it can, :func:`_split_quoted` else)."""
    if delimiter == " ":
        yield from (line.split() for line in lines)
        return
    for line in lines:
        yield _split(line, delimiter)


def _detect_delimiter(lines: list[str]) -> str:
    """The delimiter of the sampled lines.

    The candidates (tab, ';', ',', whitespace) are those that split every line into the
    same number (> 1) of fields. Of several, the one whose data fields (the lines after
    the first, which may be a header) are most often numbers wins, ties in that order:
    ``0,5 1,5`` is whitespace with decimal commas, not three comma fields. With none,
    the one that splits the first line into the most fields (the row checks explain).
    """
    candidates = []
    for cand in ("\t", ";", ",", " "):
        counts = {len(_split(line, cand)) for line in lines}
        if len(counts) == 1 and counts.pop() > 1:
            candidates.append(cand)
    if not candidates:
        return max(("\t", ";", ","), key=lambda c: len(_split(lines[0], c)))
    if len(candidates) == 1:
        return candidates[0]
    body = lines[1:] or lines

    def numeric_share(cand: str) -> float:
        fields = [f for line in body for f in _split(line, cand)]
        decimals = (".",) if cand == "," else (".", ",")
        return max(sum(is_strict_number(f, d) for f in fields) for d in decimals) / len(fields)

    return max(candidates, key=numeric_share)


def read_csv(path: Path, options: ReadOptions, required: tuple[str, ...]) -> Table:
    try:
        return _read_csv_text(path, options, required)
    except UnicodeDecodeError as exc:
        raise DataError(f"{path}: is not UTF-8 text ({exc}); save the file as UTF-8") from None


def _read_csv_text(path: Path, options: ReadOptions, required: tuple[str, ...]) -> Table:
    with _open_text(path) as handle:
        sample = []
        for item in _lines(handle):
            sample.append(item)
            if len(sample) == _SNIFF:
                break
    if not sample:
        raise DataError(
            f"{path}: the file is empty; expected a header row such as "
            "'time_s,reference_um,actual_um' and one row per sample"
        )
    skip = 0  # lines before the header (or the first data row)
    sep = sample[0][1].strip()
    if len(sep) == 5 and sep.lower().startswith("sep="):  # Excel's "sep=;" first line
        skip = sample[0][0]
        sample = sample[1:]
        if not options.delimiter:
            options = dataclasses.replace(options, delimiter=sep[4])
        if not sample:
            raise DataError(f"{path}: holds only the line {sep!r}; expected a header and data")
    delimiter = options.delimiter or _detect_delimiter([line for _, line in sample])
    first_line, first = sample[0]
    first_fields = [f.strip() for f in _split(first, delimiter)]
    data_sample = [_split(line, delimiter) for _, line in sample[1:]]
    decimal = options.decimal
    if decimal is None:
        rows = data_sample + [first_fields]
        looks = delimiter != "," and any(_DECIMAL_COMMA.fullmatch(f) for row in rows for f in row)
        decimal = "," if looks else "."
    # A row of numbers is data; an empty field is a missing number, not a column name.
    filled = [f for f in first_fields if f]
    headerless = bool(filled) and all(is_strict_number(f, decimal) for f in filled)
    if headerless and options.columns is None:
        raise DataError(
            f"{path}: line {first_line} ({first[:60]!r}) is data, not a header row; the "
            f"file needs a header row naming its columns, such as time_s,actual_um, or the "
            f"names of its {len(first_fields)} columns in order as the columns setting, e.g. "
            f"columns={tuple(_example_columns(len(first_fields)))!r}",
            suggest={"columns": ",".join(_example_columns(len(first_fields)))},
        )
    if options.columns is not None and len(options.columns) != len(first_fields):
        raise DataError(
            f"{path}: line {first_line} has {len(first_fields)} fields (delimiter "
            f"{_DELIMITER_NAMES[delimiter]}) but columns names {len(options.columns)} "
            f"({','.join(options.columns)}); name every column, in order"
        )
    found = list(options.columns) if options.columns is not None else first_fields
    if not headerless:
        _check_header(path, first_line, first_fields, sample[1:], delimiter, decimal)
    if options.columns is not None and not headerless:
        logger.info("%s: header row %s replaced by the given columns %s", path, first_fields, list(options.columns))
    ignored_numbers = {k for k in options.ignore if isinstance(k, int)}
    for k in sorted(ignored_numbers):
        if k > len(found):
            raise DataError(f"{path}: ignore names column {k} but the file has {len(found)} columns ({listing(found)})")
    for k, name in enumerate(found, 1):
        if not name:
            if k in ignored_numbers:
                found[k - 1] = f"column {k}"
                continue
            raise DataError(
                f"{path}: header (line {first_line}) column {k} has no name; every column "
                f"needs a name such as time_s: leave it out with ignore=({k},), or name all "
                "columns with columns=(...)",
                suggest={"ignore": str(k), "columns": "NAME,..."},
            )
    check_sources(path, options.mapping, found)
    header_line = skip if headerless else first_line
    data_rows = sample[1:] if not headerless else sample
    if not data_rows:
        raise DataError(
            f"{path}: has a header row but no data rows; expected one row per sample under the header {','.join(found)}"
        )
    first_data = _split(data_rows[0][1], delimiter)
    names = resolve_names(
        path,
        found,
        options,
        required,
        numbers=True,
        is_text=lambda j: j < len(first_data) and not is_strict_number(first_data[j], decimal),
    )
    layout = (
        f"delimited text: delimiter {_DELIMITER_NAMES[delimiter]}, decimal "
        f"{'comma' if decimal == ',' else 'point'}, "
        + ("no header row (columns given)" if headerless else f"header row at line {header_line}")
    )
    blocks, id_names, where = _parse(path, header_line, delimiter, decimal, names, found)

    def column(j: int) -> np.ndarray:  # one copy per column; the blocks are freed after
        return np.concatenate([block[:, j] for block in blocks])

    sources = {}
    columns = {}
    id_index = None
    for j, col in enumerate(names.columns):
        if col is None:
            continue
        sources[col] = found[j]
        if col == ID_COLUMN:
            id_index = j
        else:
            columns[col] = column(j)
    ids = None
    if id_index is not None:
        ids = (column(id_index).astype(np.int64), id_names)
        for code, name in enumerate(id_names):
            if not name:
                row = int(np.argmax(ids[0] == code))
                raise DataError(
                    f"{path}: column {ID_COLUMN}, {where(row)}: the trajectory id is empty; "
                    "give every row the id of its trajectory"
                )
    return Table(
        columns, ids, where, sources=sources, declared=dict(names.declared), ignored=list(names.ignored), layout=layout
    )


#: Longest column name in a header row; a longer first field is metadata, not a name.
_MAX_NAME = 1000
#: A header with more columns than this whose rows start with a name is a transposed export.
_MAX_COLUMNS = 1000


def _check_header(
    path: Path, line: int, fields: list[str], rows: list[tuple[int, str]], delimiter: str, decimal: str
) -> None:
    """Refuse a header row that is metadata (a name longer than :data:`_MAX_NAME`) or a
    transposed export (one row per signal: many columns, each row starting with a name)."""
    long = [k for k, f in enumerate(fields, 1) if len(f) > _MAX_NAME]
    if long and len(fields) == 1:  # a long name beside others is only long: read on
        k = long[0]
        raise DataError(
            f"{path}: line {line} is taken for the header row, but its column {k} is "
            f"{len(fields[k - 1])} characters long ({shorten(fields[k - 1], 30)!r}), not a column "
            "name; if it is metadata, remove it (and any other line above the header row)"
        )
    if len(fields) > _MAX_COLUMNS and rows:
        names = [_split(text, delimiter)[0].strip() for _, text in rows]
        if all(name and not is_strict_number(name, decimal) for name in names):
            raise DataError(
                f"{path}: line {line} has {len(fields)} fields and each following line starts "
                f"with a name ({shorten(', '.join([fields[0], *names]), 60)}): the file looks "
                "transposed, one row per signal; piezotrack reads one row per sample, one column "
                "per signal: transpose it (e.g. numpy.loadtxt(..., dtype=str).T) and save it again"
            )


def _example_columns(width: int) -> list[str]:
    known = {
        1: ["actual_um"],
        2: ["time_s", "actual_um"],
        3: ["time_s", "reference_um", "actual_um"],
        4: ["time_s", "reference_um", "actual_um", "voltage_V"],
    }
    if width in known:
        return known[width]
    return ["index", *known[4], *(f"col{k}" for k in range(6, width + 1))][:width]


def _where(starts: list[int], maps: list[int | np.ndarray]):
    """0-based data row -> "data row k (line l)"; ``maps[b]`` is the first line of block
    ``b`` (rows on consecutive lines) or the line of each of its rows."""
    first_rows = np.array(starts)

    def where(row: int) -> str:
        b = int(np.searchsorted(first_rows, row, side="right")) - 1
        m = maps[b]
        line = m + (row - starts[b]) if isinstance(m, int) else int(m[row - starts[b]])
        return f"data row {row + 1} (line {line})"

    return where


def _parse(path: Path, header_line: int, delimiter: str, decimal: str, names, found):
    """All data rows: (blocks of shape (rows, columns), id names, row -> "data row k (line l)")."""
    width = len(found)
    codes: dict[str, int] = {}
    cols = names.columns
    id_index = cols.index(ID_COLUMN) if ID_COLUMN in cols else None
    dummy = [j for j, col in enumerate(cols) if col is None]

    def code_of(text: str) -> float:
        key = text.strip()
        if len(key) >= 2 and key[0] == key[-1] == '"':
            key = key[1:-1]
        return float(codes.setdefault(key, len(codes)))

    converters: dict[int, object] = {j: (lambda s: 0.0) for j in dummy}
    if id_index is not None:
        converters[id_index] = code_of
    replace = decimal == "," and id_index is None
    if decimal == "," and id_index is not None:
        for j in range(width):
            if j not in converters:
                converters[j] = lambda s: strict_float(s, ",")
    # a trajectory id column without decimal commas: numbers by the C parser, ids split off
    # in Python (a per-row converter costs about 6 us a row, most of reading a large file)
    fast_ids = id_index is not None and decimal != "," and delimiter != " "
    # a whole field of digit groups (1.234 or -12.345,67): its dots dropped before ',' becomes '.'
    edge = r"\s\"" + ("" if delimiter == " " else re.escape(delimiter))
    thousands = re.compile(rf"(?<![^{edge}])([+-]?[1-9]\d{{0,2}}(?:\.\d{{3}})+)(?=(?:,\d*)?(?:[{edge}]|$))")
    blocks: list[np.ndarray] = []
    starts: list[int] = []
    maps: list[int | np.ndarray] = []
    rows = 0
    with _open_text(path) as handle:
        for _ in range(header_line):  # the header and the blank lines before it
            next(handle)
        consumed = header_line
        while True:
            raw = list(itertools.islice(handle, _BLOCK))
            if not raw:
                break
            first = consumed + 1
            consumed += len(raw)
            blank = [k for k, t in enumerate(raw) if t.isspace()] if any(map(str.isspace, raw)) else []
            line_map: int | np.ndarray = first
            if blank:
                keep = np.ones(len(raw), bool)
                keep[blank] = False
                line_map = np.flatnonzero(keep) + first
                raw = [text for text, k in zip(raw, keep, strict=True) if k]
                if not raw:
                    continue
            texts = raw
            try:
                if replace:
                    if any("." in t for t in raw):  # thousands separators (1.234,5), or a mistake
                        texts = [thousands.sub(_drop_dots, t) for t in raw]
                        if any("." in t for t in texts):
                            raise ValueError("a '.' in a decimal-comma file")  # the careful path names it
                    texts = [t.replace(",", ".") for t in texts]
                matrix = _fast_ids(texts, delimiter, width, id_index, dummy, codes) if fast_ids else None
                if matrix is None:
                    matrix = np.loadtxt(
                        texts,
                        delimiter=None if delimiter == " " else delimiter,
                        comments=None,
                        quotechar=None if delimiter == " " else '"',
                        ndmin=2,
                        dtype=np.float64,
                        converters=converters or None,
                    )
                if matrix.shape[1] != width:
                    raise ValueError("width")
            except ValueError:
                numbers = range(line_map, line_map + len(raw)) if isinstance(line_map, int) else line_map
                block = [(int(n), t.rstrip("\r\n")) for n, t in zip(numbers, raw, strict=True)]
                matrix = _careful(path, block, rows, delimiter, decimal, cols, found, codes)
            blocks.append(matrix)
            starts.append(rows)
            maps.append(line_map)
            rows += matrix.shape[0]
    return blocks, list(codes), _where(starts, maps)


def _drop_dots(match: re.Match) -> str:
    return match.group(1).replace(".", "")


def _fast_ids(texts, delimiter, width, id_index, dummy, codes) -> np.ndarray | None:
    """A block with a trajectory id column, parsed without per-row converters.

    The numbers go through ``np.loadtxt``'s C parser; the ids are split off
    and coded in order of first appearance (``codes``, shared across blocks).
    Returns None (the caller then uses the converters) when an id is quoted;
    raises ValueError, like ``np.loadtxt``, when the block does not hold
    ``width`` fields a row or a field is not a number.
    """
    try:
        ids = np.array([t.split(delimiter, id_index + 1)[id_index] for t in texts])
    except IndexError:  # a row too short to reach the id column
        raise ValueError("width") from None
    if any(t.count(delimiter) != width - 1 for t in texts):  # every row, not a total that could cancel out
        raise ValueError("width")
    numeric = [j for j in range(width) if j != id_index and j not in dummy]
    matrix = np.zeros((len(texts), width))
    matrix[:, numeric] = np.loadtxt(
        texts, delimiter=delimiter, comments=None, quotechar='"', ndmin=2, dtype=np.float64, usecols=numeric
    )
    names, first, inverse = np.unique(ids, return_index=True, return_inverse=True)
    if any('"' in str(n) for n in names):
        return None
    code = np.empty(len(names))
    for k in np.argsort(first, kind="stable"):
        code[k] = codes.setdefault(str(names[k]).strip(), len(codes))
    matrix[:, id_index] = code[inverse.reshape(-1)]
    return matrix


def _careful(path, block, offset, delimiter, decimal, cols, found, codes) -> np.ndarray:
    """Parse a block (data rows ``offset`` on) field by field; DataError at the first bad one."""
    width = len(found)
    matrix = np.zeros((len(block), width))
    reader = _rows([line for _, line in block], delimiter)
    numeric = [j for j, col in enumerate(cols) if col is not None and col != ID_COLUMN]
    id_index = cols.index(ID_COLUMN) if ID_COLUMN in cols else None
    for k, fields in enumerate(reader):
        where = f"data row {offset + k + 1} (line {block[k][0]})"
        if len(fields) != width:
            raise DataError(
                f"{path}: {where} has {len(fields)} fields but the header has {width} "
                f"columns ({','.join(found)}); every row needs one value per column"
            )
        for j in numeric:
            try:
                matrix[k, j] = strict_float(fields[j], decimal)
            except ValueError:
                label = column_label(found[j], cols[j])
                if decimal == "," and "." in fields[j]:
                    raise DataError(
                        f"{path}: column {label}, {where}: {shorten(fields[j])!r} has a '.', but the "
                        "file is read with a decimal comma, where a '.' only separates thousands "
                        "(groups of three digits after the first: 1.234,5 or 30.001); correct the "
                        "number, or read the file with decimal='.' if its numbers use a point",
                        suggest={"decimal": "."},
                    ) from None
                if not fields[j].strip():
                    raise DataError(
                        f"{path}: column {label}, {where}: the field is empty (''); every sample needs "
                        "a number in this column (leave the column out with ignore=... if it is "
                        "not needed)",
                        suggest={"ignore": found[j]},
                    ) from None
                raise DataError(
                    f"{path}: column {label}, {where}: "
                    f"{shorten(fields[j])!r} is not a number; numeric "
                    "columns need decimal numbers such as " + ("1,5 or -2e-3" if decimal == "," else "1.5 or -2e-3")
                ) from None
        if id_index is not None:
            matrix[k, id_index] = codes.setdefault(fields[id_index].strip(), len(codes))
    return matrix
