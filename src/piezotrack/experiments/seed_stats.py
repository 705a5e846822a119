"""Learned methods' figures over several seeds, kept tidy: one row per test, method, metric and seed.

An experiment that trains its learned methods from seeds ``seed, seed + 1,
..., seed + N - 1`` (``--seeds N``) collects every figure of every run as a
:class:`SeedRow` in one frozen :class:`SeedTable`; the reports only format
it, each cell as ``mean (min–max)`` (:meth:`Spread.cell`).

Examples
--------
>>> t = SeedTable((0, 1), (SeedRow("sine 5 rad/s", "Closed-LSTM", "erms_um", 0, 0.05),
...                        SeedRow("sine 5 rad/s", "Closed-LSTM", "erms_um", 1, 0.07)))
>>> t.spread("sine 5 rad/s", "Closed-LSTM", "erms_um").cell()
'0.0600 (0.0500–0.0700)'
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Mapping

from piezotrack.analysis.metrics import TrackingErrors
from piezotrack.errors import ConfigError

__all__ = [
    "METRICS",
    "MODELLING_METRICS",
    "SeedRow",
    "SeedTable",
    "Spread",
    "error_rows",
    "learned_seeds",
    "modelling_rows",
    "sine_key",
    "sine_rows",
]

#: The figures kept per run: TrackingErrors' fields, and ``true_erms_um`` of the true position.
METRICS: tuple[str, ...] = ("emax_um", "erms_um", "eaver_ratio_of_means_percent", "eaver_percent", "true_erms_um")


def learned_seeds(seed: int, count: int) -> tuple[int, ...]:
    """The seeds ``seed .. seed + count - 1`` of the learned methods; :class:`ConfigError` if ``count < 1``."""
    if int(count) != count or count < 1:
        raise ConfigError(f"--seeds must be a whole number >= 1 (models trained per learned method), got {count!r}")
    return tuple(int(seed) + k for k in range(int(count)))


def sine_key(omega: float) -> str:
    """The test name of the sine at ``omega`` rad/s in a :class:`SeedTable`."""
    return f"sine {omega:g} rad/s"


@dataclasses.dataclass(frozen=True)
class SeedRow:
    """One figure of one run: ``value`` of ``metric`` for ``method`` on ``test``, trained from ``seed``."""

    test: str
    method: str
    metric: str
    seed: int
    value: float


@dataclasses.dataclass(frozen=True)
class Spread:
    """One figure over the seeds: the values in seed order, their mean, min and max."""

    seeds: tuple[int, ...]
    values: tuple[float, ...]

    @property
    def mean(self) -> float:
        return math.fsum(self.values) / len(self.values)

    @property
    def min(self) -> float:
        return min(self.values)

    @property
    def max(self) -> float:
        return max(self.values)

    def cell(self, digits: int = 4) -> str:
        """``mean (min–max)``; a single seed's value alone."""
        if any(math.isnan(v) for v in self.values):
            return "—"
        if len(self.values) == 1:
            return f"{self.values[0]:.{digits}f}"
        return f"{self.mean:.{digits}f} ({self.min:.{digits}f}–{self.max:.{digits}f})"


@dataclasses.dataclass(frozen=True)
class SeedTable:
    """Every learned method's figures per seed (tidy: one :class:`SeedRow` per figure and seed).

    Attributes
    ----------
    seeds : tuple of int
        The seeds the learned methods were trained from, in order.
    rows : tuple of SeedRow
    """

    seeds: tuple[int, ...]
    rows: tuple[SeedRow, ...]

    def methods(self) -> tuple[str, ...]:
        """The methods with rows, in first-seen order."""
        return tuple(dict.fromkeys(r.method for r in self.rows))

    def has(self, test: str, method: str) -> bool:
        """True where ``method`` has rows on ``test``."""
        return any(r.test == test and r.method == method for r in self.rows)

    def spread(self, test: str, method: str, metric: str) -> Spread:
        """``metric`` of ``method`` on ``test`` over the seeds; :class:`ConfigError` naming what is missing."""
        found = {r.seed: r.value for r in self.rows if (r.test, r.method, r.metric) == (test, method, metric)}
        if set(found) != set(self.seeds):
            raise ConfigError(
                f"the seed table has {metric} of {method} on {test!r} for seeds {sorted(found)}, "
                f"not for every seed {list(self.seeds)}"
            )
        return Spread(self.seeds, tuple(float(found[s]) for s in self.seeds))

    def value(self, test: str, method: str, metric: str, seed: int) -> float:
        """One seed's figure."""
        return self.spread(test, method, metric).values[self.seeds.index(seed)]

    def records(self) -> list[dict[str, object]]:
        """The rows as JSON-ready dicts (for ``config.json``)."""
        return [dataclasses.asdict(r) for r in self.rows]


def error_rows(
    seed: int, test: str, method: str, errors: TrackingErrors, true: TrackingErrors | None = None
) -> list[SeedRow]:
    """The :data:`METRICS` rows of one run."""
    values = {m: float(getattr(errors, m)) for m in METRICS[:-1]}
    values["true_erms_um"] = float(true.erms_um) if true is not None else math.nan
    return [SeedRow(test, method, m, int(seed), v) for m, v in values.items()]


def sine_rows(seed: int, sines: Mapping[float, object], methods: Iterable[str]) -> list[SeedRow]:
    """The rows of ``methods`` in Table 3's sine tests (``SineTest`` by frequency) of one seed."""
    out: list[SeedRow] = []
    names = list(methods)
    for w, test in sines.items():
        for m in names:
            out += error_rows(seed, sine_key(w), m, test.errors[m], test.true_errors[m])  # type: ignore[attr-defined]
    return out


#: The modelling-error figures kept per model and seed (``ModellingErrors``' fields).
MODELLING_METRICS: tuple[str, ...] = ("epsmax_um", "epsrms_um", "epsaver_percent")


def modelling_rows(seed: int, test: str, errors: Mapping[str, object]) -> list[SeedRow]:
    """The :data:`MODELLING_METRICS` rows of each model of a modelling comparison (``errors`` by model)."""
    return [
        SeedRow(test, name, m, int(seed), float(getattr(e, m))) for name, e in errors.items() for m in MODELLING_METRICS
    ]
