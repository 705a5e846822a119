"""Disturbance rejection: a step on a plant's disturbance input while it holds a position, and the recovery.

Holding ``hold_um``, a step of ``size`` (in the input's unit: V for ``disturbance_V``, a voltage added to
the controller output; N for a force) is applied at ``t_onset_s``. The measured deviation from the set
point is smoothed by a centred moving average of ``filter_s``; its noise level is the RMS of that over
the second before the step; the recovery time is the time from the step until the filtered deviation,
after its peak, is back within ``band_factor`` times that level and stays there for ``hold_s``
(:func:`piezotrack.analysis.response_metrics.recovery_time`).

Only a plant that declares a disturbance input in ``plant.inputs`` (any input but the reference and the
feed-forward voltage) can be tested; any other is refused.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from piezotrack.analysis.response_metrics import recovery_time
from piezotrack.characterize._common import axes_for, frozen, jsonable, optional, palette, require_plant, reset_if
from piezotrack.errors import ConfigError
from piezotrack.plant import FEEDFORWARD, REFERENCE, Plant, describe_plant

__all__ = ["DisturbanceRejection", "disturbance_inputs", "disturbance_rejection", "moving_average"]


def moving_average(x: np.ndarray, n: int) -> np.ndarray:
    """Centred moving average over ``n`` samples (shorter windows at the ends).

    >>> moving_average(np.array([0.0, 3.0, 0.0, 3.0]), 3).tolist()
    [1.5, 1.0, 2.0, 1.5]
    """
    kernel = np.ones(n)
    total = np.convolve(x, kernel, mode="same")
    count = np.convolve(np.ones_like(x), kernel, mode="same")
    return total / count


def disturbance_inputs(plant: Plant) -> list[str]:
    """The disturbance inputs ``plant`` declares: its inputs but the reference and the feed-forward voltage."""
    return sorted(set(plant.inputs) - {REFERENCE, FEEDFORWARD})


def _unit(name: str) -> str:
    return name.rsplit("_", 1)[1] if "_" in name else ""


@dataclasses.dataclass(frozen=True, eq=False)
class DisturbanceRejection:
    """A disturbance step while holding a position (module notes).

    Attributes
    ----------
    time_s, actual_um : ndarray of shape (n,)
    true_um : ndarray of shape (n,) or None
        Where the plant knows it.
    hold_um, disturbance, t_onset_s : float
        The set point, the step (in the unit of ``input``) and when it starts.
    input : str
        The disturbance input stepped (``"disturbance_V"``).
    deviation_um, filtered_um : ndarray of shape (n,)
        Measured deviation from the set point and its centred moving average.
    filter_s : float
        Length of that moving average, s.
    noise_rms_um : float
        RMS of the filtered deviation over the second before the onset, µm.
    band_um : float
        ``band_factor * noise_rms_um``.
    band_factor, hold_s : float
        The recovery criterion.
    peak_deviation_um : float
        Largest ``|filtered deviation|`` after the onset, µm.
    peak_deviation_true_um : float
        Largest ``|true position - set point|`` after the onset, µm (NaN without a true position).
    recovery_time_s : float
        s (inf if it does not recover).
    """

    time_s: np.ndarray
    actual_um: np.ndarray
    true_um: np.ndarray | None
    hold_um: float
    disturbance: float
    input: str
    t_onset_s: float
    deviation_um: np.ndarray
    filtered_um: np.ndarray
    filter_s: float
    noise_rms_um: float
    band_um: float
    band_factor: float
    hold_s: float
    peak_deviation_um: float
    peak_deviation_true_um: float
    recovery_time_s: float

    @property
    def unit(self) -> str:
        """The disturbance's unit, from the input's name (``"V"`` for ``disturbance_V``)."""
        return _unit(self.input)

    def to_dict(self) -> dict[str, Any]:
        names = ("hold_um", "disturbance", "input", "t_onset_s", "filter_s", "noise_rms_um", "band_um")
        more = ("band_factor", "hold_s", "peak_deviation_um", "peak_deviation_true_um", "recovery_time_s")
        return jsonable({name: getattr(self, name) for name in names + more} | {"unit": self.unit})

    def summary(self) -> str:
        recovered = f"{self.recovery_time_s * 1e3:.1f} ms" if math.isfinite(self.recovery_time_s) else "no recovery"
        return (
            f"{self.disturbance:g} {self.unit} step on {self.input} holding {self.hold_um:g} µm: peak deviation "
            f"{self.peak_deviation_um:.3g} µm (filtered), recovered within ±{self.band_um:.3g} µm after {recovered}"
        )

    def plot(self, ax: Any = None, *, colors: Sequence[str] | None = None) -> Any:
        """Two panels: the whole run, and the deviation around the step with the band; returns the axes."""
        top, bottom = axes_for(ax, 2)
        c = palette(colors)
        top.plot(self.time_s, self.actual_um, color=c[0], lw=0.5, label="measured")
        top.axvline(self.t_onset_s, color=c[1], lw=0.8, ls="--", label=f"{self.disturbance:g} {self.unit} disturbance")
        top.set_xlabel("time (s)")
        top.set_ylabel("position (µm)")
        top.legend(loc="best", fontsize=8)
        t_ms = (self.time_s - self.t_onset_s) * 1e3
        near = (t_ms > -10) & (t_ms < 60)
        bottom.plot(t_ms[near], self.deviation_um[near], color=c[5], lw=0.5, label="measured")
        bottom.plot(t_ms[near], self.filtered_um[near], color=c[0], label=f"{self.filter_s * 1e3:g} ms moving average")
        if self.true_um is not None:
            bottom.plot(t_ms[near], self.true_um[near] - self.hold_um, color=c[3], lw=0.8, label="true")
        bottom.axhspan(
            -self.band_um,
            self.band_um,
            color=c[2],
            alpha=0.2,
            label=f"±{self.band_factor:g}× noise ({self.band_um:.3f} µm)",
        )
        if math.isfinite(self.recovery_time_s):
            recovered = self.recovery_time_s * 1e3
            bottom.axvline(recovered, color=c[1], lw=0.8, label=f"recovered: {recovered:.1f} ms")
        bottom.set_xlabel("time from disturbance (ms)")
        bottom.set_ylabel("deviation (µm)")
        bottom.legend(loc="best", fontsize=8)
        return np.array([top, bottom], dtype=object)


def disturbance_rejection(
    plant: Plant,
    *,
    hold_um: float | None = None,
    size: float = 1.5,
    input: str | None = None,
    t_onset_s: float = 2.0,
    duration_s: float = 2.5,
    filter_s: float = 1e-3,
    band_factor: float = 3.0,
    hold_s: float = 5e-3,
    seed: int | None = None,
) -> DisturbanceRejection:
    """A disturbance step while ``plant`` holds ``hold_um`` (module notes).

    Parameters
    ----------
    plant : Plant
        Must declare a disturbance input (``disturbance_V`` on the twin).
    hold_um : float, optional
        The set point, µm; default the middle of the stroke.
    size : float
        The step, in the input's unit.
    input : str, optional
        Which disturbance input; default ``disturbance_V`` where declared, else the first declared.
    t_onset_s, duration_s : float, s
        The step's start (at least 1 s in, for the noise level) and the run's length.
    filter_s, band_factor, hold_s : float
        The recovery criterion.
    seed : int, optional
        ``plant.reset(seed)`` first.

    Raises
    ------
    ConfigError
        If the plant declares no disturbance input (or not ``input``), or the times do not fit.
    """
    plant = require_plant(plant, "disturbance_rejection")
    declared = disturbance_inputs(plant)
    name = input or ("disturbance_V" if "disturbance_V" in declared else (declared or [None])[0])
    if name is None or name not in declared:
        raise ConfigError(
            f"disturbance rejection needs a plant with a disturbance input{f' {input!r}' if input else ''}: "
            f"{describe_plant(plant)}. A rig can only be tested on it if its driver takes a disturbance "
            "(declare its name in inputs and take it in play); the twin takes disturbance_V and disturbance_N"
        )
    if not 1.0 <= t_onset_s < duration_s:
        raise ConfigError(
            f"t_onset_s must leave at least 1 s before it (noise level) and some time after it "
            f"within duration_s={duration_s}, got {t_onset_s}"
        )
    lo, hi = plant.limits.stroke_um
    hold = 0.5 * (lo + hi) if hold_um is None else float(hold_um)
    reset_if(plant, seed)
    t = np.arange(int(round(duration_s / plant.dt))) * plant.dt
    step = np.where(t >= t_onset_s, size, 0.0)
    run = plant.run(np.full(t.size, hold), **{name: step})
    actual, true = np.array(run["actual"], dtype=float), optional(run, "true")
    deviation = actual - hold
    filtered = moving_average(deviation, max(1, int(round(filter_s / plant.dt))))
    before = (t >= t_onset_s - 1.0) & (t < t_onset_s - filter_s)
    noise = float(np.sqrt(np.mean(filtered[before] ** 2)))
    band = band_factor * noise
    after = t >= t_onset_s
    recovery = recovery_time(t, filtered, t_onset=t_onset_s, band=band, hold_s=hold_s)
    for arr in (t, actual, deviation, filtered):
        frozen(arr)
    return DisturbanceRejection(
        time_s=t,
        actual_um=actual,
        true_um=true,
        hold_um=hold,
        disturbance=float(size),
        input=name,
        t_onset_s=float(t_onset_s),
        deviation_um=deviation,
        filtered_um=filtered,
        filter_s=float(filter_s),
        noise_rms_um=noise,
        band_um=band,
        band_factor=float(band_factor),
        hold_s=float(hold_s),
        peak_deviation_um=float(np.abs(filtered[after]).max()),
        peak_deviation_true_um=math.nan if true is None else float(np.abs(true[after] - hold).max()),
        recovery_time_s=recovery,
    )
