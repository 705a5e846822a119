"""Band-limited random trajectories: a flat spectrum up to a bandwidth, random phases.

:func:`bandlimited` is a test family (unseen trajectories up to a bandwidth)
and a training excitation (:func:`piezotrack.trajectories.excitation.bandwidth_references`).
A trajectory whose |x − offset| never exceeds A and whose spectrum ends at B
moves at most 2π·B·A µm/s and accelerates at most (2π·B)²·A µm/s²
(Bernstein's inequality; :func:`motion_bound`), what a sine of amplitude A
at B needs: the velocity and acceleration asked of a plant to track
everything up to B with amplitude A.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from piezotrack.errors import ConfigError
from piezotrack.trajectories.families import sample_times

__all__ = ["bandlimited", "motion_bound"]


def motion_bound(bandwidth_hz: float, amplitude_um: float) -> tuple[float, float]:
    """Largest |velocity| (µm/s) and |acceleration| (µm/s²) of motion within ±A up to B Hz.

    Those of the sine ``A sin(2 pi B t)``: (2πBA, (2πB)²A).

    >>> v, a = motion_bound(150.0, 5.0)
    >>> round(v), f"{a:.3g}"
    (4712, '4.44e+06')
    """
    w = 2 * math.pi * float(bandwidth_hz)
    return w * float(amplitude_um), w * w * float(amplitude_um)


def bandlimited(
    duration_s: float,
    rate_hz: float = 10000.0,
    *,
    bandwidth_hz: float = 100.0,
    low_hz: float | None = None,
    offset_um: float = 30.0,
    amplitude_um: float = 10.0,
    ramp_s: float | None = None,
    seed: int | np.random.Generator | np.random.SeedSequence | None = None,
    emphasis: Callable[[np.ndarray], np.ndarray] | None = None,
) -> np.ndarray:
    """A random trajectory with a flat spectrum from ``low_hz`` to ``bandwidth_hz``.

    Every frequency bin k / duration between ``low_hz`` and ``bandwidth_hz``
    gets the same amplitude and a random (seeded) phase; the sum is faded in
    and out over ``ramp_s`` (raised cosine, so it starts and ends at rest at
    ``offset_um``) and scaled so that its largest |x − offset| is exactly
    ``amplitude_um``.

    Parameters
    ----------
    duration_s, rate_hz : float
        Length (s) and sample rate (Hz).
    bandwidth_hz : float
        Highest frequency, Hz (below ``rate_hz / 2``).
    low_hz : float, optional
        Lowest frequency, Hz (default: 1 / duration, the lowest bin); a
        narrow band (``low_hz`` near ``bandwidth_hz``) gives a sine-like
        trajectory of slowly varying amplitude and phase.
    offset_um : float
        Centre, µm.
    amplitude_um : float
        Largest |x − offset|, µm (> 0).
    ramp_s : float, optional
        Fade-in and fade-out time, s (default: the smaller of 0.1 s and a
        quarter of the duration).
    seed : int, Generator, SeedSequence or None
        Source of the phases; the same seed gives the same trajectory.
    emphasis : callable, optional
        Gain per frequency (ndarray of Hz -> ndarray of gains >= 0) applied to
        the spectrum *after* the amplitude is set: ``amplitude_um`` is the
        peak of the flat-spectrum trajectory, which a loop of magnitude
        1 / emphasis(f) would output; the result, its reference, may peak
        higher (e.g. a training excitation that makes a closed loop *move*
        by ``amplitude_um`` above its bandwidth).

    Returns
    -------
    x : ndarray of shape (n,), µm

    Examples
    --------
    >>> x = bandlimited(1.0, 1000.0, bandwidth_hz=50.0, offset_um=30.0, amplitude_um=5.0, seed=0)
    >>> x.shape, round(float(np.abs(x - 30.0).max()), 9), float(x[0]), float(x[-1])
    ((1000,), 5.0, 30.0, 30.0)
    """
    t = sample_times(duration_s, rate_hz)
    n = t.size
    if n < 4:
        raise ConfigError(f"duration_s {duration_s!r} s at {rate_hz!r} Hz gives {n} samples; give at least 4")
    band = float(bandwidth_hz)
    if not (math.isfinite(band) and 0 < band < rate_hz / 2):
        raise ConfigError(
            f"bandwidth_hz must lie in (0, {rate_hz / 2:g}) Hz, below the Nyquist frequency of rate_hz "
            f"{rate_hz:g}; got {bandwidth_hz!r}"
        )
    low = 1.0 / duration_s if low_hz is None else float(low_hz)
    if not (math.isfinite(low) and 0 < low <= band):
        raise ConfigError(f"low_hz must lie in (0, bandwidth_hz = {band:g}] Hz, got {low_hz!r}")
    amplitude = float(amplitude_um)
    if not (math.isfinite(amplitude) and amplitude > 0):
        raise ConfigError(f"amplitude_um must be a positive number of µm, got {amplitude_um!r}")
    offset = float(offset_um)
    if not math.isfinite(offset):
        raise ConfigError(f"offset_um must be a finite number of µm, got {offset_um!r}")
    ramp = min(0.1, duration_s / 4) if ramp_s is None else float(ramp_s)
    if not (math.isfinite(ramp) and 0 <= ramp <= duration_s / 2):
        raise ConfigError(f"ramp_s must lie in [0, duration_s / 2 = {duration_s / 2:g}] s, got {ramp_s!r}")
    freqs = np.fft.rfftfreq(n, 1.0 / rate_hz)
    bins = np.flatnonzero((freqs >= low * (1 - 1e-9)) & (freqs <= band * (1 + 1e-9)))
    if bins.size == 0:  # a band narrower than one bin: the nearest bin inside (0, band]
        k = int(np.clip(round(band * n / rate_hz), 1, freqs.size - 1))
        bins = np.array([k])
    rng = np.random.default_rng(seed)
    spectrum = np.zeros(freqs.size, dtype=complex)
    spectrum[bins] = np.exp(1j * rng.uniform(0.0, 2 * np.pi, bins.size))
    k = int(round(ramp * rate_hz))
    fade = 0.5 - 0.5 * np.cos(np.pi * np.arange(k) / k) if k > 0 else np.empty(0)

    def faded(spec: np.ndarray) -> np.ndarray:
        x = np.fft.irfft(spec, n)
        if k > 0:
            x[:k] *= fade
            x[n - k :] *= fade[::-1]
        return x

    s = faded(spectrum)
    peak = np.abs(s).max()
    if not peak > 0:
        raise ConfigError("the band-limited trajectory is constant; widen the band or lengthen it")
    if emphasis is not None:
        gain = np.asarray(emphasis(freqs[bins]), dtype=float)
        if gain.shape != bins.shape or not np.all(np.isfinite(gain) & (gain >= 0)):
            raise ConfigError(
                f"emphasis must map frequencies (Hz) to as many finite gains >= 0; got shape "
                f"{gain.shape} for {bins.size} frequencies"
            )
        spectrum[bins] *= gain
        s = faded(spectrum)
    return offset + amplitude * s / peak
