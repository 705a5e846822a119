"""From a file's column (variable) names to ours: ignore, mapping, unit suffixes, checks.

Shared by every format reader, so ``--ignore``, ``--map`` and a suffix such as
``actual_mm`` mean the same in a CSV, ``.mat``, ``.npz`` or HDF5 file.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from pathlib import Path

from piezotrack.errors import DataError
from piezotrack.io.columns import KNOWN_COLUMNS, check_columns, listing
from piezotrack.io.layout import ReadOptions
from piezotrack.io.units import split_unit_suffix
from piezotrack.trajectory import column_name


@dataclasses.dataclass(frozen=True)
class Names:
    """Our column for each of a file's columns (None: left out), and why some are left out."""

    columns: tuple[str | None, ...]
    declared: tuple[tuple[str, str], ...]  # (our column, unit its name suffix declares)
    ignored: tuple[tuple[str, str], ...]  # (file's name, reason)


def resolve_names(
    path: Path,
    found: Sequence[str],
    options: ReadOptions,
    required: tuple[str, ...],
    *,
    numbers: bool,
    is_text: Callable[[int], bool],
    check_all: bool = True,
) -> Names:
    """Apply ``options.ignore``, ``options.mapping`` and unit suffixes to ``found``.

    Parameters
    ----------
    path : Path
        The file, for messages.
    found : sequence of str
        The file's names, in file order.
    options : ReadOptions
        The read options.
    required : tuple of str
        Signals that must be present.
    numbers : bool
        Whether ``ignore`` may give 1-based column numbers (delimited text).
    is_text : callable
        ``is_text(j)``: whether column ``j`` holds text, not numbers. An unknown text
        column that nothing maps or requires is left out (with a reason), not refused.
    check_all : bool
        Check every kept name (CSV); else only the known and required ones (arrays).

    Raises
    ------
    DataError
        An ignored or mapped name the file lacks, a duplicate, a bare signal name,
        no time column (without ``rate_hz``), a required signal missing.
    """
    ignore_names = {k for k in options.ignore if isinstance(k, str)}
    ignore_numbers = {k for k in options.ignore if isinstance(k, int)}
    if ignore_numbers and not numbers:
        raise DataError(
            f"{path}: ignore gives column number(s) {sorted(ignore_numbers)}, which only "
            "delimited text files have; name the variables to ignore instead"
        )
    absent = sorted(ignore_names - set(found))
    if absent:
        raise DataError(
            f"{path}: ignore names {', '.join(map(repr, absent))}, which the file does not "
            f"have; found columns: {listing(found)}"
        )
    wanted_targets = {*KNOWN_COLUMNS, *(column_name(s) for s in required)}
    columns: list[str | None] = []
    declared: list[tuple[str, str]] = []
    ignored: list[tuple[str, str]] = []
    for j, source in enumerate(found):
        if source in ignore_names or (j + 1) in ignore_numbers:
            if source in options.mapping:
                raise DataError(
                    f"{path}: column {source} is both ignored and mapped (to "
                    f"{options.mapping[source]}); give it in only one of ignore and mapping"
                )
            columns.append(None)
            ignored.append((source, "ignored (as asked)"))
            continue
        target = options.mapping.get(source, source)
        split = split_unit_suffix(target) if target not in KNOWN_COLUMNS else None
        if split is not None:
            target, unit = split
            declared.append((target, unit))
        wanted = target in wanted_targets or source in options.mapping or split is not None
        if not wanted and is_text(j):
            columns.append(None)
            ignored.append((source, "ignored (not numeric)"))
            continue
        columns.append(target)
    kept = [c for c in columns if c is not None]
    if not check_all:
        kept = [c for c in kept if c in wanted_targets]
    check_columns(path, kept, found, required, need_time=options.rate_hz is None)
    return Names(tuple(columns), tuple(declared), tuple(ignored))
