"""Writing trajectories in the units and layout a lab's software reads back.

:func:`write_lab_csv` writes a CSV like :func:`~piezotrack.io.files.write_trajectories`,
with each signal in the unit asked for and named with it (``reference_mm``,
``time_ms``), in the delimiter and decimal separator asked for, so that the
file goes back to the rig as the lab exported it and piezotrack reads it
back unchanged (the names say the units).

Examples
--------
>>> import tempfile, pathlib
>>> from piezotrack.trajectory import Trajectory
>>> p = pathlib.Path(tempfile.mkdtemp()) / "ref.csv"
>>> tr = Trajectory(0.001, {"desired": [30.0, 31.5], "reference": [30.25, 31.75]})
>>> write_lab_csv(p, [tr], signals=["desired", "reference"], units={"reference": "mm", "desired": "mm"},
...               time_unit="ms", delimiter=";", decimal=",")
>>> print(p.read_text(), end="")
time_ms;desired_mm;reference_mm
0;0,03;0,03025
1;0,0315;0,03175
"""

from __future__ import annotations

import csv
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from piezotrack.errors import ConfigError, DataError
from piezotrack.io.atomic import atomic_write
from piezotrack.io.units import time_factor, unit_factor
from piezotrack.trajectory import Trajectory

__all__ = ["DELIMITERS", "write_lab_csv"]

#: Delimiters a lab file may use, by the name a command line gives them.
DELIMITERS = {",": ",", ";": ";", "tab": "\t", "\t": "\t"}


def _number(x: float, decimal: str) -> str:
    text = repr(float(x))
    if text.endswith(".0"):
        text = text[:-2]
    return text.replace(".", decimal) if decimal != "." else text


def write_lab_csv(
    path: str | os.PathLike,
    trajectories: Sequence[Trajectory],
    *,
    signals: Sequence[str],
    units: Mapping[str, str] | None = None,
    time_unit: str = "s",
    delimiter: str = ",",
    decimal: str = ".",
) -> None:
    """Write ``trajectories`` to a CSV in the given units, delimiter and decimal separator, atomically.

    Parameters
    ----------
    signals : sequence of str
        The signals to write, in order (positions are µm and voltages V in a
        :class:`Trajectory`; ``units`` converts them).
    units : mapping of signal to unit, optional
        E.g. ``{"reference": "mm"}``; positions m, mm, um, nm, voltages V, mV, kV.
    time_unit : {"s", "ms", "us"}
    delimiter : {",", ";", "tab"}
    decimal : {".", ","}
        A decimal comma needs a delimiter other than ``,``.

    Raises
    ------
    ConfigError
        An unknown unit, delimiter or decimal separator, or a decimal comma with ``,``.
    DataError
        Not a ``.csv`` path, no trajectories, or non-finite values.
    """
    path = Path(path)
    units = dict(units or {})
    if path.suffix.lower() != ".csv":
        raise DataError(
            f"cannot write {path} in a lab's units and layout: that takes a .csv file, "
            f"not {path.suffix or '(no suffix)'!r}"
        )
    if delimiter not in DELIMITERS:
        raise ConfigError(f"delimiter {delimiter!r} is not one of ',', ';', tab")
    sep = DELIMITERS[delimiter]
    if decimal not in (".", ","):
        raise ConfigError(f"decimal separator {decimal!r} must be '.' or ','")
    if decimal == "," and sep == ",":
        raise ConfigError("a decimal comma needs another delimiter than ','; give ';' or tab")
    unknown = sorted(set(units) - set(signals))
    if unknown:
        raise ConfigError(
            f"units given for {', '.join(unknown)}, which this file does not hold (it holds {', '.join(signals)})"
        )
    factors = {s: unit_factor(s, units[s]) if s in units else 1.0 for s in signals}
    t_factor = time_factor(time_unit)
    trajs = list(trajectories)
    if not trajs:
        raise DataError(f"cannot write {path}: no trajectories given")
    from piezotrack.trajectory import SIGNAL_UNITS

    header = (
        ([] if len(trajs) == 1 else ["trajectory"])
        + [f"time_{time_unit}"]
        + [f"{s}_{units.get(s, SIGNAL_UNITS.get(s, '')) or ''}".rstrip("_") for s in signals]
    )
    with atomic_write(path, "w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle, delimiter=sep, lineterminator="\n")
        writer.writerow(header)
        for k, tr in enumerate(trajs):
            columns = [tr.time / t_factor] + [np.asarray(tr[s], float) / factors[s] for s in signals]
            for s, col in zip(signals, columns[1:], strict=True):
                if not np.isfinite(col).all():
                    raise DataError(f"cannot write {path}: trajectory {k + 1}, signal {s} holds NaN or inf")
            ident = [tr.name or str(k)] if len(trajs) > 1 else []
            for row in zip(*columns, strict=True):
                writer.writerow(ident + [_number(round(row[0], 9), decimal)] + [_number(v, decimal) for v in row[1:]])
