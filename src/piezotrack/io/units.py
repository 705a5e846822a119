"""Units of the columns in a data file, their conversion to µm, V and s, and plausibility.

piezotrack works in µm (positions), V (voltages) and s (time). A file in other
units is read with the unit declared, either explicitly
(``ReadOptions(units={"actual": "mm"})``, ``--units actual=mm``) or by the
column's name suffix (``actual_mm``, ``voltage_mV``, ``time_ms``), and is
converted on reading. A position or voltage whose magnitude no real piezo
stage produces is refused with the unit that would make it plausible, rather
than silently read in the wrong unit.

Examples
--------
>>> unit_factor("actual", "mm")
1000.0
>>> unit_factor("voltage", "mV")
0.001
>>> split_unit_suffix("actual_mm")
('actual_um', 'mm')
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from piezotrack.errors import ConfigError, DataError
from piezotrack.trajectory import SIGNAL_UNITS, column_name, unit_shown

#: Position units, in µm per unit.
POSITION_UNITS: Mapping[str, float] = {"m": 1e6, "mm": 1e3, "um": 1.0, "µm": 1.0, "μm": 1.0, "nm": 1e-3}
#: Voltage units, in V per unit.
VOLTAGE_UNITS: Mapping[str, float] = {"V": 1.0, "mV": 1e-3, "kV": 1e3}
#: Time units, in s per unit.
TIME_UNITS: Mapping[str, float] = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6, "μs": 1e-6}

# Plausibility limits, applied after conversion. They are deliberately wide: they only
# catch a unit that is wrong by a factor of 1000 or more, never a real recording.
#: Below 1 nm a whole record is beneath the noise of any piezo stage's sensor; a record
#: in metres read as µm (20 µm = 2e-5 m) lands here.
POSITION_MIN_UM = 1e-3
#: 100 mm is fifty times the longest piezo stroke (about 2 mm); a record in nm read
#: as mm, or in µm read as mm, lands above it.
POSITION_MAX_UM = 1e5
#: Piezo amplifiers give at most about 1 kV; a record in mV read as V (120 V =
#: 120000 mV) lands above 10 kV.
VOLTAGE_MAX_V = 1e4


def kind_of(signal: str) -> str | None:
    """``"position"``, ``"voltage"`` or None (a signal piezotrack knows no unit of)."""
    unit = SIGNAL_UNITS.get(signal)
    if unit == "um":
        return "position"
    if unit == "V":
        return "voltage"
    return None


def _table(kind: str) -> Mapping[str, float]:
    return POSITION_UNITS if kind == "position" else VOLTAGE_UNITS


def unit_factor(signal: str, unit: str) -> float:
    """Factor that converts ``signal`` from ``unit`` to µm (positions) or V (voltages).

    Raises
    ------
    ConfigError
        If the signal has no unit piezotrack converts, or the unit is unknown.
    """
    kind = kind_of(signal)
    if kind is None:
        raise ConfigError(
            f"unit {unit!r} given for {signal!r}: piezotrack converts the units of the "
            f"position signals (desired, reference, actual, true) and of the voltages "
            f"(voltage, feedforward) only"
        )
    table = _table(kind)
    if unit not in table:
        raise ConfigError(f"unknown unit {unit!r} for {signal} (a {kind}); use one of {', '.join(table)}")
    return float(table[unit])


def time_factor(unit: str) -> float:
    """Seconds per ``unit`` (``"s"``, ``"ms"``, ``"us"``)."""
    if unit not in TIME_UNITS:
        raise ConfigError(f"unknown time unit {unit!r}; use one of s, ms, us")
    return TIME_UNITS[unit]


def split_unit_suffix(name: str) -> tuple[str, str] | None:
    """``("actual_um", "mm")`` for ``"actual_mm"``, ``("time_s", "ms")`` for ``"time_ms"``.

    Only a known signal (or ``time``) followed by ``_`` and a unit that is not
    piezotrack's own counts; anything else is None.
    """
    stem, sep, unit = name.rpartition("_")
    if not sep:
        return None
    if stem == "time" and unit in TIME_UNITS and unit != "s":
        return "time_s", unit
    kind = kind_of(stem)
    if kind is None or unit == SIGNAL_UNITS[stem]:
        return None
    if unit in _table(kind) and _table(kind)[unit] != 1.0:
        return column_name(stem), unit
    return None


def check_plausible(path: Path, column: str, source: str, signal: str, unit: str, values: np.ndarray, where) -> None:
    """Refuse a converted signal whose magnitude no piezo stage produces.

    Parameters
    ----------
    path : Path
        The file, for the message.
    column, source : str
        Our column name and the file's name of it.
    signal, unit : str
        The signal and the unit the file's values were read in.
    values : ndarray
        The converted values (µm or V); non-finite values are left to other checks.
    where : callable
        0-based data row -> "data row k (line l)".
    """
    kind = kind_of(signal)
    if kind is None or values.size == 0:
        return
    mags = np.abs(values)
    finite = np.isfinite(mags)
    if not finite.any():
        return
    mags = np.where(finite, mags, 0.0)
    row = int(np.argmax(mags))
    peak = float(mags[row])
    if peak == 0.0:
        return  # a constant zero is a plausible record (a stage at rest)
    if kind == "position":
        bad = peak < POSITION_MIN_UM or peak > POSITION_MAX_UM
        target, limits = 10.0, f"{POSITION_MIN_UM:g} µm to {POSITION_MAX_UM:g} µm"
    else:
        bad = peak > VOLTAGE_MAX_V
        target, limits = 10.0, f"up to {VOLTAGE_MAX_V:g} V"
    if not bad:
        return
    table = _table(kind)
    factor = table[unit]
    raw = peak / factor  # in the unit the file was read in
    # The unit that brings the peak closest (in decades) to a typical value, 10 um or 10 V.
    best = min((u for u in table if u not in ("µm", "μm")), key=lambda u: abs(math.log10(raw * table[u] / target)))
    lo = float(np.nanmin(values)) / factor
    hi = float(np.nanmax(values)) / factor
    name = column if source == column else f"{source} (read as {column})"
    raise DataError(
        f"{path}: column {name}: values range from {lo:.6g} to {hi:.6g} {unit_shown(unit)} (largest "
        f"|value| at {where(row)}), which is not a plausible {kind} for a piezo stage "
        f"({limits}); it looks like {best}: declare the unit, "
        f"units={{{signal!r}: {best!r}}}, if the file is in {best}",
        suggest={"units": f"{signal}={best}"},
    )
