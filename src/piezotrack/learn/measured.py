"""Measured signals as they come from a sensor: noise is expected, glitches are found and reported.

A *glitch* is an isolated sample far from its neighbours (a dropped bit, an
ADC spike, a cable knock): further from the median of the samples around it
than :data:`GLITCH_FACTOR` times the 99th percentile of all samples'
distances from it. Smooth motion, however fast, stays close to that running
median, and so does sensor noise, white or filtered: on the twin's
recordings the largest distance was at most 1.9 times the 99.9th percentile.

Examples
--------
>>> import numpy as np
>>> rng = np.random.default_rng(0)
>>> y = 30 + 20 * np.sin(np.linspace(0, 6, 5000)) + rng.normal(0, 0.05, 5000)
>>> y[1234] += 3.0
>>> find_glitches(y).tolist()
[1234]
>>> fixed, where = repair_glitches(y)
>>> where.tolist(), bool(abs(fixed[1234] - y[1233]) < 0.5)
([1234], True)
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

#: Samples in the running median a sample is compared with.
MEDIAN_WIDTH = 7
#: How many times the 99th percentile of the distances from the running median make a glitch
#: (about 20 sigma of white noise).
GLITCH_FACTOR = 8.0
#: The smallest departure that counts as a glitch, as a fraction of the signal's span (for noise-free signals).
GLITCH_FLOOR_FRACTION = 1e-4


def _residual(y: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    median = ndimage.median_filter(y, size=MEDIAN_WIDTH, mode="nearest")
    r = y - median
    typical = float(np.percentile(np.abs(r), 99.0))
    threshold = max(GLITCH_FACTOR * typical, GLITCH_FLOOR_FRACTION * float(np.ptp(y)), 1e-9)
    return median, r, threshold


def find_glitches(y: np.ndarray) -> np.ndarray:
    """Indices of the glitches of a measured signal (1-D), in order.

    Parameters
    ----------
    y : ndarray of shape (n,)
        A measured signal, e.g. positions in µm, sampled uniformly.

    Returns
    -------
    ndarray of int
        The samples further from their running median than the threshold (see the module notes).
    """
    y = np.asarray(y, dtype=float)
    if y.ndim != 1 or y.size < MEDIAN_WIDTH:
        return np.zeros(0, dtype=int)
    _, r, threshold = _residual(y)
    return np.flatnonzero(np.abs(r) > threshold)


def repair_glitches(y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The signal with each glitch replaced by its running median, and where the glitches were."""
    y = np.asarray(y, dtype=float)
    where = find_glitches(y)
    if where.size == 0:
        return y, where
    median, _, _ = _residual(y)
    fixed = y.copy()
    fixed[where] = median[where]
    return fixed, where


def describe_glitches(y: np.ndarray, where: np.ndarray, dt: float, *, limit: int = 5) -> str:
    """One sentence naming the glitches by sample and time (the first ``limit``)."""
    median, _, threshold = _residual(np.asarray(y, dtype=float))
    shown = ", ".join(f"sample {k} (t = {k * dt:.4g} s, {y[k] - median[k]:+.3g})" for k in where[:limit])
    more = f" and {where.size - limit} more" if where.size > limit else ""
    return f"{where.size} glitch(es), beyond {threshold:.3g} of the running median: {shown}{more}"
