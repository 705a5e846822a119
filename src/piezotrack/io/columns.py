"""Column names, name mappings and the checks every reader shares.

The names of the exchange format (``time_s``, the ``<signal>_<unit>``
columns, ``trajectory``), :func:`parse_mapping` for files that use other
names, and :class:`Table`, what a format reader hands back before the checks
on the values (:mod:`piezotrack.io.files`).
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from piezotrack.errors import ConfigError, DataError
from piezotrack.io.units import split_unit_suffix
from piezotrack.trajectory import SIGNAL_UNITS, column_name

TIME_COLUMN = "time_s"
ID_COLUMN = "trajectory"
SIGNAL_OF_COLUMN = {column_name(s): s for s in SIGNAL_UNITS}
#: Column names with a meaning: time, the known signals, the trajectory id.
KNOWN_COLUMNS: tuple[str, ...] = (TIME_COLUMN, *SIGNAL_OF_COLUMN, ID_COLUMN)
#: Delimited text suffixes (the delimiter is detected or given, see ReadOptions).
TEXT_SUFFIXES = (".csv", ".txt", ".tsv", ".dat")
HDF5_SUFFIXES = (".h5", ".hdf5")
READ_SUFFIXES = (*TEXT_SUFFIXES, ".mat", ".npz", *HDF5_SUFFIXES)
WRITE_SUFFIXES = (".csv", ".npz")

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
    for source, target in split_pairs(
        text, "column mapping", "NAME=COLUMN", "t=time_s,y_meas=actual_um", one_equals_sign=True
    ):
        if source in mapping:
            raise ConfigError(f"column mapping {text!r} maps {source!r} twice; give it once")
        mapping[source] = target
    return check_mapping(mapping)


def split_pairs(
    text: str, what: str, form: str, example: str, *, one_equals_sign: bool = False
) -> Iterator[tuple[str, str]]:
    """The ``KEY=VALUE`` items of comma-separated ``text``, stripped, in order (none for blank text).

    An item without a key, an ``=`` or a value, or (with ``one_equals_sign``) with a second ``=``, is a
    :class:`ConfigError` saying that ``what`` is written as ``form`` pairs, e.g. ``example``.

    >>> list(split_pairs("a=1, b = 2", "settings", "NAME=VALUE", "a=1,b=2"))
    [('a', '1'), ('b', '2')]
    """
    if not text.strip():
        return
    for item in text.split(","):
        key, sep, value = (part.strip() for part in item.partition("="))
        if not (sep and key and value) or (one_equals_sign and "=" in value):
            raise ConfigError(
                f"bad {what} item {item.strip()!r} in {text!r}: write {form} pairs "
                f"separated by commas, e.g. {example!r}"
            )
        yield key, value


def str_items(mapping: Mapping[Any, Any], what: str) -> Iterator[tuple[str, str]]:
    """The items of ``mapping``; a key or value that is no str is a :class:`ConfigError` naming ``what``."""
    for key, value in mapping.items():
        if not isinstance(key, str) or not isinstance(value, str):
            raise ConfigError(f"{what} {key!r}: {value!r} must map a str to a str")
        yield key, value


def check_mapping(mapping: Mapping[str, str] | None) -> dict[str, str]:
    if mapping is None:
        return {}
    if not isinstance(mapping, Mapping):
        raise ConfigError(f"mapping must be a dict from your column names to ours, got {type(mapping).__name__}")
    targets: dict[str, str] = {}
    for source, target in str_items(mapping, "column mapping"):
        if target not in KNOWN_COLUMNS and split_unit_suffix(target) is None:
            hint = ""
            if target in SIGNAL_UNITS:
                hint = f" (did you mean {column_name(target)!r}?)"
            raise ConfigError(
                f"column mapping {source}={target}: {target!r} is not a known column{hint}; "
                f"known columns: {', '.join(KNOWN_COLUMNS)} (or a signal with another unit "
                "suffix, such as actual_mm, voltage_mV, time_ms)"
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
class Table:
    """Columns read from a file, before the checks on their values."""

    columns: dict[str, np.ndarray]  # by our column name, float64, time included
    ids: tuple[np.ndarray, list[str]] | None  # codes per row and the name of each code
    where: Callable[[int], str]  # 0-based data row -> "data row k (line l)"
    sources: dict[str, str] = dataclasses.field(default_factory=dict)  # ours -> file's name
    declared: dict[str, str] = dataclasses.field(default_factory=dict)  # ours -> unit by suffix
    ignored: list[tuple[str, str]] = dataclasses.field(default_factory=list)  # (name, why)
    layout: str = ""  # how the file was read, in words
    notes: list[str] = dataclasses.field(default_factory=list)  # conversions applied
    # added to the time column (in its unit until converted, then s): integer time stamps
    # are read relative to the first, so their steps stay exact in float64
    time_offset: float = 0.0
    time_unit: str = "s"  # the unit the time column was read in (before conversion to s)
    warnings: list[tuple[str, dict[str, str]]] = dataclasses.field(default_factory=list)  # (text, suggest)


def column_label(source: str, ours: str | None) -> str:
    """``actual_um``, or ``y (read as actual_um)`` when the file names it otherwise."""
    if ours is None or source == ours:
        return source
    return f"{source} (read as {ours})"


def check_required(required: Sequence[str]) -> tuple[str, ...]:
    if isinstance(required, str) or not all(isinstance(r, str) for r in required):
        raise ConfigError(f"required must be a tuple of signal names such as ('reference', 'actual'), got {required!r}")
    # Column names are accepted too ("actual_um" means the signal "actual").
    return tuple(SIGNAL_OF_COLUMN.get(r, r) for r in required if r != TIME_COLUMN)


def is_real(value: object) -> bool:
    return isinstance(value, int | float | np.integer | np.floating) and math.isfinite(value)


def shorten(text: str, limit: int = 60) -> str:
    """``text``, or its start and its length when longer than ``limit`` (for one-line messages).

    >>> shorten("x" * 100, 10)
    'xxxxxxxxxx... (100 characters)'
    """
    return text if len(text) <= limit else f"{text[:limit]}... ({len(text)} characters)"


def listing(names: Iterable[str]) -> str:
    names = [shorten(str(name)) for name in names]
    shown = ", ".join(names[:20]) + (f", ... ({len(names)} in all)" if len(names) > 20 else "")
    return shown or "none"


def check_columns(
    path: Path, columns: Sequence[str], found: Sequence[str], required: tuple[str, ...], *, need_time: bool = True
) -> None:
    """Checks on column names: duplicates, bare signal names, time and required columns."""
    seen: set[str] = set()
    for name in columns:
        if name in seen:
            raise DataError(
                f"{path}: column {name} appears twice (after mapping, if any); each column must appear once"
            )
        seen.add(name)
        check_bare(path, name)
    if TIME_COLUMN not in seen and need_time:
        hint = ""
        if found and all(is_number(name) for name in found):
            hint = " The first line looks like data: the file needs a header row."
        raise DataError(
            f"{path}: no {TIME_COLUMN} column (time in seconds); found columns: "
            f"{listing(found)}. Name the time column {TIME_COLUMN} or pass "
            f"mapping={{'<your name>': '{TIME_COLUMN}'}}; a file without a time column "
            f"needs its sample rate in Hz: rate_hz=...{hint}",
            suggest={"mapping": f"NAME={TIME_COLUMN}", "rate_hz": "HZ"},
        )
    missing = [column_name(s) for s in required if column_name(s) not in seen]
    if missing:
        raise DataError(
            f"{path}: missing required column(s) {', '.join(missing)}; found columns: "
            f"{listing(found)}. Add them or map your names to them with mapping=..."
        )


def check_bare(path: Path, name: str) -> None:
    """A known signal's name without its unit suffix leaves the unit unsaid."""
    if name in SIGNAL_UNITS:
        raise DataError(
            f"{path}: column {name!r} has no unit suffix; name it {column_name(name)!r} "
            f"or pass mapping={{{name!r}: {column_name(name)!r}}} if it is in "
            f"{SIGNAL_UNITS[name]}"
        )


def check_sources(path: Path, mapping: Mapping[str, str], found: Sequence[str]) -> None:
    absent = [name for name in mapping if name not in found]
    if absent:
        raise DataError(
            f"{path}: the column mapping names {', '.join(map(repr, absent))}, which the file "
            f"does not have; found columns: {listing(found)}"
        )


def is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True
