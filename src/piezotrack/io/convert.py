"""Units and time axis of a :class:`~piezotrack.io.columns.Table`, from its :class:`ReadOptions`.

After a format reader has named the columns, :func:`convert` scales time to
seconds (``time_unit``, or a ``time_ms`` name), builds the time axis from
``rate_hz`` when the file has none, converts positions to µm and voltages to V
(``units``, or names such as ``actual_mm``), and refuses values whose size no
piezo stage produces (:func:`piezotrack.io.units.check_plausible`).
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from piezotrack.errors import DataError
from piezotrack.io.columns import SIGNAL_OF_COLUMN, TIME_COLUMN, Table
from piezotrack.io.layout import ReadOptions
from piezotrack.io.units import check_plausible, kind_of, time_factor, unit_factor
from piezotrack.trajectory import SIGNAL_UNITS, column_name, unit_shown

logger = logging.getLogger(__name__)


def convert(path: Path, table: Table, options: ReadOptions) -> Table:
    """Scale ``table`` in place to s, µm and V, and check plausibility; returns it."""
    columns = table.columns
    if TIME_COLUMN in columns:
        declared = table.declared.get(TIME_COLUMN)
        explicit = options.time_unit
        source = table.sources.get(TIME_COLUMN, TIME_COLUMN)
        if explicit and declared and explicit != declared:
            raise DataError(
                f"{path}: column {source} says its time is in {declared} but the time unit "
                f"given is {explicit} (time_unit); drop one or make them agree"
            )
        unit = explicit or declared or "s"
        table.time_unit = unit
        time = columns[TIME_COLUMN]
        if time.size and np.isfinite(time[0]) and time[0] != 0:
            # relative to the first time, exactly (absolute stamps such as 1.7e9 s lie within a
            # factor 2 of each other), before scaling, so the steps keep their digits
            table.time_offset += float(time[0])
            columns[TIME_COLUMN] = time - time[0]
        if unit != "s":
            columns[TIME_COLUMN] = columns[TIME_COLUMN] * time_factor(unit)
            table.time_offset *= time_factor(unit)
            table.notes.append(f"time: column {source} in {unit}, converted to s")

    else:
        rate = options.rate_hz
        if rate is None:  # resolve_names refuses this earlier; kept as a guard
            raise DataError(
                f"{path}: no {TIME_COLUMN} column and no sample rate; give the rate in Hz (rate_hz=...)",
                suggest={"rate_hz": "HZ"},
            )
        if options.time_unit is not None:
            raise DataError(
                f"{path}: a time unit (time_unit={options.time_unit!r}) is given but the "
                "file has no time column; give the sample rate (rate_hz) alone"
            )
        n = next(iter(columns.values())).shape[0] if columns else 0
        if table.ids is None:
            index = np.arange(n, dtype=np.float64)
        else:
            codes = table.ids[0]
            starts = np.flatnonzero(np.r_[True, codes[1:] != codes[:-1]])
            lengths = np.diff(np.r_[starts, n])
            index = np.arange(n) - np.repeat(starts, lengths)
            index = index.astype(np.float64)
        columns[TIME_COLUMN] = index / float(rate)
        table.notes.append(f"time: no time column; {rate:g} Hz from the sample rate given (rate_hz), from 0 s")
    for col in list(columns):
        if col == TIME_COLUMN:
            continue
        signal = SIGNAL_OF_COLUMN.get(col, col)
        native = SIGNAL_UNITS.get(signal)
        explicit = options.units.get(signal)
        declared = table.declared.get(col)
        source = table.sources.get(col, col)
        if explicit and declared and explicit != declared:
            raise DataError(
                f"{path}: column {source} says {signal} is in {declared} but the units "
                f"give {signal}={explicit} (units); drop one or make them agree"
            )
        unit = explicit or declared or native
        if unit is None:
            continue  # a signal piezotrack knows no unit of: read as it is
        factor = unit_factor(signal, unit)
        if factor != 1.0:
            columns[col] = columns[col] * factor
            table.notes.append(f"{signal}: column {source} in {unit}, converted to {unit_shown(native)} (x{factor:g})")
        check_plausible(path, col, source, signal, unit, columns[col], table.where)
        _warn_stroke(path, table, col, source, signal, unit, columns[col])
    for signal in options.units:
        if column_name(signal) not in columns:
            note = f"units: {signal}={options.units[signal]} given, but the file has no {signal}"
            logger.info("%s: %s", path, note)
            table.notes.append(note)
    return table


#: A position signal whose span (max - min) is below this, µm, but not zero, is warned:
#: a few nm of stroke is more likely a record in mm read as µm.
PLAUSIBLE_SPAN_MIN_UM = 0.02
#: ... and above this, µm (100 mm): a record in nm read as µm?
PLAUSIBLE_SPAN_MAX_UM = 1e5


def _warn_stroke(path: Path, table: Table, col: str, source: str, signal: str, unit: str, values: np.ndarray) -> None:
    """A warning when a position's stroke is implausibly small or large (see the limits)."""
    if kind_of(signal) != "position" or values.size == 0:
        return
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return
    span = float(finite.max() - finite.min())
    if span == 0.0 or PLAUSIBLE_SPAN_MIN_UM <= span <= PLAUSIBLE_SPAN_MAX_UM:
        return
    name = col if source == col else f"{source} (read as {col})"
    factor = unit_factor(signal, unit)
    ladder = ["m", "mm", "um", "nm"]
    here = ladder.index("um" if unit in ("µm", "μm") else unit) if unit in (*ladder, "µm", "μm") else 2
    step = -1 if span < PLAUSIBLE_SPAN_MIN_UM else 1
    better = ladder[here + step] if 0 <= here + step < len(ladder) else None
    what = "a stroke of a few nm" if step < 0 else "more than 100 mm of stroke"
    if better is None:
        hint, suggest = "check the file's unit", {}
    else:
        scaled = span / factor * unit_factor(signal, better)
        hint = (
            f"if the file is in {better}, declare it with units={{{signal!r}: {better!r}}} "
            f"(then a span of {scaled:.6g} µm)"
        )
        suggest = {"units": f"{signal}={better}"}
    text = (
        f"column {name}: the {signal} position spans {span:.6g} µm ({what}, outside "
        f"{PLAUSIBLE_SPAN_MIN_UM:g} to {PLAUSIBLE_SPAN_MAX_UM:g} µm), read in {unit}; {hint}"
    )
    logger.warning("%s: %s", path, text)
    table.warnings.append((text, suggest))
