"""From a file's column (variable) names to ours: ignore, mapping, unit suffixes, checks.

Shared by every format reader, so ``--ignore``, ``--map`` and a suffix such as
``actual_mm`` mean the same in a CSV, ``.mat``, ``.npz`` or HDF5 file.

A name may carry its unit as lab software writes it: ``Time [ms]``, ``actual (mm)``
or ``time/ms`` (:func:`header_unit`). Such a unit declares the column's unit as a
suffix would: ``Time [ms]`` is read as the time in ms, ``actual (mm)`` as
``actual_mm``; a mapping of such a column to a name of another unit is refused.
Names piezotrack cannot place (``Setpoint [mm]``) get a suggested mapping
(:func:`suggest_mapping`) in the refusals and in ``inspect``.

Examples
--------
>>> header_unit("Time [ms]"), header_unit("Uout (V)"), header_unit("pos/mm"), header_unit("a/b/c")
(('Time', 'ms'), ('Uout', 'V'), ('pos', 'mm'), None)
>>> suggest_mapping(["Time [ms]", "Setpoint [mm]", "Position [mm]", "Uout [V]"])
'Setpoint [mm]=reference_mm,Position [mm]=actual_mm,Uout [V]=voltage_V'
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Callable, Sequence
from pathlib import Path

from piezotrack.errors import DataError
from piezotrack.io.columns import KNOWN_COLUMNS, SIGNAL_OF_COLUMN, TIME_COLUMN, check_columns, listing
from piezotrack.io.layout import ReadOptions
from piezotrack.io.units import POSITION_UNITS, TIME_UNITS, VOLTAGE_UNITS, kind_of, split_unit_suffix
from piezotrack.trajectory import SIGNAL_UNITS, column_name

_BRACKETS = re.compile(r"(.*?\S)\s*(?:\[\s*([^\[\]]+?)\s*\]|\(\s*([^()]+?)\s*\))")
_CANONICAL = {"µm": "um", "μm": "um", "µs": "us", "μs": "us"}
#: Words lab exports use for each of our columns (lower case, letters and digits only).
_ROLE_WORDS = {
    "time": ("time", "t", "zeit", "timestamp", "times"),
    "desired": ("desired", "des", "demand", "trajectory"),
    "reference": ("reference", "ref", "setpoint", "sp", "target", "command", "cmd", "soll", "sollwert"),
    "actual": (
        "actual",
        "position",
        "pos",
        "y",
        "measured",
        "meas",
        "sensor",
        "ist",
        "istwert",
        "displacement",
        "disp",
        "output",
    ),
    "voltage": ("voltage", "u", "uout", "v", "vout", "volt", "drive", "amplifier", "piezovoltage"),
}


def header_unit(name: str) -> tuple[str, str] | None:
    """``(stem, unit)`` of a name that carries its unit: ``Name [unit]``, ``Name (unit)``,
    or ``Name/unit`` when the part after the one ``/`` is a unit piezotrack knows; else None."""
    if name.startswith("/"):
        return None  # an HDF5 path
    match = _BRACKETS.fullmatch(name.strip())
    if match:
        return match.group(1).strip(), (match.group(2) or match.group(3)).strip()
    stem, sep, unit = name.partition("/")
    unit = unit.strip()
    if sep and stem.strip() and "/" not in unit and _unit_kind(unit) is not None:
        return stem.strip(), unit
    return None


def _unit_kind(unit: str) -> str | None:
    if unit in TIME_UNITS:
        return "time"
    if unit in POSITION_UNITS:
        return "position"
    if unit in VOLTAGE_UNITS:
        return "voltage"
    return None


def _canonical(unit: str) -> str:
    return _CANONICAL.get(unit, unit)


def _column_in(signal: str, unit: str) -> str:
    """Our column for ``signal`` (``"time"`` or a signal) in ``unit``: ``time_ms``, ``actual_um``."""
    unit = _canonical(unit)
    if signal == "time":
        return TIME_COLUMN if unit == "s" else f"time_{unit}"
    return f"{signal}_{unit}"


def _fits(signal: str, unit: str) -> bool:
    kind = "time" if signal == "time" else kind_of(signal)
    return kind is not None and _unit_kind(unit) == kind


def _target(path: Path, source: str, options: ReadOptions) -> tuple[str, str | None]:
    """Our column for the file's ``source`` and the unit its name declares (None: ours).

    A unit in the name (``Time [ms]``) declares the column's unit; a mapping to a name of
    another unit (``Time [ms]`` -> ``time_s``) is refused.
    """
    given = header_unit(source)
    if source in options.mapping:
        target = options.mapping[source]
        split = split_unit_suffix(target) if target not in KNOWN_COLUMNS else None
        column, unit = split if split is not None else (target, None)
        signal = "time" if column == TIME_COLUMN else SIGNAL_OF_COLUMN.get(column)
        if given is not None and signal is not None and _fits(signal, given[1]):
            native = "s" if signal == "time" else SIGNAL_UNITS[signal]
            said = _canonical(given[1])
            if _canonical(unit or native) != said:
                right = _column_in(signal, said)
                raise DataError(
                    f"{path}: column {source!r} says it is in {given[1]} but the mapping reads it "
                    f"as {target} ({unit or native}); map it to {right} ({source}={right}), or "
                    "rename the column if its name is wrong",
                    suggest={"mapping": _mapping_text({**options.mapping, source: right})},
                )
            if unit is None and said != native:
                unit = said
        return column, unit
    split = split_unit_suffix(source) if source not in KNOWN_COLUMNS else None
    if split is not None:
        return split
    if given is not None:
        stem, unit = given
        word = stem.lower()
        signal = "time" if word == "time" else word if word in SIGNAL_UNITS else None
        if signal is not None and _fits(signal, unit):
            column = TIME_COLUMN if signal == "time" else column_name(signal)
            native = "s" if signal == "time" else SIGNAL_UNITS[signal]
            return column, None if _canonical(unit) == native else unit
    return source, None


def _mapping_text(mapping: dict[str, str]) -> str:
    return ",".join(f"{k}={v}" for k, v in mapping.items())


def suggest_mapping(
    found: Sequence[str], options: ReadOptions | None = None, required: Sequence[str] = ()
) -> str | None:
    """A mapping (``"THEIRS=OURS,..."``, as :func:`~piezotrack.io.parse_mapping` reads it)
    for the columns whose names say what they hold (``Position [mm]`` -> ``actual_mm``),
    with the options' own mapping; None when it would add nothing.

    Only columns not read as one of ours already, each of our columns once, and only
    where the name's unit (if any) fits (a position in a length unit, ...).
    """
    options = options or ReadOptions()
    ignored = {k for k in options.ignore if isinstance(k, str)}
    taken: set[str] = set()
    plain: list[str] = []
    for source in found:
        if source in ignored:
            continue
        try:
            column, _ = _target(Path(), source, options)
        except DataError:
            column = options.mapping.get(source, source)
        if column in KNOWN_COLUMNS:
            taken.add(column)
        elif source not in options.mapping:
            plain.append(source)
    extra: dict[str, str] = {}
    for source in plain:
        given = header_unit(source)
        stem, unit = given if given is not None else (source, None)
        word = re.sub(r"[^a-z0-9]", "", stem.lower())
        for signal, words in _ROLE_WORDS.items():
            column = TIME_COLUMN if signal == "time" else column_name(signal)
            if word not in words or column in taken:
                continue
            if unit is not None and not _fits(signal, unit):
                continue
            native = "s" if signal == "time" else SIGNAL_UNITS[signal]
            extra[source] = _column_in(signal, unit or native)
            taken.add(column)
            break
    if not extra:
        return None
    return _mapping_text({**options.mapping, **extra})


def needed_source(source: str, options: ReadOptions, required: Sequence[str] = ()) -> bool:
    """Whether the file's ``source`` is read as one of ours (time, a known, mapped or
    required signal) rather than left out or read only if present."""
    if source in options.ignore:
        return False
    if source in options.mapping:
        return True
    try:
        column, unit = _target(Path(), source, options)
    except DataError:
        return True
    return column in KNOWN_COLUMNS or unit is not None or column in {column_name(r) for r in required}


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
        target, unit = _target(path, source, options)
        if unit is not None:
            declared.append((target, unit))
        wanted = target in wanted_targets or source in options.mapping or unit is not None
        if not wanted and is_text(j):
            columns.append(None)
            ignored.append((source, "ignored (not numeric)"))
            continue
        columns.append(target)
    kept = [c for c in columns if c is not None]
    if not check_all:
        kept = [c for c in kept if c in wanted_targets]
    try:
        check_columns(path, kept, found, required, need_time=options.rate_hz is None)
    except DataError as exc:
        mapping = suggest_mapping(found, options, required)
        if mapping is None or "appears twice" in str(exc) or "unit suffix" in str(exc):
            raise
        raise DataError(
            f"{str(exc).rstrip('.')}. The names suggest mapping={mapping!r}", suggest={"mapping": mapping}
        ) from None
    return Names(tuple(columns), tuple(declared), tuple(ignored))
