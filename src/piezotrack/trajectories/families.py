"""Test trajectory families: sines, rounded triangles, multisines, chirps, steps.

Each family is a plain function ``family(duration_s, rate_hz, *, ...)`` that
returns the desired position as an ndarray of shape ``(n,)`` in µm, sampled at
``t = k / rate_hz`` for ``k = 0 .. n - 1`` with ``n = round(duration_s * rate_hz)``
(see :func:`sample_times`). Settings after ``rate_hz`` are keyword-only so a
config file can name them. The families do not clip to the actuator stroke;
their defaults stay inside 0–60 µm, and the smoothed ones (triangle, steps)
round corners inwards, so they never leave the range their levels span.

Smoothing is done in closed form (a Gaussian kernel of standard deviation
``smoothing_s``), not by filtering, so velocity and acceleration are finite,
continuous and exact, and there is no filter transient at the ends.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence

import numpy as np
from scipy import signal as _signal
from scipy import special

from piezotrack.errors import ConfigError

__all__ = ["chirp", "from_file", "multisine", "sample_times", "sine", "steps", "triangle"]

_SQRT2 = math.sqrt(2.0)


def _positive(name: str, value: float) -> float:
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise ConfigError(f"{name} must be a positive finite number, got {value!r}")
    return value


def _finite(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise ConfigError(f"{name} must be a finite number, got {value!r}")
    return value


def sample_times(duration_s: float, rate_hz: float) -> np.ndarray:
    """Sample times of a trajectory, s.

    Parameters
    ----------
    duration_s : float
        Length, s; must give at least two samples.
    rate_hz : float
        Sample rate, Hz.

    Returns
    -------
    t : ndarray of shape (n,), s
        ``k / rate_hz`` for ``k = 0 .. n - 1``, ``n = round(duration_s * rate_hz)``.

    Examples
    --------
    >>> sample_times(0.0005, 10000.0)
    array([0.    , 0.0001, 0.0002, 0.0003, 0.0004])
    """
    duration_s = _positive("duration_s", duration_s)
    rate_hz = _positive("rate_hz", rate_hz)
    n = int(round(duration_s * rate_hz))
    if n < 2:
        raise ConfigError(f"duration_s={duration_s} at rate_hz={rate_hz} gives {n} samples; need at least 2")
    return np.arange(n) / rate_hz


def sine(
    duration_s: float,
    rate_hz: float = 10000.0,
    *,
    offset_um: float = 30.0,
    amplitude_um: float = 30.0,
    omega_rad_s: float = 5.0,
    phase_rad: float = 0.0,
) -> np.ndarray:
    """The paper's sine test trajectory ``c + a sin(w t + phase)``.

    Parameters
    ----------
    duration_s, rate_hz : float
        Length (s) and sample rate (Hz).
    offset_um : float
        Centre ``c``, µm.
    amplitude_um : float
        Amplitude ``a``, µm (the defaults span the whole 0–60 µm stroke).
    omega_rad_s : float
        Angular frequency ``w``, rad/s (the paper tests 5, 15, 30 and 50).
    phase_rad : float
        Phase at ``t = 0``, rad; ``-pi/2`` starts at the bottom at rest.

    Returns
    -------
    x : ndarray of shape (n,), µm

    Examples
    --------
    >>> x = sine(1.0, 1000.0, omega_rad_s=2 * np.pi)
    >>> float(x[0]), float(x[250]), float(x[750])
    (30.0, 60.0, 0.0)
    """
    t = sample_times(duration_s, rate_hz)
    offset_um = _finite("offset_um", offset_um)
    amplitude_um = _finite("amplitude_um", amplitude_um)
    omega_rad_s = _finite("omega_rad_s", omega_rad_s)
    phase_rad = _finite("phase_rad", phase_rad)
    return offset_um + amplitude_um * np.sin(omega_rad_s * t + phase_rad)


def _smooth_abs(u: np.ndarray, sigma: float) -> np.ndarray:
    """``|u|`` convolved with a Gaussian of standard deviation ``sigma``."""
    if sigma == 0:
        return np.abs(u)
    z = u / (sigma * _SQRT2)
    return u * special.erf(z) + sigma * math.sqrt(2.0 / math.pi) * np.exp(-(z**2))


def _smooth_step(u: np.ndarray, sigma: float) -> np.ndarray:
    """The unit step convolved with a Gaussian of standard deviation ``sigma``."""
    if sigma == 0:
        return (u >= 0).astype(float)
    return 0.5 * (1.0 + special.erf(u / (sigma * _SQRT2)))


def triangle(
    duration_s: float,
    rate_hz: float = 10000.0,
    *,
    offset_um: float = 30.0,
    amplitude_um: float = 25.0,
    period_s: float = 1.0,
    smoothing_s: float = 0.01,
) -> np.ndarray:
    """A raster scan: a triangle wave with Gaussian-rounded corners.

    The sharp triangle starts at its bottom ``offset - amplitude`` at ``t = 0``,
    rises at constant speed ``4 amplitude / period`` to ``offset + amplitude``
    at ``period / 2`` and falls back. It is convolved (in closed form) with a
    Gaussian of standard deviation ``smoothing_s``: the ramps keep their speed,
    each corner is rounded inwards by ``speed * smoothing_s * sqrt(2/pi)``, and
    the acceleration is a Gaussian pulse of peak
    ``2 speed / (smoothing_s sqrt(2 pi))`` at each corner. The wave is treated
    as periodic, so it starts at rest at the rounded bottom.

    Parameters
    ----------
    duration_s, rate_hz : float
        Length (s) and sample rate (Hz).
    offset_um : float
        Centre of the sharp triangle, µm.
    amplitude_um : float
        Half its peak-to-peak range, µm (> 0).
    period_s : float
        Period, s (> 0).
    smoothing_s : float
        Standard deviation of the rounding kernel, s; 0 gives sharp corners.
        At most ``period_s / 10``.

    Returns
    -------
    x : ndarray of shape (n,), µm
        Within ``offset ± amplitude``.

    Examples
    --------
    >>> x = triangle(2.0, 1000.0, offset_um=30.0, amplitude_um=20.0, period_s=1.0,
    ...              smoothing_s=0.0)
    >>> float(x[0]), float(x[250]), float(x[500]), float(x[1000])
    (10.0, 30.0, 50.0, 10.0)
    """
    t = sample_times(duration_s, rate_hz)
    offset_um = _finite("offset_um", offset_um)
    amplitude_um = _positive("amplitude_um", amplitude_um)
    period_s = _positive("period_s", period_s)
    sigma = float(smoothing_s)
    if not (math.isfinite(sigma) and 0 <= sigma <= period_s / 10):
        raise ConfigError(f"smoothing_s must lie in [0, period_s/10] = [0, {period_s / 10:g}] s, got {sigma!r}")
    half = period_s / 2
    slope = 2 * amplitude_um / half
    low = offset_um - amplitude_um
    # Corners at c_j = j * half: bottoms (slope change +2*slope) for even j, tops for odd j.
    phase = t / half
    frac = phase - np.floor(phase)
    rising = (np.floor(phase).astype(np.int64) % 2) == 0
    sharp = low + np.where(rising, frac, 1.0 - frac) * 2 * amplitude_um
    if sigma == 0:
        return sharp
    # Gaussian convolution of a piecewise-linear function: add, for each corner,
    # (slope change / 2) * (smooth|u| - |u|). Corners farther than one period
    # contribute below 1e-20 of the amplitude for sigma <= period/10.
    j0 = np.floor(phase).astype(np.int64)
    js = j0[:, None] + np.arange(-2, 4)[None, :]
    u = t[:, None] - js * half
    sign = np.where(js % 2 == 0, 1.0, -1.0)
    correction = sign * slope * (_smooth_abs(u, sigma) - np.abs(u))
    return sharp + correction.sum(axis=1)


def multisine(
    duration_s: float,
    rate_hz: float = 10000.0,
    *,
    frequencies_hz: Sequence[float] = (0.5, 1.0, 2.0, 5.0, 10.0),
    amplitudes: Sequence[float] | None = None,
    offset_um: float = 30.0,
    amplitude_um: float = 25.0,
    seed: int | np.random.Generator | None = None,
) -> np.ndarray:
    """A sum of sines with random phases, scaled onto ``offset ± amplitude``.

    ``s(t) = sum_i A_i sin(2 pi f_i t + phi_i)`` with ``phi_i`` uniform in
    ``[0, 2 pi)`` (seeded), then mapped affinely so that its minimum is
    ``offset - amplitude`` and its maximum ``offset + amplitude`` exactly.

    Parameters
    ----------
    duration_s, rate_hz : float
        Length (s) and sample rate (Hz).
    frequencies_hz : sequence of float
        The component frequencies, Hz (> 0, below ``rate_hz / 2``).
    amplitudes : sequence of float, optional
        Relative weights ``A_i`` (same length); equal weights by default.
    offset_um : float
        Centre of the range, µm.
    amplitude_um : float
        Half the range, µm (> 0).
    seed : int, numpy Generator or None
        Source of the phases; the same seed gives the same trajectory.

    Returns
    -------
    x : ndarray of shape (n,), µm

    Examples
    --------
    >>> x = multisine(2.0, 1000.0, frequencies_hz=(1.0, 3.0), seed=0)
    >>> round(float(x.min()), 9), round(float(x.max()), 9)
    (5.0, 55.0)
    """
    t = sample_times(duration_s, rate_hz)
    freqs = np.asarray(frequencies_hz, dtype=float).reshape(-1)
    if freqs.size == 0 or not np.all(np.isfinite(freqs)) or np.any(freqs <= 0):
        raise ConfigError(f"frequencies_hz must be positive finite numbers, got {frequencies_hz!r}")
    if np.any(freqs >= rate_hz / 2):
        raise ConfigError(
            f"frequencies_hz must stay below the Nyquist frequency {rate_hz / 2:g} Hz, got max {freqs.max():g}"
        )
    if amplitudes is None:
        amps = np.ones_like(freqs)
    else:
        amps = np.asarray(amplitudes, dtype=float).reshape(-1)
        if amps.shape != freqs.shape or not np.all(np.isfinite(amps)) or np.any(amps < 0):
            raise ConfigError(
                f"amplitudes must be {freqs.size} non-negative numbers (one per frequency), got {amplitudes!r}"
            )
    offset_um = _finite("offset_um", offset_um)
    amplitude_um = _positive("amplitude_um", amplitude_um)
    phases = np.random.default_rng(seed).uniform(0.0, 2 * np.pi, freqs.size)
    s = np.sin(2 * np.pi * t[:, None] * freqs[None, :] + phases[None, :]) @ amps
    span = s.max() - s.min()
    if span <= 0:
        raise ConfigError("the multisine is constant; give at least one non-zero amplitude")
    return offset_um - amplitude_um + 2 * amplitude_um * (s - s.min()) / span


def chirp(
    duration_s: float,
    rate_hz: float = 10000.0,
    *,
    offset_um: float = 30.0,
    amplitude_um: float = 20.0,
    f0_hz: float = 0.5,
    f1_hz: float = 10.0,
    method: str = "linear",
) -> np.ndarray:
    """A frequency sweep ``offset + amplitude sin(phase(t))`` from ``f0`` to ``f1``.

    The instantaneous frequency goes from ``f0_hz`` at ``t = 0`` to ``f1_hz``
    at ``t = duration_s`` (:func:`scipy.signal.chirp`); the sweep starts at
    ``offset`` moving upwards.

    Parameters
    ----------
    duration_s, rate_hz : float
        Length (s) and sample rate (Hz).
    offset_um : float
        Centre, µm.
    amplitude_um : float
        Amplitude, µm.
    f0_hz, f1_hz : float
        Start and end frequency, Hz (> 0, below ``rate_hz / 2``).
    method : {"linear", "logarithmic", "quadratic", "hyperbolic"}
        How the frequency moves between them.

    Returns
    -------
    x : ndarray of shape (n,), µm

    Examples
    --------
    >>> x = chirp(1.0, 1000.0, f0_hz=1.0, f1_hz=5.0)
    >>> float(x[0]), bool(x.max() <= 50.0), bool(x.min() >= 10.0)
    (30.0, True, True)
    """
    t = sample_times(duration_s, rate_hz)
    f0 = _positive("f0_hz", f0_hz)
    f1 = _positive("f1_hz", f1_hz)
    if max(f0, f1) >= rate_hz / 2:
        raise ConfigError(f"f0_hz and f1_hz must stay below {rate_hz / 2:g} Hz (Nyquist)")
    methods = ("linear", "logarithmic", "quadratic", "hyperbolic")
    if method not in methods:
        raise ConfigError(f"method must be one of {', '.join(methods)}; got {method!r}")
    offset_um = _finite("offset_um", offset_um)
    amplitude_um = _finite("amplitude_um", amplitude_um)
    # phi=-90 degrees turns scipy's cosine into a sine.
    wave = _signal.chirp(t, f0=f0, t1=float(duration_s), f1=f1, method=method, phi=-90.0)
    wave[0] = 0.0  # exactly sin(0); scipy leaves a ~1e-17 residue
    return offset_um + amplitude_um * wave


def steps(
    duration_s: float,
    rate_hz: float = 10000.0,
    *,
    levels_um: Sequence[float] | None = None,
    dwell_s: float = 0.5,
    low_um: float = 5.0,
    high_um: float = 55.0,
    smoothing_s: float = 0.005,
    seed: int | np.random.Generator | None = None,
) -> np.ndarray:
    """Steps between levels, each held ``dwell_s``, with Gaussian-smoothed edges.

    Level ``j`` is commanded from ``t = j * dwell_s``; each jump is a unit step
    convolved with a Gaussian of standard deviation ``smoothing_s`` (an error
    function edge, centred on the switching time), so the velocity and
    acceleration are finite: a jump of ``h`` peaks at
    ``h / (smoothing_s sqrt(2 pi))`` µm/s. The trajectory starts at rest on the
    first level.

    Parameters
    ----------
    duration_s, rate_hz : float
        Length (s) and sample rate (Hz).
    levels_um : sequence of float, optional
        The levels, µm, used in turn (cycled if the duration needs more).
        By default, random levels uniform in ``[low_um, high_um]`` (seeded).
    dwell_s : float
        Time on each level, s (> 0).
    low_um, high_um : float
        Range of the random levels, µm (ignored when ``levels_um`` is given).
    smoothing_s : float
        Standard deviation of the edge, s; 0 gives sharp steps. At most
        ``dwell_s / 10``, so every level is reached to within 1e-20 of the jump.
    seed : int, numpy Generator or None
        Source of the random levels.

    Returns
    -------
    x : ndarray of shape (n,), µm

    Examples
    --------
    >>> x = steps(2.0, 1000.0, levels_um=(10.0, 40.0), dwell_s=0.5, smoothing_s=0.01)
    >>> [round(float(v), 9) for v in x[[250, 500, 750, 1250]]]
    [10.0, 25.0, 40.0, 10.0]
    """
    t = sample_times(duration_s, rate_hz)
    dwell_s = _positive("dwell_s", dwell_s)
    sigma = float(smoothing_s)
    if not (math.isfinite(sigma) and 0 <= sigma <= dwell_s / 10):
        raise ConfigError(f"smoothing_s must lie in [0, dwell_s/10] = [0, {dwell_s / 10:g}] s, got {sigma!r}")
    n_levels = int(math.floor(t[-1] / dwell_s)) + 2  # one spare for the look-ahead
    if levels_um is None:
        low_um, high_um = _finite("low_um", low_um), _finite("high_um", high_um)
        if not low_um < high_um:
            raise ConfigError(f"need low_um < high_um, got {low_um} and {high_um}")
        levels = np.random.default_rng(seed).uniform(low_um, high_um, n_levels)
    else:
        given = np.asarray(levels_um, dtype=float).reshape(-1)
        if given.size == 0 or not np.all(np.isfinite(given)):
            raise ConfigError(f"levels_um must be finite numbers, got {levels_um!r}")
        levels = given[np.arange(n_levels) % given.size]
    # On segment j (j*dwell <= t < (j+1)*dwell) only the edges at j*dwell (behind)
    # and (j+1)*dwell (ahead) matter; earlier edges are complete, later not begun.
    j = np.minimum(np.floor(t / dwell_s).astype(np.int64), n_levels - 2)
    before = levels[np.maximum(j - 1, 0)]
    jump_behind = np.where(j > 0, levels[j] - before, 0.0)
    jump_ahead = levels[j + 1] - levels[j]
    return (
        before
        + jump_behind * _smooth_step(t - j * dwell_s, sigma)
        + jump_ahead * _smooth_step(t - (j + 1) * dwell_s, sigma)
    )


def from_file(
    path: str | os.PathLike,
    rate_hz: float | None = None,
    *,
    duration_s: float | None = None,
    mapping: dict[str, str] | None = None,
    rate_tol: float = 1e-3,
) -> np.ndarray:
    """The desired trajectory stored in a data file (CSV, .mat, .npz).

    Reads through :func:`piezotrack.io.read_trajectory` with
    ``required=("desired",)``, so the file's format, column names and the
    ``mapping`` of its own names onto piezotrack's are those of
    :mod:`piezotrack.io`.

    Parameters
    ----------
    path : str or path-like
        The file.
    rate_hz : float, optional
        The sample rate the caller expects, Hz; a file sampled otherwise
        (beyond ``rate_tol``, relative) is an error raised by the reader.
    duration_s : float, optional
        Keep only the first ``round(duration_s * rate)`` samples; a shorter
        file is a :class:`~piezotrack.errors.ConfigError`.
    mapping : dict of str to str, optional
        Passed to the reader (file column names to signal names).
    rate_tol : float
        Relative tolerance on the sample rate.

    Returns
    -------
    x : ndarray of shape (n,), µm
        The ``desired`` signal (a writable copy).
    """
    from piezotrack.io import read_trajectory  # lazy: io sits above this module

    tr = read_trajectory(path, mapping=mapping, expected_rate_hz=rate_hz, rate_tol=rate_tol, required=("desired",))
    x = np.array(tr["desired"], dtype=float)
    if duration_s is not None:
        n = int(round(_positive("duration_s", duration_s) * tr.rate_hz))
        if n > x.size:
            raise ConfigError(
                f"{os.fspath(path)} holds {x.size / tr.rate_hz:g} s of desired trajectory; "
                f"asked for duration_s={duration_s}"
            )
        x = x[:n]
    return x
