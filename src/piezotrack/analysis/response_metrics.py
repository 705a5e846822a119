"""Response metrics of a closed (or open) loop: hysteresis loop width, settling and recovery time.

Plain functions of sampled signals (numpy arrays), for any plant's runs:

* :func:`loop_width` — the largest vertical width of a hysteresis loop ``y(u)``;
* :func:`settling_time` — when a step response stays within a band of its target;
* :func:`recovery_time` — when a disturbance's deviation is back within a band to stay.

The tracking errors of Eq. 19 and the repeatability figures are in
:mod:`piezotrack.analysis.metrics`.
"""

from __future__ import annotations

import math

import numpy as np

from piezotrack.errors import DataError

__all__ = ["loop_width", "recovery_time", "settling_time"]


def loop_width(u: np.ndarray, y: np.ndarray, *, grid: int = 400, trim: float = 0.02) -> tuple[float, float]:
    """Largest vertical width of a hysteresis loop ``y(u)`` and where it is.

    The samples where ``u`` rises form one branch, those where it falls the
    other; both are interpolated onto a common grid of ``u`` (leaving out
    ``trim`` of the range at each end, where the branches meet at the turning
    points) and the largest ``|y_falling - y_rising|`` is returned.

    Parameters
    ----------
    u : ndarray of shape (n,)
        The loop's input over (at least) one cycle (V, or µm).
    y : ndarray of shape (n,)
        Its output, µm.
    grid : int
        Points of the common grid.
    trim : float
        Fraction of the input range left out at each end.

    Returns
    -------
    width : float
        Same unit as ``y``.
    at : float
        The input at which the width is largest.

    Examples
    --------
    >>> t = np.linspace(0, 2 * np.pi, 2001)
    >>> w, at = loop_width(np.sin(t), np.sin(t - 0.1))  # an ellipse
    >>> round(w, 4), round(abs(at), 2)
    (0.1997, 0.0)
    """
    u, y = np.asarray(u, dtype=float), np.asarray(y, dtype=float)
    if u.shape != y.shape or u.ndim != 1 or u.size < 4:
        raise DataError(f"u and y must be 1-D of the same length >= 4, got {u.shape}, {y.shape}")
    du = np.gradient(u)
    lo, hi = float(u.min()), float(u.max())
    if not hi > lo:
        raise DataError("the loop's input does not vary; a loop needs a rising and a falling part")
    pad = trim * (hi - lo)
    at = np.linspace(lo + pad, hi - pad, grid)
    branches = []
    for mask in (du > 0, du < 0):
        if np.count_nonzero(mask) < 2:
            raise DataError("the loop needs samples where its input rises and where it falls")
        order = np.argsort(u[mask], kind="stable")
        branches.append(np.interp(at, u[mask][order], y[mask][order]))
    gap = np.abs(branches[1] - branches[0])
    k = int(np.argmax(gap))
    return float(gap[k]), float(at[k])


def settling_time(time_s: np.ndarray, y: np.ndarray, *, t_step: float, target: float, band: float) -> float:
    """Time from ``t_step`` after which ``y`` stays within ``target ± band``.

    Returns 0 if ``y`` never leaves the band after the step, and ``inf`` if it
    is still outside at the last sample.

    Examples
    --------
    >>> t = np.arange(100) * 1e-3
    >>> y = np.where(t < 0.01, 0.0, 1 - np.exp(-(t - 0.01) / 0.005))
    >>> round(settling_time(t, y, t_step=0.01, target=1.0, band=0.02), 3)  # ~ 4 time constants
    0.02
    """
    time_s, y = np.asarray(time_s, float), np.asarray(y, float)
    after = time_s >= t_step
    outside = np.nonzero(after & (np.abs(y - target) > band))[0]
    if outside.size == 0:
        return 0.0
    last = int(outside[-1])
    if last == y.size - 1:
        return math.inf
    return float(time_s[last + 1] - t_step)


def recovery_time(time_s: np.ndarray, deviation: np.ndarray, *, t_onset: float, band: float, hold_s: float) -> float:
    """Time from ``t_onset`` until ``|deviation|`` is back within ``band`` to stay.

    After the largest ``|deviation|`` following the onset, the first sample
    from which ``|deviation| <= band`` holds for at least ``hold_s`` marks the
    recovery; ``inf`` if there is none.

    Examples
    --------
    >>> t = np.arange(1000) * 1e-4
    >>> d = np.where(t < 0.01, 0.0, np.exp(-(t - 0.01) / 0.002))
    >>> round(recovery_time(t, d, t_onset=0.01, band=0.05, hold_s=0.005), 4)  # 2 ms * ln 20
    0.006
    """
    time_s, dev = np.asarray(time_s, float), np.abs(np.asarray(deviation, float))
    start = int(np.searchsorted(time_s, t_onset))
    if start >= dev.size:
        return math.inf
    peak = start + int(np.argmax(dev[start:]))
    dt = float(np.median(np.diff(time_s)))
    hold = max(1, int(round(hold_s / dt)))
    inside = (dev[peak:] <= band).astype(np.int64)
    if inside.size < hold:
        return math.inf
    # windows[k]: in-band samples among the hold samples from peak + k on
    windows = np.convolve(inside, np.ones(hold, dtype=np.int64), mode="valid")
    ok = np.nonzero(windows == hold)[0]
    if ok.size == 0:
        return math.inf
    return float(time_s[peak + int(ok[0])] - t_onset)
