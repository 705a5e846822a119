"""The :class:`Trajectory`: uniformly sampled signals with their sample time.

Signals are stored by short name (``desired``, ``reference``, ``actual``,
``true``, ``voltage``); positions are in µm and voltages in V. The CSV
column of a signal is its name plus the unit suffix (``desired_um``,
``voltage_V``), see :data:`SIGNAL_UNITS`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from types import MappingProxyType

import numpy as np

from piezotrack.errors import DataError

#: Known signals and their units. Unknown signal names are allowed (unit ``""``).
SIGNAL_UNITS: Mapping[str, str] = MappingProxyType(
    {"desired": "um", "reference": "um", "actual": "um", "true": "um", "voltage": "V", "feedforward": "V"}
)


def unit_shown(unit: str) -> str:
    """A unit as printed for people: ``unit_shown("um") == "µm"``; others as they are."""
    return "µm" if unit == "um" else unit


def column_name(signal: str) -> str:
    """CSV column of a signal: ``column_name("actual") == "actual_um"``."""
    unit = SIGNAL_UNITS.get(signal, "")
    return f"{signal}_{unit}" if unit else signal


@dataclasses.dataclass(frozen=True)
class Trajectory:
    """Signals sampled every ``dt`` seconds from ``t0``.

    Parameters
    ----------
    dt : float
        Sample time, s.
    signals : mapping of str to ndarray of shape (n,)
        The signals, all of the same length; positions µm, voltages V.
    t0 : float
        Time of the first sample, s.
    name : str
        An identifier (a trajectory id in a file, a test name).

    Examples
    --------
    >>> tr = Trajectory(1e-4, {"desired": np.zeros(10)})
    >>> tr.n, tr.rate_hz
    (10, 10000.0)
    >>> tr[2:5].time
    array([0.0002, 0.0003, 0.0004])
    """

    dt: float
    signals: Mapping[str, np.ndarray]
    t0: float = 0.0
    name: str = ""

    def __post_init__(self) -> None:
        if not (np.isfinite(self.dt) and self.dt > 0):
            raise DataError(f"sample time dt must be a positive number of seconds, got {self.dt!r}")
        clean = {}
        lengths = set()
        for key, value in self.signals.items():
            arr = np.asarray(value, dtype=float)
            if arr.ndim != 1:
                raise DataError(f"signal {key!r} must be one-dimensional, got shape {arr.shape}")
            arr = arr.copy()
            arr.setflags(write=False)
            clean[key] = arr
            lengths.add(arr.shape[0])
        if len(lengths) > 1:
            found = {k: v.shape[0] for k, v in clean.items()}
            raise DataError(f"signals must all have the same length, got {found}")
        object.__setattr__(self, "signals", MappingProxyType(clean))

    @property
    def n(self) -> int:
        """Number of samples."""
        for value in self.signals.values():
            return int(value.shape[0])
        return 0

    @property
    def rate_hz(self) -> float:
        """Sample rate, Hz."""
        return 1.0 / self.dt

    @property
    def duration(self) -> float:
        """``n * dt``, s."""
        return self.n * self.dt

    @property
    def time(self) -> np.ndarray:
        """Sample times, s, shape (n,)."""
        return self.t0 + self.dt * np.arange(self.n)

    def __getitem__(self, key: str | slice) -> np.ndarray | Trajectory:
        """``tr["actual"]`` gives a signal; ``tr[a:b]`` a shorter trajectory."""
        if isinstance(key, slice):
            start, _, step = key.indices(self.n)
            return Trajectory(
                self.dt * step,
                {k: v[key] for k, v in self.signals.items()},
                t0=self.t0 + start * self.dt,
                name=self.name,
            )
        try:
            return self.signals[key]
        except KeyError:
            have = ", ".join(self.signals) or "none"
            raise DataError(f"trajectory {self.name or '(unnamed)'} has no signal {key!r}; it has: {have}") from None

    def __contains__(self, key: object) -> bool:
        return key in self.signals

    def with_signals(self, **signals: np.ndarray) -> Trajectory:
        """A copy with signals added or replaced."""
        merged = dict(self.signals)
        merged.update(signals)
        return dataclasses.replace(self, signals=merged)

    def without(self, *names: str) -> Trajectory:
        """A copy without the named signals."""
        return dataclasses.replace(self, signals={k: v for k, v in self.signals.items() if k not in names})

    def skip(self, seconds: float) -> Trajectory:
        """Drop the first ``seconds`` (a settling interval)."""
        return self[int(round(seconds / self.dt)) :]
