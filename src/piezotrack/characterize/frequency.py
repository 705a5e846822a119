"""Frequency response of a loop with its coherence: a multisine played on a plant, or the H1 estimate of a recording.

Two sources, one result (:class:`FrequencyResponseData`):

* on a **plant**, :func:`frequency_response` plays the multisine of
  :func:`piezotrack.analysis.frequency_response.measure` (the lines of
  :data:`~piezotrack.analysis.frequency_response.DEFAULT_FREQUENCIES_HZ`, Schroeder phases, within half the
  plant's declared speed and acceleration) and reads magnitude and phase at each line; the coherence of
  each line comes from its spread over the periods. With a ``compensator`` the multisine is the desired
  trajectory: it goes through the compensator, then the plant (the compensated loop, desired to
  measured).
* from a **recording** (a :class:`~piezotrack.trajectory.Trajectory`), the H1 estimate
  ``G_io / G_ii`` of Welch cross spectra (:func:`scipy.signal.csd`, :func:`~scipy.signal.welch`,
  :func:`~scipy.signal.coherence`; Hann windows, half overlap) of its ``reference`` (or ``desired``) and
  ``actual`` signals, on every frequency of the Welch grid, with the coherence at each. A frequency
  counts where the input excites it (its power within :data:`EXCITED_FRACTION` of its largest within
  an octave) and the coherence reaches ``min_coherence``; the others (too little excitation, too much
  noise) are kept, flagged (``coherent`` False), drawn grey and left out of the bandwidth.

The bandwidth is where the magnitude first falls
:data:`~piezotrack.analysis.frequency_response.BANDWIDTH_DROP_DB` below its value at the lowest coherent
frequency (:func:`~piezotrack.analysis.frequency_response.bandwidth_hz`, feasibility's definition). From
a recording it is NaN, with the reason in ``bandwidth_note``, where it cannot be determined: the
magnitude does not fall that far within the coherent band, the fall lies in a gap of the excitation
(coherent neighbours more than :data:`GAP_RATIO` apart), or the lowest coherent frequency lies above
:data:`LOW_FREQUENCY_RATIO` times the crossing (no low-frequency gain to fall from).

:func:`multisine_excitation` gives the multisine a plant would be played, as a trajectory to play on a
rig (or ``piezotrack simulate``) and analyse as a recording.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from piezotrack.analysis.frequency_response import (
    BANDWIDTH_DROP_DB,
    DEFAULT_FREQUENCIES_HZ,
    FrequencyResponse,
    bandwidth_hz,
    measure,
)
from piezotrack.characterize._common import (
    axes_for,
    is_recording,
    jsonable,
    label_of,
    palette,
    recorded,
    require_plant,
    reset_if,
)
from piezotrack.errors import ConfigError, DataError
from piezotrack.plant import REFERENCE, Plant, PlantLimits, inside_plant_limits
from piezotrack.trajectory import Trajectory

__all__ = [
    "DEFAULT_MIN_COHERENCE",
    "DEFAULT_SEGMENT_S",
    "EXCITED_FLOOR",
    "EXCITED_FRACTION",
    "GAP_RATIO",
    "LOW_FREQUENCY_RATIO",
    "FrequencyResponseData",
    "frequency_response",
    "line_coherence",
    "multisine_excitation",
]

log = logging.getLogger(__name__)

#: Coherence below which a frequency is not trusted (left out of the bandwidth, drawn grey).
DEFAULT_MIN_COHERENCE = 0.9
#: Longest Welch segment (Hann windows) of the H1 estimate of a recording whose input is not periodic, s: a
#: 0.5 Hz grid. A periodic input (a multisine) is cut into single periods instead.
DEFAULT_SEGMENT_S = 2.0
#: Autocorrelation at which an input counts as periodic (its segments are then whole periods).
PERIODIC_CORRELATION = 0.9
#: ... and is periodic where each sample equals the one a period later to this fraction of its span.
PERIODIC_TOLERANCE = 1e-4
#: Shortest Welch segment a recording is cut into by default, s (a 4 Hz grid).
MIN_SEGMENT_S = 0.25
#: Fewest Welch segments (half overlapping) a recording must hold: fewer make the coherence meaningless.
MIN_SEGMENTS = 4
#: A frequency counts as excited where the input's power is at least this fraction (-20 dB) of its largest
#: within an octave around it...
EXCITED_FRACTION = 0.01
#: ... and of its largest within this many frequencies each side, where an octave holds fewer...
EXCITED_BINS = 4
#: ... and above this fraction (-100 dB) of its largest anywhere (not rounding noise).
EXCITED_FLOOR = 1e-10
#: From a recording, a -3 dB crossing between coherent frequencies further apart than this ratio lies in a
#: gap of the excitation: the bandwidth is not determined.
GAP_RATIO = 1.6
#: From a recording, the lowest coherent frequency must lie at most this fraction of the crossing below
#: it, for its gain to stand for the low-frequency gain.
LOW_FREQUENCY_RATIO = 0.25
#: Most points a figure marks one by one (more are drawn as a line).
MARKED_POINTS = 80

#: What turns a desired trajectory (µm, at the plant's rate) into the reference for the loop: a callable, or
#: an object with ``compensate(Trajectory) -> Trajectory`` (a fitted ClosedLSTM).
Compensator = Callable[[np.ndarray], np.ndarray] | Any


@dataclasses.dataclass(frozen=True)
class FrequencyResponseData(FrequencyResponse):
    """A measured frequency response with its coherence, in the manner of python-control's ``FrequencyResponseData``.

    A :class:`piezotrack.analysis.frequency_response.FrequencyResponse` (``frequency_hz``,
    ``magnitude_db``, ``phase_deg``, ``bandwidth_hz``, ``coherence``, ``method``) with:

    Attributes
    ----------
    coherent : ndarray of bool, shape (k,)
        The frequencies whose coherence reaches ``min_coherence`` (those the bandwidth is of).
    min_coherence : float
    input, output : str
        The signals it is of: ``"reference"`` (the closed loop) or ``"desired"`` (a compensated loop),
        and ``"actual"`` (measured) or ``"true"``.
    bandwidth_note : str
        Why the bandwidth is NaN (not reached, a gap, no low-frequency gain), or how it was found.
    """

    coherent: np.ndarray | None = None
    min_coherence: float = 0.0
    input: str = REFERENCE
    output: str = "actual"
    bandwidth_note: str = ""

    def __post_init__(self) -> None:
        super().__post_init__()
        mask = np.ones(self.frequency_hz.shape, bool) if self.coherent is None else np.array(self.coherent, bool)
        if mask.shape != self.frequency_hz.shape:
            raise DataError(f"coherent must have one entry per frequency {self.frequency_hz.shape}, got {mask.shape}")
        mask.setflags(write=False)
        object.__setattr__(self, "coherent", mask)

    @property
    def reference_frequency_hz(self) -> float:
        """The lowest coherent frequency, whose gain the bandwidth falls from, Hz."""
        return float(self.frequency_hz[self.coherent][0]) if self.coherent.any() else math.nan

    @property
    def coherent_band_hz(self) -> tuple[float, float]:
        """Lowest and highest coherent frequency, Hz."""
        f = self.frequency_hz[self.coherent]
        return (float(f[0]), float(f[-1])) if f.size else (math.nan, math.nan)

    @property
    def bandwidth_text(self) -> str:
        """The bandwidth in words: ``"39.2 Hz"``, or why it is not known."""
        if math.isfinite(self.bandwidth_hz):
            return f"{self.bandwidth_hz:.1f} Hz"
        return self.bandwidth_note or "not reached"

    def at(self, frequency_hz: float) -> tuple[float, float]:
        """Magnitude (dB) and phase (deg) at ``frequency_hz``, interpolated (log frequency) between coherent points."""
        f = np.log(self.frequency_hz[self.coherent])
        x = math.log(frequency_hz)
        if not f.size or not f[0] <= x <= f[-1]:
            raise DataError(f"{frequency_hz:g} Hz lies outside the coherent band {self.coherent_band_hz} Hz")
        return (
            float(np.interp(x, f, self.magnitude_db[self.coherent])),
            float(np.interp(x, f, self.phase_deg[self.coherent])),
        )

    def summary(self) -> str:
        """One line: what to what, the bandwidth and the coherent band."""
        lo, hi = self.coherent_band_hz
        return (
            f"{self.input} -> {self.output} ({self.method}): -{BANDWIDTH_DROP_DB:g} dB bandwidth "
            f"{self.bandwidth_text}; coherence >= {self.min_coherence:g} at {int(self.coherent.sum())} of "
            f"{self.frequency_hz.size} frequencies, {lo:g} to {hi:g} Hz"
        )

    def to_dict(self) -> dict[str, Any]:
        """The figures and every point, JSON-ready (NaN as None)."""
        points = zip(self.frequency_hz, self.magnitude_db, self.phase_deg, self.coherence, self.coherent, strict=True)
        return jsonable(
            {
                "input": self.input,
                "output": self.output,
                "method": self.method,
                "bandwidth_hz": self.bandwidth_hz,
                "bandwidth": self.bandwidth_text,
                "drop_db": BANDWIDTH_DROP_DB,
                "reference_frequency_hz": self.reference_frequency_hz,
                "min_coherence": self.min_coherence,
                "coherent_band_hz": self.coherent_band_hz,
                "points": [
                    {"frequency_hz": f, "magnitude_db": m, "phase_deg": p, "coherence": c, "coherent": ok}
                    for f, m, p, c, ok in points
                ],
            }
        )

    def markdown(self) -> str:
        """A Markdown table of the coherent points (frequency, magnitude, phase, coherence) and the bandwidth."""
        lines = ["| f (Hz) | magnitude (dB) | phase (deg) | coherence |", "|---:|---:|---:|---:|"]
        rows = zip(self.frequency_hz, self.magnitude_db, self.phase_deg, self.coherence, self.coherent, strict=True)
        lines += [f"| {f:g} | {m:.2f} | {p:.1f} | {c:.3f} |" for f, m, p, c, ok in rows if ok]
        left_out = int((~self.coherent).sum())
        if left_out:
            lines += [
                "",
                f"{left_out} frequencies the input does not excite, or with coherence below "
                f"{self.min_coherence:g}, are left out.",
            ]
        lines += ["", f"-{BANDWIDTH_DROP_DB:g} dB bandwidth: {self.bandwidth_text}"]
        return "\n".join(lines)

    def plot(
        self, ax: Any = None, *, colors: Sequence[str] | None = None, color: str | None = None, label: str | None = None
    ) -> Any:
        """A Bode plot: magnitude, phase and (with three axes) coherence against frequency; returns the axes.

        Parameters
        ----------
        ax : sequence of matplotlib axes, optional
            Two (magnitude, phase) or three (and coherence); None: a new figure (Agg) with three. Call
            ``plot`` again on the same axes to overlay another response.
        colors : sequence of str, optional
            Seven colours by role (:data:`~piezotrack.characterize._common.DEFAULT_COLORS`): magnitude,
            phase, coherence, the bandwidth line, -, -, the -3 dB level.
        color : str, optional
            One colour for this response's lines (an overlay), instead of the first four roles.
        label : str, optional
            Legend label of this response.
        """
        given = None if ax is None else np.atleast_1d(np.asarray(ax, dtype=object)).ravel()
        axes = axes_for(given, 3 if given is None else min(3, max(2, given.size)), sharex=True)
        c = list(palette(colors))
        if color is not None:
            c[:4] = [color] * 4
        ok, f = self.coherent, self.frequency_hz
        style = "o-" if ok.sum() <= MARKED_POINTS else "-"
        grey = {"color": "0.65", "ls": "none", "marker": ".", "ms": 2.5}
        faint = f"coherence < {self.min_coherence:g}"
        mag = axes[0]
        labelled = {line.get_label() for line in mag.get_lines()}  # an overlay names each kind of line once

        def once(text: str) -> str:
            return "_nolegend_" if text in labelled else text

        for k, (values, name) in enumerate(((self.magnitude_db, "magnitude (dB)"), (self.phase_deg, "phase (deg)"))):
            axes[k].semilogx(f[ok], values[ok], style, color=c[k], ms=3, lw=0.8, label=label if k == 0 else None)
            shown = ~ok & np.isfinite(values)  # excited but not coherent (nothing to show where not excited)
            if shown.any():
                axes[k].semilogx(f[shown], values[shown], label=once(faint) if k == 0 else None, **grey)
            axes[k].set_ylabel(name)
        if ok.any():
            level = self.magnitude_db[ok][0] - BANDWIDTH_DROP_DB
            mag.axhline(level, color=c[6], ls="--", lw=0.7, label=once(f"-{BANDWIDTH_DROP_DB:g} dB"))
        if math.isfinite(self.bandwidth_hz):
            mag.axvline(self.bandwidth_hz, color=c[3], ls=":", lw=0.8, label=f"bandwidth {self.bandwidth_hz:.1f} Hz")
        mag.set_title(f"Frequency response, {self.input} to {self.output} ({self.method})")
        mag.legend(fontsize=8)
        if axes.size > 2:
            axes[2].semilogx(f, self.coherence, color=c[2], lw=0.8)
            axes[2].axhline(self.min_coherence, color=c[6], ls="--", lw=0.7)
            axes[2].set_ylim(0.0, 1.05)
            axes[2].set_ylabel("coherence")
        axes[-1].set_xlabel("frequency (Hz)")
        return axes


# --------------------------------------------------------------------------- on a plant


class _Player:
    """A plant seen through :func:`measure`: it keeps the runs, and plays a desired trajectory through a
    compensator first (``compensator``), or plays nothing (``play=False``: only the multisine is wanted)."""

    def __init__(self, plant: Plant, compensator: Compensator | None = None, *, play: bool = True) -> None:
        self.plant, self.compensator, self.play = plant, compensator, play
        self.runs: list[Trajectory] = []

    @property
    def dt(self) -> float:
        return self.plant.dt

    @property
    def limits(self) -> PlantLimits:
        return self.plant.limits

    def run(self, reference: np.ndarray) -> Trajectory:
        if not self.play:
            run = Trajectory(self.dt, {REFERENCE: reference, "actual": reference})
        elif self.compensator is None:
            run = self.plant.run(reference)
        else:
            compensated = _compensate(self.compensator, reference, self.dt)
            run = self.plant.run(inside_plant_limits(compensated, self.plant, "the multisine"))
            run = run.with_signals(desired=reference)
        self.runs.append(run)
        return run


def _compensate(compensator: Any, desired: np.ndarray, dt: float) -> np.ndarray:
    """The reference ``compensator`` makes of ``desired``: an estimator's ``compensate`` (ClosedLSTM), or a callable."""
    if hasattr(compensator, "compensate"):
        out = compensator.compensate(Trajectory(dt, {"desired": desired}))
        return np.asarray(out[REFERENCE], dtype=float)
    if callable(compensator):
        return np.asarray(compensator(np.asarray(desired, dtype=float)), dtype=float)
    raise ConfigError(
        "compensator must have compensate(Trajectory) (a fitted ClosedLSTM) or be a callable desired -> reference, "
        f"got {type(compensator).__name__}"
    )


def line_coherence(
    reference: np.ndarray, actual: np.ndarray, dt: float, frequencies_hz: np.ndarray, *, skip_s: float, period_s: float
) -> np.ndarray:
    """Coherence of each line of a periodic excitation, from its spread over the periods.

    ``|sum_p R_p* Y_p|^2 / (sum_p |R_p|^2 sum_p |Y_p|^2)`` of the single-period DFTs ``R_p``, ``Y_p``
    at each line (whole periods after ``skip_s``): 1 where every period gives the same ratio, less where
    noise or drift moves it. One period alone gives 1 (nothing to compare).
    """
    per = int(round(period_s / dt))
    start = int(round(skip_s / dt))
    count = (np.asarray(reference).size - start) // per
    f = np.asarray(frequencies_hz, dtype=float)
    if count < 2:
        return np.ones(f.shape)
    stop = start + count * per
    r = np.asarray(reference, float)[start:stop]
    y = np.asarray(actual, float)[start:stop]
    basis = np.exp(-2j * np.pi * f[None, :] * (np.arange(per) * dt)[:, None])
    rf = (r - r.mean()).reshape(count, per) @ basis
    yf = (y - y.mean()).reshape(count, per) @ basis
    cross = np.abs((np.conj(rf) * yf).sum(axis=0)) ** 2
    return cross / ((np.abs(rf) ** 2).sum(axis=0) * (np.abs(yf) ** 2).sum(axis=0))


def multisine_excitation(
    plant: Plant,
    *,
    frequencies_hz: Sequence[float] = DEFAULT_FREQUENCIES_HZ,
    period_s: float = 0.5,
    periods: int = 8,
    amplitude_um: float = 4.0,
    offset_um: float | None = None,
) -> Trajectory:
    """The multisine :func:`frequency_response` plays on ``plant``, as a trajectory (``reference`` and ``desired``).

    Only ``plant.dt`` and ``plant.limits`` are read (nothing is played): play the trajectory on a rig
    (or ``piezotrack simulate``), record the measured position and give the recording to
    :func:`frequency_response`. It starts with a faded-in period; ``periods`` whole periods follow
    (more give the Welch estimate more segments to average). ``desired`` is the same signal, for a
    compensator to turn into a reference.
    """
    player = _Player(plant, play=False)
    measure(
        player,
        frequencies_hz=frequencies_hz,
        period_s=period_s,
        periods=periods,
        amplitude_um=amplitude_um,
        offset_um=offset_um,
    )
    reference = player.runs[-1][REFERENCE]
    return Trajectory(plant.dt, {REFERENCE: reference, "desired": reference}, name="multisine")


def _on_plant(
    plant: Plant, compensator: Any, output: str, min_coherence: float, **multisine: Any
) -> FrequencyResponseData:
    player = _Player(plant, compensator)
    response = measure(player, signal=output, **multisine)
    run = player.runs[-1]
    played = run["desired"] if compensator is not None else run[REFERENCE]
    coherence = line_coherence(
        played,
        run[output],
        plant.dt,
        response.frequency_hz,
        skip_s=multisine["period_s"],
        period_s=multisine["period_s"],
    )
    coherent = coherence >= min_coherence
    bandwidth, note = response.bandwidth_hz, "between multisine lines, interpolated in log frequency"
    if not coherent.all():
        bandwidth = _bandwidth(response.frequency_hz[coherent], response.magnitude_db[coherent])
        note = f"{int((~coherent).sum())} lines with coherence below {min_coherence:g} left out"
    if math.isnan(bandwidth):
        top = response.frequency_hz[coherent][-1] if coherent.any() else math.nan
        note = f"not reached up to {top:g} Hz, the highest coherent line"
    return FrequencyResponseData(
        response.frequency_hz,
        response.magnitude_db,
        response.phase_deg,
        bandwidth,
        coherence,
        "multisine",
        coherent=coherent,
        min_coherence=min_coherence,
        input="desired" if compensator is not None else REFERENCE,
        output=output,
        bandwidth_note=note,
    )


def _bandwidth(f: np.ndarray, mag: np.ndarray) -> float:
    return bandwidth_hz(f, mag) if f.size >= 2 else math.nan


# --------------------------------------------------------------------------- from a recording


def _welch_h1(r: np.ndarray, y: np.ndarray, dt: float, nperseg: int, window: str) -> tuple[np.ndarray, ...]:
    """Frequencies, H1 = G_ry / G_rr, coherence and the reference's power spectrum (Welch, half overlap)."""
    from scipy.signal import coherence, csd, welch

    fs = 1.0 / dt
    f, g_rr = welch(r, fs=fs, window=window, nperseg=nperseg)
    _, g_ry = csd(r, y, fs=fs, window=window, nperseg=nperseg)
    _, coh = coherence(r, y, fs=fs, window=window, nperseg=nperseg)
    with np.errstate(divide="ignore", invalid="ignore"):
        h = np.where(g_rr > 0, g_ry / np.where(g_rr > 0, g_rr, 1.0), np.nan)
    return f, h, np.nan_to_num(coh, nan=0.0), g_rr


def _phase_along(h: np.ndarray, coherent: np.ndarray) -> np.ndarray:
    """Phase in degrees, unwrapped along the coherent points; the others put within 180 deg of those beside them."""
    wrapped = np.degrees(np.angle(h))
    phase = wrapped.copy()
    k = np.flatnonzero(coherent)
    phase[k] = np.degrees(np.unwrap(np.angle(h[k])))
    rest = np.flatnonzero(~coherent)
    if rest.size and k.size:
        near = np.interp(rest, k, phase[k])
        phase[rest] = wrapped[rest] + 360.0 * np.round((near - wrapped[rest]) / 360.0)
    return phase


def _recorded_bandwidth(f: np.ndarray, mag: np.ndarray, coherent: np.ndarray) -> tuple[float, str]:
    """The bandwidth over the coherent frequencies of a recording, or NaN and why it cannot be told."""
    fc, mc = f[coherent], mag[coherent]
    level = mc[0] - BANDWIDTH_DROP_DB
    below = np.flatnonzero(mc < level)
    if below.size == 0:
        return math.nan, (
            f"not reached within the coherent band: the magnitude stays within {BANDWIDTH_DROP_DB:g} dB of its "
            f"value at {fc[0]:g} Hz up to {fc[-1]:g} Hz, the highest frequency with coherence; excite higher "
            "frequencies to find it"
        )
    k = int(below[0])
    if fc[k] / fc[k - 1] > GAP_RATIO:
        return math.nan, (
            f"cannot be determined: the magnitude falls {BANDWIDTH_DROP_DB:g} dB between {fc[k - 1]:g} and "
            f"{fc[k]:g} Hz, with no coherent frequency between them; excite that band"
        )
    bandwidth = bandwidth_hz(fc, mc)
    if fc[0] > LOW_FREQUENCY_RATIO * bandwidth:
        return math.nan, (
            f"cannot be determined: the lowest coherent frequency, {fc[0]:g} Hz, lies too close to where the "
            f"magnitude falls (about {bandwidth:.3g} Hz) to stand for the low-frequency gain; excite below "
            f"{LOW_FREQUENCY_RATIO * bandwidth:.3g} Hz"
        )
    return bandwidth, f"from the H1 estimate, below the gain at {fc[0]:g} Hz"


def _periodic(x: np.ndarray, longest: float) -> tuple[int, int, int] | None:
    """The period of a periodic input (a multisine) and the samples it is periodic over; None if it is not.

    The period is the first lag, after the autocorrelation (normalised by the overlap) has fallen below a
    half, at which it comes back above :data:`PERIODIC_CORRELATION`, up to ``longest``; the input is
    periodic over the longest stretch in which every sample equals the one a period later (to
    :data:`PERIODIC_TOLERANCE` of its span: not a faded-in start, nor the end a compensator's preview
    could not see past), if that holds at least :data:`MIN_SEGMENTS` periods. Returns (period, first, stop).
    """
    n = x.size
    spectrum = np.fft.rfft(x - x.mean(), 2 * n)
    ac = np.fft.irfft(np.abs(spectrum) ** 2)[:n]
    if not ac[0] > 0:
        return None
    lags = np.arange(n)
    ac = ac / ac[0] * n / np.maximum(n - lags, 1)
    dropped = np.flatnonzero(ac < 0.5)
    back = (
        np.flatnonzero((lags > dropped[0]) & (lags <= longest) & (ac >= PERIODIC_CORRELATION)) if dropped.size else []
    )
    if len(back) == 0:
        return None
    period = int(back[0])
    while period + 1 < n and ac[period + 1] > ac[period]:  # the peak, not its rising edge
        period += 1
    same = np.abs(x[period:] - x[:-period]) <= PERIODIC_TOLERANCE * np.ptp(x)
    edges = np.flatnonzero(np.diff(np.concatenate(([0], same.astype(np.int8), [0]))))
    starts, stops = edges[::2], edges[1::2]  # the runs of samples equal to the one a period later
    k = int(np.argmax(stops - starts))
    first, stop = int(starts[k]), int(stops[k]) + period
    return (period, first, stop) if stop - first >= MIN_SEGMENTS * period else None


def _segmentation(
    r: np.ndarray, dt: float, segment_s: float | None, label: str, skip_s: float
) -> tuple[slice, int, str]:
    """The samples analysed, the Welch segment (samples) and its window.

    ``segment_s`` given: all, Hann windows. None: a periodic input (:func:`_periodic`) where it is
    periodic, in segments of one period with a rectangular window (its lines fall on the grid and leak
    nowhere, and as many segments as it has periods are averaged); any other in the longest segments up to
    :data:`DEFAULT_SEGMENT_S` that leave :data:`MIN_SEGMENTS` half-overlapping ones, Hann windows. A
    recording too short for that is refused.
    """
    n = r.size
    longest = 2 * n / (MIN_SEGMENTS + 1)
    shortest = max(16, int(round(MIN_SEGMENT_S / dt)))
    if segment_s is None:
        periodic = _periodic(r, longest) if longest >= shortest else None
        if periodic is not None:
            period, first, stop = periodic
            return slice(first, stop), period, "boxcar"
        nperseg = int(min(round(DEFAULT_SEGMENT_S / dt), longest))
        if nperseg >= shortest:
            return slice(0, n), nperseg, "hann"
        asked = f"segments of at least {shortest * dt:g} s"
    else:
        nperseg = int(round(segment_s / dt))
        if nperseg < 16:
            raise ConfigError(
                f"segment_s = {segment_s:g} s is {nperseg} samples at {1 / dt:g} Hz; give at least 16",
                suggest={"segment_s": f"{16 * dt:g}"},
            )
        if nperseg <= longest:
            return slice(0, n), nperseg, "hann"
        asked = f"segment_s = {segment_s:g} s (a {1 / segment_s:g} Hz grid)"
    need = (MIN_SEGMENTS + 1) * max(nperseg, shortest) / 2
    raise DataError(
        f"{label} is too short: {n * dt:.4g} s after skip_s = {skip_s:g} s, and a frequency response with {asked} "
        f"needs at least {need * dt:.4g} s ({MIN_SEGMENTS} half-overlapping segments to average); record longer"
        + (", or shorten segment_s (a coarser grid)" if segment_s is not None else ""),
        suggest={"segment_s": f"{max(16, int(longest)) * dt:.3g}"} if segment_s is not None else {},
    )


def _excited(f: np.ndarray, power: np.ndarray) -> np.ndarray:
    """The frequencies the input excites: its power there at least :data:`EXCITED_FRACTION` of its largest
    within an octave around, and at least :data:`EXCITED_BINS` bins each side (a line's neighbours, or a smooth
    spectrum; not what a transient leaks between lines), and above :data:`EXCITED_FLOOR` of its largest."""
    k = np.arange(f.size)
    lo = np.minimum(np.searchsorted(f, f / math.sqrt(2.0), side="left"), np.maximum(k - EXCITED_BINS, 0))
    hi = np.maximum(np.searchsorted(f, f * math.sqrt(2.0), side="right"), k + EXCITED_BINS + 1)
    local = np.array([power[a:b].max() for a, b in zip(lo, hi, strict=True)])
    return (power > EXCITED_FLOOR * power.max()) & (power >= EXCITED_FRACTION * local)


def _from_recording(
    recording: Trajectory,
    *,
    input: str,
    output: str,
    segment_s: float | None,
    skip_s: float,
    f_max_hz: float | None,
    min_coherence: float,
) -> FrequencyResponseData:
    what = f"a frequency response ({input} to {output})"
    label = label_of(recording)
    r, y = recorded(recording, input, what), recorded(recording, output, what)
    start = int(round(skip_s / recording.dt))
    r, y = r[start:], y[start:]
    kept, nperseg, window = _segmentation(r, recording.dt, segment_s, label, skip_s)
    r, y = r[kept], y[kept]
    spread = float(np.ptp(r))
    if not spread > 1e-9 * max(1.0, float(np.abs(r).max())):
        raise DataError(
            f"{label}: its {input} signal does not move (it stays at {r[0]:.6g} µm): there is no excitation to "
            "estimate a frequency response from; record a multisine, a chirp or a random trajectory"
        )
    f, h, coh, power = _welch_h1(r, y, recording.dt, nperseg, window)
    top = 0.2 / recording.dt if f_max_hz is None else float(f_max_hz)
    keep = (f > 0) & (f <= top)
    f, h, coh, power = f[keep], h[keep], coh[keep], power[keep]
    excited = np.isfinite(h) & _excited(f, power)
    coherent = excited & (coh >= min_coherence)
    if coherent.sum() < 2:
        raise DataError(
            f"{label}: fewer than two frequencies up to {top:g} Hz have coherence >= {min_coherence:g} between "
            f"{input} and {output} (the best: {coh.max():.3g}); the recording's excitation is too weak against the "
            "noise, or the output does not follow the input: excite harder or longer, or lower min_coherence",
            suggest={"min_coherence": "0.5"},
        )
    h = np.where(excited, h, np.nan)  # nothing to divide by: no magnitude, no phase
    with np.errstate(divide="ignore", invalid="ignore"):
        mag = 20 * np.log10(np.abs(h))
    bandwidth, note = _recorded_bandwidth(f, mag, coherent)
    return FrequencyResponseData(
        f,
        mag,
        _phase_along(h, coherent),
        bandwidth,
        coh,
        "h1",
        coherent=coherent,
        min_coherence=min_coherence,
        input=input,
        output=output,
        bandwidth_note=note,
    )


def frequency_response(
    source: Any,
    *,
    compensator: Any = None,
    input: str | None = None,
    output: str = "actual",
    frequencies_hz: Sequence[float] = DEFAULT_FREQUENCIES_HZ,
    period_s: float = 0.5,
    periods: int = 3,
    amplitude_um: float = 4.0,
    offset_um: float | None = None,
    segment_s: float | None = None,
    skip_s: float = 0.0,
    f_max_hz: float | None = None,
    min_coherence: float = DEFAULT_MIN_COHERENCE,
    seed: int | None = None,
) -> FrequencyResponseData:
    """The frequency response of a loop, with its coherence and -3 dB bandwidth (module notes).

    Parameters
    ----------
    source : Plant or Trajectory
        A plant: a multisine is played on it. A recording: the H1 estimate of its signals.
    compensator : optional
        On a plant: the multisine is the desired trajectory, turned into the reference by this (a fitted
        :class:`~piezotrack.learn.closed_lstm.ClosedLSTM`, or any callable desired -> reference, µm at the
        plant's rate) and kept inside the plant's limits: the compensated loop, desired to measured.
    input : str, optional
        From a recording: the input signal, ``"reference"`` (default: the closed loop) or ``"desired"``
        (the compensated loop, a recording made with the compensator in the loop).
    output : str
        The output signal: ``"actual"`` (the sensor) or ``"true"`` where known.
    frequencies_hz, period_s, periods, amplitude_um, offset_um :
        On a plant: the multisine (:func:`piezotrack.analysis.frequency_response.measure`).
    segment_s, skip_s, f_max_hz :
        From a recording: the Welch segment (the frequency grid is ``1 / segment_s``; default the longest
        up to :data:`DEFAULT_SEGMENT_S` that gives :data:`MIN_SEGMENTS` segments), the start left out, the
        highest frequency kept (default a fifth of the sample rate). A multisine is best analysed with
        segments of whole periods.
    min_coherence : float
        Below it a frequency is flagged and left out of the bandwidth.
    seed : int, optional
        On a plant: ``plant.reset(seed)`` first.

    Returns
    -------
    FrequencyResponseData

    Raises
    ------
    DataError
        A recording without the signals, with NaN, too short for the segments, without excitation, or
        with fewer than two coherent frequencies.
    """
    if not 0 <= min_coherence <= 1:
        raise ConfigError(f"min_coherence must lie in [0, 1], got {min_coherence!r}")
    if is_recording(source):
        if compensator is not None:
            raise ConfigError(
                "a recording is analysed as it was made: for the compensated loop give input='desired' "
                "(a recording made with the compensator in the loop, holding desired, reference and actual)"
            )
        return _from_recording(
            source,
            input=input or REFERENCE,
            output=output,
            segment_s=segment_s,
            skip_s=skip_s,
            f_max_hz=f_max_hz,
            min_coherence=min_coherence,
        )
    plant = require_plant(source, "frequency_response")
    if input not in (None, REFERENCE, "desired"):
        raise ConfigError(f"on a plant the input is the reference (or the desired, with a compensator), got {input!r}")
    reset_if(plant, seed)
    return _on_plant(
        plant,
        compensator,
        output,
        min_coherence,
        frequencies_hz=frequencies_hz,
        period_s=period_s,
        periods=periods,
        amplitude_um=amplitude_um,
        offset_um=offset_um,
    )
