"""Repeatability: one reference played N times, and the spread of the responses (the paper's Eqs. 13-14)."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np

from piezotrack.analysis.metrics import Repeatability, repeatability
from piezotrack.characterize._common import axes_for, frozen, jsonable, palette, recorded, require_plant, reset_if
from piezotrack.errors import ConfigError, DataError
from piezotrack.plant import as_reference_array
from piezotrack.trajectory import Trajectory

__all__ = ["RepeatabilityTest", "repeatability_test"]


@dataclasses.dataclass(frozen=True, eq=False)
class RepeatabilityTest:
    """Repeated runs of one reference.

    Attributes
    ----------
    time_s, reference_um : ndarray of shape (n,)
    actual_um : ndarray of shape (n_repeats, n)
        The measured output of each run.
    stats : Repeatability
        The variance (Eq. 14) and repetition error (Eq. 13) over time and their summaries.
    """

    time_s: np.ndarray
    reference_um: np.ndarray
    actual_um: np.ndarray
    stats: Repeatability

    @property
    def p99_repetition_error_um(self) -> float:
        """99th percentile over time of the repetition error, µm."""
        return float(np.percentile(self.stats.repetition_error_um, 99))

    def to_dict(self) -> dict[str, Any]:
        """The summary figures, JSON-ready."""
        return jsonable({**self.stats.as_dict(), "p99_repetition_error_um": self.p99_repetition_error_um})

    def summary(self) -> str:
        s = self.stats
        return (
            f"{s.n_repeats} runs: mean variance {s.mean_variance_um2:.3g} µm^2, repetition error max "
            f"{s.max_repetition_error_um:.3g} / 99th pct {self.p99_repetition_error_um:.3g} / mean "
            f"{s.mean_repetition_error_um:.3g} µm"
        )

    def plot(self, ax: Any = None, *, colors: Sequence[str] | None = None) -> Any:
        """Three panels: the reference and the first run, the variance, the repetition error; returns the axes."""
        top, mid, bottom = axes_for(ax, 3, height_in=6.6, sharex=True)
        c = palette(colors)
        s = self.stats
        top.plot(self.time_s, self.reference_um, color=c[6], lw=0.8, label="reference")
        top.plot(self.time_s, self.actual_um[0], color=c[0], lw=0.5, label="run 1 (measured)")
        top.set_ylabel("position (µm)")
        top.set_title(f"One reference, {s.n_repeats} runs")
        top.legend(loc="best", fontsize=8)
        mid.plot(self.time_s, s.variance_um2, color=c[0], lw=0.4)
        mid.axhline(s.mean_variance_um2, color=c[1], lw=1.0, label=f"mean {s.mean_variance_um2:.2e} µm²")
        mid.set_ylabel("variance (µm²)")
        mid.legend(loc="best", fontsize=8)
        bottom.plot(self.time_s, s.repetition_error_um, color=c[0], lw=0.4)
        bottom.set_ylabel("repetition error (µm)")
        bottom.set_xlabel("time (s)")
        return np.array([top, mid, bottom], dtype=object)


def repeatability_test(
    source: Any, reference: np.ndarray | Trajectory | None = None, *, n_repeats: int = 20, seed: int | None = None
) -> RepeatabilityTest:
    """The spread of ``n_repeats`` runs of one reference on a plant, or of recordings of one reference.

    Parameters
    ----------
    source : Plant, or sequence of Trajectory
        A plant: ``reference`` is played ``n_repeats`` times in one batch (``run_batch``). Recordings:
        their ``actual`` signals, which must be of one length and of one ``reference`` (where recorded).
    reference : ndarray of shape (n,) or Trajectory, µm
        On a plant: what to play (at the plant's rate, inside its limits).
    n_repeats : int
        On a plant: how many runs, at least 2.
    seed : int, optional
        On a plant: ``plant.reset(seed)`` first.
    """
    if isinstance(source, Sequence) and not isinstance(source, str):
        return _from_recordings(list(source))
    plant = require_plant(source, "repeatability_test")
    if reference is None:
        raise ConfigError("repeatability_test on a plant needs the reference to repeat")
    if int(n_repeats) != n_repeats or n_repeats < 2:
        raise ConfigError(f"n_repeats must be a whole number >= 2, got {n_repeats!r}")
    ref = as_reference_array(reference, plant.limits, plant.dt).copy()
    reset_if(plant, seed)
    runs = plant.run_batch(np.tile(ref, (int(n_repeats), 1)))
    actual = np.stack([r["actual"] for r in runs])
    t = np.arange(ref.size) * plant.dt
    for arr in (t, ref, actual):
        frozen(arr)
    return RepeatabilityTest(t, ref, actual, repeatability(actual))


def _from_recordings(recordings: list[Trajectory]) -> RepeatabilityTest:
    if len(recordings) < 2 or not all(isinstance(r, Trajectory) for r in recordings):
        raise DataError(
            f"repeatability needs at least two recordings (Trajectory) of one reference, got {len(recordings)}"
        )
    what = "repeatability"
    actual = [recorded(r, "actual", what) for r in recordings]
    if len({a.size for a in actual}) > 1 or len({round(r.dt, 12) for r in recordings}) > 1:
        raise DataError(
            "the recordings must be of one length and rate to compare sample by sample, got "
            + ", ".join(f"{a.size} at {r.rate_hz:g} Hz" for a, r in zip(actual, recordings, strict=True))
        )
    first = recordings[0]
    ref = recorded(first, "reference", what).copy()
    for rec in recordings[1:]:
        if "reference" in rec and not np.allclose(rec["reference"], ref, rtol=0, atol=1e-6 * max(1.0, np.ptp(ref))):
            raise DataError(f"{rec.name or 'a recording'} played another reference than {first.name or 'the first'}")
    stacked = np.stack(actual)
    t = np.arange(ref.size) * first.dt
    for arr in (t, ref, stacked):
        frozen(arr)
    return RepeatabilityTest(t, ref, stacked, repeatability(stacked))
