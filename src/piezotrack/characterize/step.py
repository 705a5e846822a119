"""Step response of a loop: rise time, settling time and overshoot, on a plant or from a recording."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from piezotrack.analysis.response_metrics import settling_time
from piezotrack.characterize._common import (
    axes_for,
    frozen,
    is_recording,
    jsonable,
    label_of,
    optional,
    palette,
    recorded,
    require_plant,
    reset_if,
    seconds_text,
)
from piezotrack.errors import ConfigError, DataError
from piezotrack.motion import limit_reference
from piezotrack.trajectory import Trajectory

__all__ = ["StepResponse", "overshoot_percent", "rise_time", "step_response"]

#: A change of the reference smaller than this fraction of the step is not another step (a recording).
STEP_TOLERANCE = 0.01
#: Samples a recorded reference must hold its level before and after a step.
HELD_SAMPLES = 10


def _progress(time_s: np.ndarray, y: np.ndarray, t_step: float, start: float, target: float) -> np.ndarray:
    """How far ``y`` has gone from ``start`` to ``target`` (0 to 1) at the samples from ``t_step`` on."""
    after = np.asarray(time_s, float) >= t_step
    return (np.asarray(y, float)[after] - start) / (target - start)


def rise_time(
    time_s: np.ndarray,
    y: np.ndarray,
    *,
    t_step: float,
    start: float,
    target: float,
    low: float = 0.1,
    high: float = 0.9,
) -> float:
    """Time ``y`` takes from ``low`` to ``high`` of the way from ``start`` to ``target`` after ``t_step``, s.

    The first samples at or past each fraction count (the sample resolution); NaN where ``y`` never gets
    to ``high`` of the way.

    Examples
    --------
    >>> t = np.arange(1000) * 1e-4
    >>> y = np.where(t < 0.01, 0.0, 1 - np.exp(-(t - 0.01) / 0.005))
    >>> round(rise_time(t, y, t_step=0.01, start=0.0, target=1.0), 4)  # ln 9 time constants
    0.011
    """
    if target == start:
        raise ConfigError("a step needs a target other than its start")
    done = _progress(time_s, y, t_step, start, target)
    passed_low, passed_high = np.flatnonzero(done >= low), np.flatnonzero(done >= high)
    if passed_high.size == 0:
        return math.nan
    dt = float(np.median(np.diff(time_s)))
    return float((passed_high[0] - passed_low[0]) * dt)


def overshoot_percent(time_s: np.ndarray, y: np.ndarray, *, t_step: float, start: float, target: float) -> float:
    """Largest excursion of ``y`` past ``target`` after ``t_step``, % of the step height (0 if none).

    >>> round(overshoot_percent(np.arange(4.0), np.array([0.0, 1.2, 0.9, 1.0]), t_step=1.0, start=0.0, target=1.0), 9)
    20.0
    """
    if target == start:
        raise ConfigError("a step needs a target other than its start")
    done = _progress(time_s, y, t_step, start, target)
    return float(max(0.0, 100.0 * (done.max() - 1.0))) if done.size else math.nan


#: What :meth:`StepResponse.to_dict` holds, in order: each key is the attribute (or property) of that name.
_DICT_KEYS = (
    "start_um",
    "end_um",
    "t_step_s",
    "band_fraction",
    "output",
    "rise_time_s",
    "settling_time_s",
    "settling_time_measured_s",
    "overshoot_percent",
)


@dataclasses.dataclass(frozen=True, eq=False)
class StepResponse:
    """A reference step and the loop's response to it.

    The figures are properties of the data: :attr:`settling_time_s`, :attr:`rise_time_s` and
    :attr:`overshoot_percent` of :attr:`output_um` (the true position where known, else the measured
    one), :attr:`settling_time_measured_s` of the measured position.

    Attributes
    ----------
    time_s, reference_um, actual_um : ndarray of shape (n,)
        Time from the start of the run, the reference played and the measured position.
    true_um : ndarray of shape (n,) or None
        The true (noise-free) position, where the plant knows it (the twin); None on a rig.
    start_um, end_um, t_step_s : float
        The step: from, to, and when.
    band_fraction : float
        Settling band as a fraction of the step height.
    """

    time_s: np.ndarray
    reference_um: np.ndarray
    actual_um: np.ndarray
    true_um: np.ndarray | None
    start_um: float
    end_um: float
    t_step_s: float
    band_fraction: float

    @property
    def output(self) -> str:
        """Which signal the figures are of: ``"true"`` where known, else ``"actual"``."""
        return "actual" if self.true_um is None else "true"

    @property
    def output_um(self) -> np.ndarray:
        """The position the figures are of (see :attr:`output`)."""
        return self.actual_um if self.true_um is None else self.true_um

    @property
    def band_um(self) -> float:
        """Half-width of the settling band, µm."""
        return self.band_fraction * abs(self.end_um - self.start_um)

    def _settling(self, y: np.ndarray) -> float:
        return settling_time(self.time_s, y, t_step=self.t_step_s, target=self.end_um, band=self.band_um)

    @property
    def settling_time_s(self) -> float:
        """Time from the step after which :attr:`output_um` stays inside the band, s (inf: never)."""
        return self._settling(self.output_um)

    @property
    def settling_time_measured_s(self) -> float:
        """The same on the measured (noisy) position, s."""
        return self._settling(self.actual_um)

    @property
    def rise_time_s(self) -> float:
        """10 % to 90 % rise time of :attr:`output_um`, s (NaN: it never got to 90 %)."""
        return rise_time(self.time_s, self.output_um, t_step=self.t_step_s, start=self.start_um, target=self.end_um)

    @property
    def overshoot_percent(self) -> float:
        """Overshoot of :attr:`output_um`, % of the step height."""
        return overshoot_percent(
            self.time_s, self.output_um, t_step=self.t_step_s, start=self.start_um, target=self.end_um
        )

    def to_dict(self) -> dict[str, Any]:
        """The step and its figures, JSON-ready (NaN and inf as None)."""
        return jsonable({name: getattr(self, name) for name in _DICT_KEYS})

    def summary(self) -> str:
        """One line: rise, settling and overshoot."""
        return (
            f"step {self.start_um:g} -> {self.end_um:g} µm ({self.output} position): rise "
            f"{seconds_text(self.rise_time_s) if math.isfinite(self.rise_time_s) else 'not reached'}, "
            f"{100 * self.band_fraction:g} % settling {seconds_text(self.settling_time_s)}, "
            f"overshoot {self.overshoot_percent:.1f} %"
        )

    def plot(self, ax: Any = None, *, colors: Any = None) -> Any:
        """Draw the reference, the measured (and true) position, the band and the settling time; returns the axes.

        ``ax``: a matplotlib axes, or None for a new figure (Agg). ``colors``: seven colours by role
        (:data:`~piezotrack.characterize._common.DEFAULT_COLORS`).
        """
        (ax,) = axes_for(ax, 1)
        c = palette(colors)
        t_ms = (self.time_s - self.t_step_s) * 1e3
        ax.plot(t_ms, self.reference_um, color=c[6], lw=0.8, ls="--", label="reference")
        if self.true_um is None:
            ax.plot(t_ms, self.actual_um, color=c[0], label="measured")
        else:
            ax.plot(t_ms, self.actual_um, color=c[5], lw=0.6, label="measured")
            ax.plot(t_ms, self.true_um, color=c[0], label="true")
        band = self.band_um
        ax.axhspan(
            self.end_um - band,
            self.end_um + band,
            color=c[2],
            alpha=0.15,
            label=f"±{100 * self.band_fraction:g} % band",
        )
        settle = self.settling_time_s
        if math.isfinite(settle):
            ax.axvline(settle * 1e3, color=c[1], lw=0.8, label=f"settled: {settle * 1e3:.1f} ms")
        right = t_ms[-1] if not math.isfinite(settle) else min(t_ms[-1], max(4 * settle * 1e3, 1.0))
        ax.set_xlim(-min(-t_ms[0], 0.25 * right), right)
        ax.set_xlabel("time from step (ms)")
        ax.set_ylabel("position (µm)")
        ax.set_title(f"Reference step {self.start_um:g} → {self.end_um:g} µm")
        ax.legend(loc="best", fontsize=8)
        return ax


def step_response(
    source: Any,
    *,
    start_um: float | None = None,
    end_um: float | None = None,
    t_step_s: float = 0.05,
    duration_s: float = 0.25,
    band_fraction: float = 0.02,
    slew_limited: bool = True,
    seed: int | None = None,
) -> StepResponse:
    """The response to a reference step, played on a plant or found in a recording.

    Parameters
    ----------
    source : Plant or Trajectory
        A plant (:class:`piezotrack.plant.Plant`): the step is played on it. A recording with
        ``reference`` and ``actual`` (and optionally ``true``): the largest move of its reference (a
        jump, or a ramp at a slew limit) is the step, analysed until the reference moves again.
    start_um, end_um : float, optional
        The step on a plant; default a third and two thirds of its stroke.
    t_step_s, duration_s : float, s
        When the step comes and how long the run lasts (a plant).
    band_fraction : float
        Settling band, a fraction of the step height.
    slew_limited : bool
        On a plant: the step rises at the plant's declared speed (``limits.velocity_um_s``), which
        every plant takes (a rig refuses a faster reference). False plays a jump in one sample, for a
        plant that accepts it.
    seed : int, optional
        ``plant.reset(seed)`` first; None leaves the plant's sequence of runs as it is.

    Returns
    -------
    StepResponse
    """
    if not 0 < band_fraction < 1:
        raise ConfigError(f"band_fraction must lie in (0, 1), got {band_fraction!r}")
    if is_recording(source):
        return _from_recording(source, band_fraction)
    plant = require_plant(source, "step_response")
    lo, hi = plant.limits.stroke_um
    start = lo + (hi - lo) / 3 if start_um is None else float(start_um)
    end = lo + 2 * (hi - lo) / 3 if end_um is None else float(end_um)
    if start == end:
        raise ConfigError(f"start_um and end_um must differ, got {start:g} both")
    if not 0 < t_step_s < duration_s:
        raise ConfigError(f"t_step_s must lie inside the run (0, duration_s = {duration_s:g}) s, got {t_step_s!r}")
    reset_if(plant, seed)
    t = np.arange(int(round(duration_s / plant.dt))) * plant.dt
    ref = np.where(t < t_step_s, start, end)
    speed = plant.limits.velocity_um_s
    if slew_limited and math.isfinite(speed):
        ref = limit_reference(ref, (lo, hi), speed * plant.dt)
    run = plant.run(ref)
    arrays = (t, ref, np.array(run["actual"], dtype=float))
    for arr in arrays:
        frozen(arr)
    return StepResponse(*arrays, optional(run, "true"), start, end, float(t_step_s), float(band_fraction))


def _edge(r: np.ndarray) -> tuple[int, int]:
    """The samples a recorded step starts and ends at: the run of moves one way around the largest move
    (a jump in one sample, or a ramp at a slew limit)."""
    d = np.diff(r)
    k = int(np.argmax(np.abs(d)))
    moving = (np.sign(d) == np.sign(d[k])) & (np.abs(d) > 1e-9 * max(1.0, float(np.abs(r).max())))
    still = np.flatnonzero(~moving)
    start = int(still[still < k][-1]) + 1 if (still < k).any() else 0
    stop = int(still[still > k][0]) if (still > k).any() else d.size
    return start, stop  # r[start] before the step, r[stop] after it


def _from_recording(recording: Trajectory, band_fraction: float) -> StepResponse:
    """The step of a recording: its largest move of the reference (a jump, or a ramp), until it moves again."""
    what = "a step response"
    r = recorded(recording, "reference", what)
    y = recorded(recording, "actual", what)
    if r.size < 3:
        raise DataError(f"{label_of(recording)} holds {r.size} samples; a step response needs more")
    begin, end = _edge(r)
    height = r[end] - r[begin]
    if height == 0 or abs(height) < 0.5 * (r.max() - r.min()):
        raise DataError(
            f"{label_of(recording)}: its reference holds no step (its largest move, {abs(height):.4g} µm, is not "
            "half its range); record a reference step, or play step_response on a plant"
        )
    tol = STEP_TOLERANCE * abs(height)
    before = np.flatnonzero(np.abs(r[: begin + 1] - r[begin]) > tol)
    after = np.flatnonzero(np.abs(r[end:] - r[end]) > tol)
    first = int(before[-1]) + 1 if before.size else 0
    last = end + int(after[0]) if after.size else r.size
    level = 1e-9 * max(1.0, abs(height))  # a step's levels are held, not passed through (a sine's turn)
    held_before = int(np.argmax(np.abs(r[begin::-1] - r[begin]) > level)) or begin + 1
    held_after = int(np.argmax(np.abs(r[end:] - r[end]) > level)) or r.size - end
    if min(held_before, held_after) < HELD_SAMPLES:
        raise DataError(
            f"{label_of(recording)}: its reference holds no step: around its largest move (at t = "
            f"{recording.t0 + (begin + 1) * recording.dt:.6g} s) it holds its level for {held_before} samples "
            f"before and {held_after} after; a step response needs at least {HELD_SAMPLES} on each side"
        )
    window = slice(first, last)
    t = np.arange(last - first) * recording.dt
    true = recorded(recording, "true", what)[window].copy() if "true" in recording else None
    arrays = [frozen(a) for a in (t, r[window].copy(), y[window].copy())]
    return StepResponse(
        *arrays,
        None if true is None else frozen(true),
        float(r[begin]),
        float(r[end]),
        float((begin + 1 - first) * recording.dt),
        float(band_fraction),
    )
