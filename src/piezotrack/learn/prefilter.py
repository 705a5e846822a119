"""The input filter: one low-pass for the measured positions in training and the desired trajectory at run time.

The network learns from measured positions y that were low-passed before
decimation; at run time the desired trajectory yd goes in where y went, so
it must go through the same filter, and so must the desired trajectory the
correction is added to (the network learned yr − F(y), so the reference is
F(yd) + c). A noisy or quantised desired trajectory then gives a smooth
reference.

The filter is a symmetric FIR at the loop rate (odd length 2H + 1, zero
delay when centred): the impulse response of the zero-phase second-order
Butterworth low-pass (``sosfiltfilt``) that training used before, truncated
where the part left out holds less than :data:`TAIL_SHARE` of its absolute
sum, then given back the full response's sum (a DC gain of 1) and second
moment by a small smooth correction, so that its passband is as flat as the
Butterworth's (:func:`design`; plain truncation left a 1.4e-4 gain bump at
8 Hz beside a 125 Hz corner, which raised the twin's true error at 50 rad/s
by 5 %). A streaming compensator and the generated C evaluate it
sample by sample with H more loop samples of preview; offline, the same taps
run over the whole trajectory, padded at each end by its first and last
sample (at rest before and after, as the feature window is). Measured on the
10 kHz twin with its 125 Hz corner: 249 taps, H = 124 samples (12.4 ms); at
100 Hz with a 25 Hz corner: 15 taps, H = 7 samples (70 ms). Its response is
within 4e-3 of the Butterworth's at every frequency (1.9e-5 below 1 at 8 Hz,
where the Butterworth's is 1.7e-5), so the twin trains on nearly the same
inputs as before.

The taps (:attr:`~piezotrack.learn.features.FeatureSpec.input_filter`)
travel with the model file, so a compensator never recomputes them.

Model files made before this filter (their features hold no taps; their
``meta["input_filter_hz"]`` names a zero-phase Butterworth corner) still
load. Offline compensation applies their Butterworth (``sosfiltfilt``, the
filter they were trained with) to the desired trajectory;
:func:`check_streamable` refuses them for the streaming compensator, the
generated C and ONNX export, with a one-line request to retrain, because a
zero-phase IIR filter cannot run sample by sample.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import signal

from piezotrack.errors import ConfigError

__all__ = ["TAIL_SHARE", "MAX_TAPS", "apply_fir", "butterworth_zero_phase", "design", "half_length"]

#: Share of the zero-phase Butterworth's impulse response (sum of |h|) the FIR leaves out.
TAIL_SHARE = 1e-3
#: Most taps an input filter may have (a corner of 1/2000 of the loop rate needs about 8000).
MAX_TAPS = 20_001
#: Order of the Butterworth prototype (the one ``low_pass`` used in training since the start).
ORDER = 2


def design(corner_hz: float, loop_rate_hz: float) -> tuple[float, ...]:
    """The taps of the input filter for a corner (Hz) at a loop rate (Hz).

    Deterministic: the same corner and rate give the same taps. The taps are
    symmetric (``taps == taps[::-1]`` exactly), of odd length, sum to 1 within
    rounding, and peak in the middle.

    Examples
    --------
    >>> taps = design(125.0, 10_000.0)
    >>> len(taps), taps == taps[::-1], round(sum(taps), 12)
    (249, True, 1.0)
    >>> len(design(25.0, 100.0))
    15
    """
    fs = float(loop_rate_hz)
    fc = float(corner_hz)
    if not (math.isfinite(fs) and fs > 0):
        raise ConfigError(f"the loop rate must be a positive number of Hz, got {loop_rate_hz!r}")
    if not (math.isfinite(fc) and 0 < fc < fs / 2):
        raise ConfigError(
            f"input filter corner must be in (0, {fs / 2:g}) Hz (below the loop rate's Nyquist frequency), "
            f"got {corner_hz!r}"
        )
    # the causal response decays with time constant 1 / (zeta * 2 pi fc), zeta = 1/sqrt(2);
    # 40 time constants leave it below 1e-17 of its peak
    tau = fs / (2 * math.pi * fc / math.sqrt(2))
    n = int(math.ceil(40 * tau)) + 16
    if 2 * n + 1 > 50 * MAX_TAPS:
        raise ConfigError(
            f"an input filter corner of {fc:g} Hz at a loop rate of {fs:g} Hz needs too long a filter; "
            f"give a corner of at least {fs / 2000:g} Hz"
        )
    impulse = np.zeros(2 * n + 1)
    impulse[n] = 1.0
    sos = signal.butter(ORDER, fc, fs=fs, output="sos")
    h = signal.sosfiltfilt(sos, impulse, padtype=None)
    h = 0.5 * (h + h[::-1])  # exactly symmetric
    side = np.abs(h[n + 1 :])
    total = abs(h[n]) + 2 * side.sum()
    beyond = 2 * (side.sum() - np.cumsum(side))  # left out when keeping lags 1 .. k + 1
    half = int(np.argmax(beyond <= TAIL_SHARE * total)) + 1
    taps = h[n - half : n + half + 1]
    # Truncation leaves a passband bump (1.4e-4 at 8 Hz beside a 125 Hz corner at 10 kHz, where the
    # Butterworth droops by 1.7e-5): a small, smooth correction (a + b k^2) * Hann(k) gives the taps
    # back the full response's sum (1) and second moment, so the response stays flat to O(f^4) as the
    # Butterworth's (1.9e-5 at 8 Hz).
    k = np.arange(-half, half + 1, dtype=float)
    window = np.hanning(taps.size + 2)[1:-1]
    lags = np.arange(-n, n + 1, dtype=float)
    moments = np.array([[window.sum(), (window * k**2).sum()], [(window * k**2).sum(), (window * k**4).sum()]])
    missing = np.array([1.0 - taps.sum(), (h * lags**2).sum() / h.sum() - (taps * k**2).sum()])
    a, b = np.linalg.solve(moments, missing)
    taps = taps + (a + b * k**2) * window
    taps = taps / taps.sum()
    taps = 0.5 * (taps + taps[::-1])
    if taps.size > MAX_TAPS:
        raise ConfigError(
            f"an input filter corner of {fc:g} Hz at a loop rate of {fs:g} Hz needs {taps.size} taps, more than "
            f"{MAX_TAPS}; give a corner of at least {fc * taps.size / MAX_TAPS:.3g} Hz (a higher model rate)"
        )
    return tuple(float(t) for t in taps)


def half_length(taps: tuple[float, ...] | np.ndarray) -> int:
    """H of a filter of 2H + 1 taps (0 for none): the loop samples it looks ahead and back.

    >>> half_length(()), half_length((0.25, 0.5, 0.25))
    (0, 1)
    """
    return (len(taps) - 1) // 2 if len(taps) else 0


def apply_fir(y: np.ndarray, taps: tuple[float, ...] | np.ndarray) -> np.ndarray:
    """The input filter over positions ``y`` (..., n), padded with the first and last sample.

    Sample k is ``sum_i taps[i] * y(k - H + i)`` with y(k < 0) = y(0) and
    y(k ≥ n) = y(n − 1), the trajectory at rest before and after. No taps:
    ``y`` as floats, unchanged.

    >>> apply_fir(np.array([0.0, 0.0, 4.0, 4.0]), (0.25, 0.5, 0.25)).tolist()
    [0.0, 1.0, 3.0, 4.0]
    """
    y = np.asarray(y, dtype=float)
    h = half_length(taps)
    if h == 0:
        return y
    w = np.asarray(taps, dtype=float)
    pad = [(0, 0)] * (y.ndim - 1) + [(h, h)]
    yp = np.pad(y, pad, mode="edge")
    flat = yp.reshape(-1, yp.shape[-1])
    out = np.stack([np.convolve(row, w[::-1], mode="valid") for row in flat])
    return out.reshape(y.shape)


def butterworth_zero_phase(y: np.ndarray, dt: float, corner_hz: float) -> np.ndarray:
    """The zero-phase Butterworth (order 2, ``sosfiltfilt``) of old model files, axis -1."""
    nyquist = 0.5 / dt
    if not 0 < corner_hz < nyquist:
        raise ConfigError(f"input filter corner must be in (0, {nyquist:g}) Hz, got {corner_hz}")
    sos = signal.butter(ORDER, corner_hz, fs=1.0 / dt, output="sos")
    return signal.sosfiltfilt(sos, np.asarray(y, dtype=float), axis=-1)
