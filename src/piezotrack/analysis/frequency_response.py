"""The closed loop's frequency response, from a multisine or any recording.

Three functions and one result:

* :func:`multisine` — a periodic reference of sines at chosen frequencies
  (Schroeder phases, a low crest factor), faded in over its first period and
  scaled to stay inside an amplitude and a plant's speed and acceleration
  limits;
* :func:`response_at` — the response of ``actual`` to ``reference`` at given
  frequencies, by the discrete Fourier transform of both over whole periods
  (exact for a multisine; no leakage, no window);
* :func:`estimate_h1` — the H1 estimate (cross spectrum over the
  reference's spectrum, Welch averaging) with its coherence, for a recording
  that is not periodic (a swept sine, a random trajectory);
* :func:`measure` — plays a multisine on any plant (the twin, a rig) and
  returns :func:`response_at` of its measured position.

Each returns a :class:`FrequencyResponse`: frequency (Hz), magnitude (dB),
phase (deg, unwrapped) and the −3 dB bandwidth (:func:`bandwidth_hz`).

Examples
--------
A first-order low-pass with its corner at 40 Hz, sampled at 10 kHz:

>>> import numpy as np
>>> from scipy.signal import lfilter
>>> dt = 1e-4
>>> pole = np.exp(-2 * np.pi * 40 * dt)
>>> f = np.arange(5.0, 205.0, 5.0)
>>> r = multisine(f, dt=dt, period_s=0.2, periods=2, amplitude_um=5.0, offset_um=30.0)
>>> y = lfilter([1 - pole], [1, -pole], r - 30.0) + 30.0
>>> fr = response_at(r, y, dt, f, skip_s=0.2)
>>> round(fr.bandwidth_hz, -1)
40.0
"""

from __future__ import annotations

import dataclasses
import logging
import math

import numpy as np

from piezotrack.errors import ConfigError, DataError

log = logging.getLogger(__name__)

#: Magnitude drop, dB below the low-frequency gain, that defines the bandwidth.
BANDWIDTH_DROP_DB = 3.0


@dataclasses.dataclass(frozen=True)
class FrequencyResponse:
    """A measured frequency response.

    Attributes
    ----------
    frequency_hz : ndarray of shape (k,), Hz
    magnitude_db : ndarray of shape (k,), dB
        20·log10 |actual / reference|.
    phase_deg : ndarray of shape (k,), degrees
        Phase of actual relative to reference, unwrapped from the lowest frequency.
    bandwidth_hz : float
        Where the magnitude first falls :data:`BANDWIDTH_DROP_DB` below its
        value at the lowest frequency (log-frequency interpolation); NaN if
        it never does within the measured range.
    coherence : ndarray of shape (k,)
        Coherence of reference and actual (1 for :func:`response_at`, whose
        multisine lines carry no averaging; Welch's for :func:`estimate_h1`).
    method : str
        ``"multisine"`` or ``"h1"``.
    """

    frequency_hz: np.ndarray
    magnitude_db: np.ndarray
    phase_deg: np.ndarray
    bandwidth_hz: float
    coherence: np.ndarray
    method: str

    def __post_init__(self) -> None:
        for name in ("frequency_hz", "magnitude_db", "phase_deg", "coherence"):
            arr = np.array(getattr(self, name), dtype=float)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def gain(self) -> np.ndarray:
        """|actual / reference| as a ratio, shape (k,)."""
        return 10 ** (self.magnitude_db / 20)

    def table(self) -> str:
        """A Markdown table: frequency, magnitude, phase (and the bandwidth below)."""
        lines = ["| f (Hz) | magnitude (dB) | phase (deg) |", "|---:|---:|---:|"]
        lines += [
            f"| {f:g} | {m:.2f} | {p:.1f} |"
            for f, m, p in zip(self.frequency_hz, self.magnitude_db, self.phase_deg, strict=True)
        ]
        bw = "not reached" if math.isnan(self.bandwidth_hz) else f"{self.bandwidth_hz:.1f} Hz"
        lines += ["", f"-{BANDWIDTH_DROP_DB:g} dB bandwidth: {bw}"]
        return "\n".join(lines)


def bandwidth_hz(frequency_hz: np.ndarray, magnitude_db: np.ndarray, drop_db: float = BANDWIDTH_DROP_DB) -> float:
    """Where the magnitude first falls ``drop_db`` below its lowest-frequency value, Hz.

    Linear interpolation of dB against log frequency between the two
    bracketing points; NaN if the magnitude never falls that far.

    Examples
    --------
    >>> round(bandwidth_hz(np.array([1.0, 10.0, 100.0]), np.array([0.0, -1.0, -5.0])), 2)
    31.62
    """
    f = np.asarray(frequency_hz, dtype=float)
    m = np.asarray(magnitude_db, dtype=float)
    if f.ndim != 1 or f.shape != m.shape or f.size < 2:
        raise DataError(
            f"frequency_hz and magnitude_db must be 1-D of one length >= 2, got shapes {f.shape} and {m.shape}"
        )
    if np.any(np.diff(f) <= 0) or f[0] <= 0:
        raise DataError("frequency_hz must be positive and increasing")
    level = m[0] - drop_db
    below = np.flatnonzero(m < level)
    if below.size == 0:
        return float("nan")
    k = int(below[0])
    lf0, lf1 = np.log(f[k - 1]), np.log(f[k])
    frac = (m[k - 1] - level) / (m[k - 1] - m[k])
    return float(np.exp(lf0 + frac * (lf1 - lf0)))


def _result(freq: np.ndarray, h: np.ndarray, coherence: np.ndarray, method: str) -> FrequencyResponse:
    mag = 20 * np.log10(np.abs(h))
    phase = np.degrees(np.unwrap(np.angle(h)))
    return FrequencyResponse(freq, mag, phase, bandwidth_hz(freq, mag), coherence, method)


def _check_pair(reference: np.ndarray, actual: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    r = np.asarray(reference, dtype=float)
    y = np.asarray(actual, dtype=float)
    if r.ndim != 1 or r.shape != y.shape:
        raise DataError(f"reference and actual must be 1-D arrays of one length, got shapes {r.shape} and {y.shape}")
    if not (math.isfinite(dt) and dt > 0):
        raise ConfigError(f"dt must be a positive number of seconds, got {dt!r}")
    for name, arr in (("reference", r), ("actual", y)):
        bad = ~np.isfinite(arr)
        if bad.any():
            i = int(np.argmax(bad))
            raise DataError(f"{name} sample {i} is {arr[i]}; every sample must be finite")
    return r, y


def multisine(
    frequencies_hz: np.ndarray,
    *,
    dt: float,
    period_s: float,
    periods: int = 3,
    amplitude_um: float = 5.0,
    offset_um: float = 30.0,
    velocity_um_s: float = math.inf,
    acceleration_um_s2: float = math.inf,
    fade_in: bool = True,
) -> np.ndarray:
    """A periodic sum of equal-amplitude sines with Schroeder phases, µm.

    Parameters
    ----------
    frequencies_hz : array of float, Hz
        Each a whole multiple of 1 / ``period_s`` (so every period is the same).
    dt : float, s
        Sample time; ``period_s / dt`` must be a whole number.
    period_s : float, s
    periods : int
        Whole periods after the fade-in.
    amplitude_um : float, µm
        Largest excursion from ``offset_um``.
    offset_um : float, µm
    velocity_um_s, acceleration_um_s2 : float
        The signal is scaled down (never up) until its finite-difference speed
        and acceleration stay within half of these.
    fade_in : bool
        Prepend one period multiplied by a raised-cosine ramp, so the
        reference starts at ``offset_um`` at rest (skip it with
        ``skip_s = period_s`` in :func:`response_at`).

    Returns
    -------
    ndarray of shape ((periods + fade_in) · period_s / dt,), µm
    """
    f = np.asarray(frequencies_hz, dtype=float).ravel()
    n_period = period_s / dt
    if not (math.isfinite(n_period) and abs(n_period - round(n_period)) < 1e-9 * n_period and round(n_period) >= 2):
        raise ConfigError(
            f"period_s / dt must be a whole number of samples >= 2, got {period_s!r} / {dt!r} = {n_period!r}"
        )
    n_period = int(round(n_period))
    if f.size == 0 or np.any(f <= 0) or np.any(f >= 0.5 / dt):
        raise ConfigError(f"frequencies_hz must be in (0, {0.5 / dt:g}) Hz (below Nyquist), got {f.tolist()}")
    lines = f * period_s
    if np.any(np.abs(lines - np.round(lines)) > 1e-6):
        raise ConfigError(
            f"each frequency must be a whole multiple of 1 / period_s = {1 / period_s:g} Hz, got {f.tolist()}"
        )
    if int(periods) != periods or periods < 1:
        raise ConfigError(f"periods must be a whole number >= 1, got {periods!r}")
    if not (amplitude_um > 0 and math.isfinite(amplitude_um)):
        raise ConfigError(f"amplitude_um must be positive, got {amplitude_um!r}")
    k = np.arange(f.size)
    phases = -np.pi * k * (k + 1) / f.size  # Schroeder: a low crest factor
    t = np.arange(n_period * (int(periods) + int(bool(fade_in)))) * dt
    shape = np.sin(2 * np.pi * f[:, None] * t[None, :] + phases[:, None]).sum(axis=0)
    if fade_in:
        ramp = np.ones_like(t)
        ramp[:n_period] = 0.5 - 0.5 * np.cos(np.pi * np.arange(n_period) / n_period)
        shape = shape * ramp
    scale = amplitude_um / np.abs(shape).max()
    speed = np.abs(np.diff(shape)).max() / dt
    accel = np.abs(np.diff(shape, 2)).max() / dt**2 if shape.size > 2 else 0.0
    scale = min(scale, 0.5 * velocity_um_s / speed, 0.5 * acceleration_um_s2 / max(accel, 1e-300))
    if scale < amplitude_um / np.abs(shape).max():
        log.info(
            "multisine scaled to %.3g µm peak to stay within half the speed and acceleration limits",
            scale * np.abs(shape).max(),
        )
    return offset_um + scale * shape


def response_at(
    reference: np.ndarray, actual: np.ndarray, dt: float, frequencies_hz: np.ndarray, *, skip_s: float = 0.0
) -> FrequencyResponse:
    """Response of ``actual`` to ``reference`` at ``frequencies_hz``, by single-bin DFTs.

    Both are analysed over the samples after ``skip_s``, cut to the longest
    stretch that holds a whole number of periods of every frequency (for a
    multisine from :func:`multisine`, whole periods of ``period_s``), so the
    lines do not leak into each other.

    Parameters
    ----------
    reference, actual : ndarray of shape (n,), µm
    dt : float, s
    frequencies_hz : array of float, Hz
        Increasing; every one must be excited by ``reference``.
    skip_s : float, s
        Settling time left out at the start (the fade-in, the transient).

    Raises
    ------
    DataError
        For mismatched or non-finite arrays, too little data after ``skip_s``
        or a frequency the reference does not excite (its line under 1e-6 of
        the largest), naming it.
    """
    r, y = _check_pair(reference, actual, dt)
    f = np.asarray(frequencies_hz, dtype=float).ravel()
    if f.size < 2 or np.any(np.diff(f) <= 0) or f[0] <= 0 or f[-1] >= 0.5 / dt:
        raise ConfigError(
            f"frequencies_hz must be at least two increasing frequencies in (0, {0.5 / dt:g}) Hz, got {f.tolist()}"
        )
    start = int(round(skip_s / dt))
    n = r.size - start
    # the longest stretch holding whole periods of every line: whole periods of the
    # common base frequency (the frequencies' greatest common divisor, to 1e-6 Hz)
    micro = np.round(f * 1e6).astype(np.int64)
    base = float(np.gcd.reduce(micro)) / 1e6
    per = 1 / (base * dt)
    if abs(per - round(per)) > 1e-6 * per:
        raise DataError(
            f"the frequencies' common period 1/{base:g} Hz is not a whole number "
            f"of samples at dt = {dt:g} s; choose frequencies on a grid of "
            "1 / (whole number x dt)"
        )
    per = int(round(per))
    whole = n // per * per
    if whole < per:
        raise DataError(
            f"{n} samples after skip_s = {skip_s:g} s are fewer than one common "
            f"period ({per} samples, 1/{base:g} Hz); record longer"
        )
    seg = slice(start, start + whole)
    t = np.arange(whole) * dt
    basis = np.exp(-2j * np.pi * f[:, None] * t[None, :])
    rf = basis @ (r[seg] - r[seg].mean())
    yf = basis @ (y[seg] - y[seg].mean())
    weak = np.abs(rf) < 1e-6 * np.abs(rf).max()
    if weak.any():
        raise DataError(
            f"the reference does not excite {f[weak].tolist()} Hz; measure only at the frequencies it contains"
        )
    return _result(f, yf / rf, np.ones_like(f), "multisine")


def estimate_h1(
    reference: np.ndarray,
    actual: np.ndarray,
    dt: float,
    *,
    segment_s: float = 0.2,
    skip_s: float = 0.0,
    f_min_hz: float = 0.0,
    f_max_hz: float | None = None,
    min_coherence: float = 0.9,
) -> FrequencyResponse:
    """H1 estimate G_yr / G_rr (Welch, Hann windows, half overlap) of any recording.

    For a swept sine or a random trajectory (a rig recording: reference,
    actual, dt). Frequencies whose coherence is below ``min_coherence`` (too
    little excitation, too much noise) are left out.

    Parameters
    ----------
    reference, actual : ndarray of shape (n,), µm
    dt : float, s
    segment_s : float, s
        Welch segment length; the frequency resolution is 1 / segment_s.
    skip_s : float, s
    f_min_hz, f_max_hz : float, Hz
        The band kept (default up to a fifth of the sample rate).
    min_coherence : float

    Raises
    ------
    DataError
        Fewer than two segments of data, or fewer than two coherent frequencies.
    """
    from scipy.signal import csd, welch

    r, y = _check_pair(reference, actual, dt)
    start = int(round(skip_s / dt))
    r, y = r[start:] - r[start:].mean(), y[start:] - y[start:].mean()
    nperseg = int(round(segment_s / dt))
    if nperseg < 8 or r.size < 2 * nperseg:
        raise DataError(
            f"{r.size} samples after skip_s are fewer than two segments of "
            f"{nperseg} (segment_s = {segment_s:g} s); record longer or shorten "
            "segment_s"
        )
    fs = 1 / dt
    f, g_rr = welch(r, fs=fs, nperseg=nperseg)
    _, g_yy = welch(y, fs=fs, nperseg=nperseg)
    _, g_ry = csd(r, y, fs=fs, nperseg=nperseg)
    with np.errstate(divide="ignore", invalid="ignore"):
        coh = np.abs(g_ry) ** 2 / (g_rr * g_yy)
        h = g_ry / g_rr
    top = fs / 5 if f_max_hz is None else f_max_hz
    excited = g_rr > 1e-12 * g_rr.max()
    keep = (f > max(f_min_hz, 0)) & (f <= top) & excited & np.isfinite(coh) & (coh >= min_coherence)
    if keep.sum() < 2:
        raise DataError(
            f"fewer than two frequencies in ({f_min_hz:g}, {top:g}] Hz have "
            f"coherence >= {min_coherence:g}; excite the band harder or lower "
            "min_coherence"
        )
    return _result(f[keep], h[keep], coh[keep], "h1")


#: Default multisine lines for :func:`measure`, Hz (multiples of 2 Hz: a 0.5 s period),
#: dense around a PI loop's 30-50 Hz bandwidth. More lines, or lines far above the
#: bandwidth, make the speed limit scale every line down (less signal over the noise).
DEFAULT_FREQUENCIES_HZ = (2, 4, 6, 8, 10, 14, 20, 26, 30, 34, 38, 42, 46, 50, 60, 80, 100, 150)


def measure(
    plant,
    *,
    frequencies_hz: np.ndarray | tuple[float, ...] = DEFAULT_FREQUENCIES_HZ,
    period_s: float = 0.5,
    periods: int = 3,
    amplitude_um: float = 4.0,
    offset_um: float | None = None,
    signal: str = "actual",
) -> FrequencyResponse:
    """Play a multisine on ``plant`` and return the closed loop's frequency response.

    Parameters
    ----------
    plant : piezotrack.plant.Plant
        The twin, a rig driver, anything with ``dt``, ``limits`` and ``run``.
    frequencies_hz, period_s, periods, amplitude_um :
        See :func:`multisine` (scaled to stay within half the plant's declared
        speed and acceleration).
    offset_um : float, µm, optional
        Default: the middle of the plant's stroke.
    signal : str
        Which measured signal is the output (``"actual"``, the sensor;
        ``"true"`` where the plant knows it).

    Returns
    -------
    FrequencyResponse
    """
    limits = plant.limits
    lo, hi = limits.stroke_um
    offset = 0.5 * (lo + hi) if offset_um is None else float(offset_um)
    if amplitude_um >= min(offset - lo, hi - offset):
        raise ConfigError(
            f"amplitude_um = {amplitude_um:g} around {offset:g} µm leaves the "
            f"stroke [{lo:g}, {hi:g}] µm; lower it or move offset_um"
        )
    ref = multisine(
        frequencies_hz,
        dt=plant.dt,
        period_s=period_s,
        periods=periods,
        amplitude_um=amplitude_um,
        offset_um=offset,
        velocity_um_s=limits.velocity_um_s,
        acceleration_um_s2=limits.acceleration_um_s2,
    )
    run = plant.run(ref)
    if signal not in run.signals:
        raise ConfigError(f"the plant's run has no signal {signal!r}; it has {', '.join(sorted(run.signals))}")
    log.info("multisine of %d lines, %.3g s, on %s", len(frequencies_hz), ref.size * plant.dt, type(plant).__name__)
    return response_at(ref, np.asarray(run[signal]), plant.dt, frequencies_hz, skip_s=period_s)
