"""How to read a data file that is not in piezotrack's own layout: :class:`ReadOptions`.

One set of options, shared by every command that reads data files (the CLI's
``--map``, ``--columns``, ``--ignore``, ``--delimiter``, ``--decimal``,
``--time-unit``, ``--rate``, ``--units``, ``--resample`` and ``--axis`` build one), and accepted by
:func:`piezotrack.io.read_trajectories` as ``options=``.

Examples
--------
>>> opts = ReadOptions(columns="index,time_s,reference_um,actual_um", ignore="index",
...                    time_unit="ms", units={"actual": "mm", "reference": "mm"})
>>> opts.columns, opts.ignore, opts.units["actual"]
(('index', 'time_s', 'reference_um', 'actual_um'), ('index',), 'mm')
>>> ReadOptions(units="actual=mm,voltage=mV", ignore="1,temp").ignore
(1, 'temp')
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from types import MappingProxyType

from piezotrack.errors import ConfigError
from piezotrack.io.columns import SIGNAL_OF_COLUMN, check_mapping, is_real, parse_mapping, split_pairs, str_items
from piezotrack.io.units import TIME_UNITS, time_factor, unit_factor

__all__ = ["DELIMITERS", "MAX_GAP_STEPS", "ReadOptions", "parse_units"]

#: With ``resample_hz``, a time step longer than this many median steps is a gap in the
#: recording, refused rather than interpolated over.
MAX_GAP_STEPS = 5.0

#: Accepted delimiter spellings and the delimiter each means (" " = runs of whitespace).
DELIMITERS: Mapping[str, str] = MappingProxyType(
    {
        ",": ",",
        "comma": ",",
        ";": ";",
        "semicolon": ";",
        "\t": "\t",
        "\\t": "\t",
        "tab": "\t",
        " ": " ",
        "space": " ",
        "whitespace": " ",
    }
)


def parse_units(text: str) -> dict[str, str]:
    """Parse ``"actual=mm,voltage=mV"`` into ``{"actual": "mm", "voltage": "mV"}``.

    Signals may be given by name (``actual``) or by column (``actual_um``).

    >>> parse_units("actual_um=mm, voltage=mV")
    {'actual': 'mm', 'voltage': 'mV'}
    """
    units: dict[str, str] = {}
    for signal, unit in split_pairs(text, "units", "SIGNAL=UNIT", "actual=mm,reference=mm,voltage=mV"):
        signal = SIGNAL_OF_COLUMN.get(signal, signal)
        if signal in units:
            raise ConfigError(f"units {text!r} gives {signal} twice; give it once")
        units[signal] = unit
    return units


def _names(value: str | Sequence[str] | None, what: str) -> tuple[str, ...] | None:
    if value is None:
        return None
    items = value.split(",") if isinstance(value, str) else list(value)
    names = tuple(str(item).strip() for item in items)
    if not names or not all(names):
        raise ConfigError(
            f"{what} must name every column in order, separated by commas, e.g. "
            f"'index,time_s,reference_um,actual_um'; got {value!r}"
        )
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise ConfigError(f"{what} names {', '.join(sorted(dup))} more than once; got {value!r}")
    return names


def _ignore(value: str | Sequence[str | int] | None) -> tuple[str | int, ...]:
    if value is None:
        return ()
    items = value.split(",") if isinstance(value, str) else list(value)
    out: list[str | int] = []
    for item in items:
        if isinstance(item, int) and not isinstance(item, bool):
            number: int | None = item
        elif isinstance(item, str) and item.strip().isdigit():
            number = int(item.strip())
        elif isinstance(item, str) and item.strip():
            out.append(item.strip())
            continue
        else:
            raise ConfigError(
                f"ignore takes column names or 1-based column numbers, e.g. 'index' or "
                f"'1,temp'; got {item!r} in {value!r}"
            )
        if number < 1:
            raise ConfigError(f"ignore: column numbers count from 1, got {number} in {value!r}")
        out.append(number)
    return tuple(out)


@dataclasses.dataclass(frozen=True)
class ReadOptions:
    """How to read a data file: column names, delimiter, units, sample rate.

    Every field has a default that reads piezotrack's own layout, so
    ``ReadOptions()`` changes nothing.

    Parameters
    ----------
    mapping : mapping of str to str, optional
        From the file's names to ours, e.g. ``{"t": "time_s", "y": "actual_um"}``; in an
        HDF5 file the names may be dataset paths (``{"/run1/t": "time_s"}``). A string
        ``"t=time_s,y=actual_um"`` is parsed.
    columns : str or sequence of str, optional
        Names of the columns of a delimited text file without a header row, in order
        (``"index,time_s,reference_um,actual_um"``). If the first row is all numbers it
        is data; otherwise it is a header row and these names replace its names.
    ignore : str or sequence of str or int
        Columns to leave out, by name or (delimited text) by 1-based number.
    delimiter : str, optional
        ``","``, ``";"``, ``"tab"`` or ``"whitespace"``; detected from the first rows
        when None.
    decimal : str, optional
        ``"."`` or ``","``; when None a decimal comma is detected where the delimiter
        is not a comma and fields look like ``1,5``.
    time_unit : str, optional
        Unit of the time column: ``"s"``, ``"ms"`` or ``"us"``; None means seconds,
        unless the column's name says otherwise (``time_ms``).
    rate_hz : float, optional
        Sample rate, Hz. For a file without a time column it gives the time axis
        (from 0 s); with a time column the two must agree.
    units : mapping of str to str
        Unit per signal, e.g. ``{"actual": "mm", "voltage": "mV"}``; positions in
        ``m``, ``mm``, ``µm`` (``µm``), ``nm``, voltages in ``V``, ``mV``, ``kV``.
        Values are converted to µm and V on reading.
    resample_hz : float, optional
        Resample each trajectory onto a uniform grid at this rate, Hz, by linear
        interpolation, from its first time to its last; for logs whose time steps
        vary. Never done unless asked; a warning says from which steps to which. A
        gap of more than :data:`MAX_GAP_STEPS` median steps is refused even so
        (interpolating over it would invent data).
    axis : int, optional
        For ``.mat``, ``.npz`` and HDF5 files whose signals are arrays of several
        axes (shape (n, k) or (k, n)): the axis to read, counted from 0. A model
        serves one axis.

    Raises
    ------
    ConfigError
        On any impossible value, naming the field and what would be right.
    """

    mapping: Mapping[str, str] = dataclasses.field(default_factory=dict)
    columns: tuple[str, ...] | None = None
    ignore: tuple[str | int, ...] = ()
    delimiter: str | None = None
    decimal: str | None = None
    time_unit: str | None = None
    rate_hz: float | None = None
    units: Mapping[str, str] = dataclasses.field(default_factory=dict)
    resample_hz: float | None = None
    axis: int | None = None

    def __post_init__(self) -> None:
        mapping = self.mapping
        if isinstance(mapping, str):
            mapping = parse_mapping(mapping)
        mapping = check_mapping(mapping)
        set_ = object.__setattr__
        set_(self, "mapping", MappingProxyType(dict(mapping)))
        set_(self, "columns", _names(self.columns, "columns"))
        set_(self, "ignore", _ignore(self.ignore))
        if self.delimiter is not None:
            key = self.delimiter if self.delimiter in DELIMITERS else self.delimiter.lower()
            if key not in DELIMITERS:
                raise ConfigError(
                    f"delimiter {self.delimiter!r} is not accepted; use ',', ';', 'tab' or "
                    "'whitespace' (or leave it out to detect it)"
                )
            set_(self, "delimiter", DELIMITERS[key])
        if self.decimal not in (None, ".", ","):
            raise ConfigError(f"decimal must be '.' or ',', got {self.decimal!r}")
        if self.decimal == "," and self.delimiter == ",":
            raise ConfigError(
                "decimal ',' needs another delimiter than ','; a comma cannot separate both "
                "fields and decimals (use delimiter=';' or delimiter='tab')",
                suggest={"delimiter": "';'"},
            )
        if self.time_unit is not None:
            if self.time_unit not in TIME_UNITS:
                raise ConfigError(f"time unit {self.time_unit!r} is not accepted; use s, ms or us")
            time_factor(self.time_unit)
        if self.rate_hz is not None and not (is_real(self.rate_hz) and self.rate_hz > 0):
            raise ConfigError(f"rate_hz must be a positive sample rate in Hz, got {self.rate_hz!r}")
        if self.resample_hz is not None:
            if not (is_real(self.resample_hz) and self.resample_hz > 0):
                raise ConfigError(f"resample_hz must be a positive sample rate in Hz, got {self.resample_hz!r}")
            if self.rate_hz is not None:
                raise ConfigError(
                    f"rate_hz ({self.rate_hz:g}) and resample_hz ({self.resample_hz:g}) are both "
                    "given; rate_hz gives the time axis of a file without a time column, "
                    "resample_hz resamples a time column: give one"
                )
        if self.axis is not None and (isinstance(self.axis, bool) or not isinstance(self.axis, int) or self.axis < 0):
            raise ConfigError(f"axis must be a whole number >= 0 (counted from 0), got {self.axis!r}")
        units = self.units
        if isinstance(units, str):
            units = parse_units(units)
        if not isinstance(units, Mapping):
            raise ConfigError(f"units must map signals to units, e.g. {{'actual': 'mm'}}, got {units!r}")
        clean: dict[str, str] = {}
        for signal, unit in str_items(units, "units"):
            if signal in ("time", "time_s"):
                raise ConfigError(
                    f"units {signal}={unit}: give the unit of time with time_unit={unit!r}, not in units",
                    suggest={"time_unit": unit},
                )
            signal = SIGNAL_OF_COLUMN.get(signal, signal)
            unit_factor(signal, unit)  # raises on an unknown signal or unit
            if signal in clean:
                raise ConfigError(f"units gives {signal} twice; give it once")
            clean[signal] = unit
        set_(self, "units", MappingProxyType(clean))

    def with_mapping(self, mapping: Mapping[str, str] | None) -> ReadOptions:
        """These options with ``mapping`` (from a ``mapping=`` keyword) added.

        Raises
        ------
        ConfigError
            If both give a mapping.
        """
        if not mapping:
            return self
        if self.mapping:
            raise ConfigError("a column mapping is given twice (mapping= and options.mapping); give one")
        return dataclasses.replace(self, mapping=dict(mapping))
