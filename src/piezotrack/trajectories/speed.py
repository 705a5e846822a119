"""Choosing a NURBS spec by the speed its trajectories reach.

Steps 1–4 of :mod:`piezotrack.trajectories.nurbs` commute with a change of
time scale: dividing ``spacing_s`` by ``k`` and multiplying ``filter_hz`` by
``k`` gives trajectories ``x(k t)`` with the same statistics, velocity times
``k`` and acceleration times ``k**2``. :func:`velocity_reached` measures the
``|v|`` a spec reaches; :func:`spec_for_velocity` returns the spec whose 99th
percentile of ``|v|`` (after the limit step) is a chosen target, or says that
the acceleration limit makes the target unreachable for that shape.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from piezotrack.errors import ConfigError
from piezotrack.motion import derivatives
from piezotrack.trajectories.nurbs import NurbsSpec, _extremes, _raw, _seed_sequences

__all__ = ["spec_for_velocity", "velocity_reached"]


#: Calibration trajectories: this many mean spacings long, this many samples per spacing.
_CAL_SPACINGS = 64
_CAL_SAMPLES_PER_SPACING = 200


class _Calibration:
    """Raw trajectories of a spec, and the ``|v|`` quantile after the limit step
    as a function of the time-scale factor ``k`` (velocity ``k v``, acceleration
    ``k**2 a``; the position room does not change)."""

    def __init__(self, spec: NurbsSpec, count: int, seed: int) -> None:
        mean_spacing = 0.5 * (spec.spacing_s[0] + spec.spacing_s[1])
        rate = _CAL_SAMPLES_PER_SPACING / mean_spacing
        if spec.filter_hz is not None:
            rate = max(rate, 20.0 * spec.filter_hz)
        cal = dataclasses.replace(spec, duration_s=_CAL_SPACINGS * mean_spacing, rate_hz=rate).validate()
        speeds, extremes = [], []
        for child in _seed_sequences(seed, count):
            x = _raw(cal, np.random.default_rng(child))
            speeds.append(np.abs(derivatives(x, 1.0 / rate)[0]))
            extremes.append(_extremes(x, cal))
        self.limits = spec.limits
        self.speeds = np.concatenate(speeds)
        self.owner = np.repeat(np.arange(count), [s.size for s in speeds])
        self.vmax, self.amax, self.room = (np.array(e) for e in zip(*extremes, strict=True))

    def scales(self, k: float) -> np.ndarray:
        """Each trajectory's limit-step factor at time scale ``k``."""
        lim = self.limits
        with np.errstate(divide="ignore"):  # a flat trajectory has no limit to meet
            v_room = lim.velocity_um_s / (k * self.vmax)
            a_room = lim.acceleration_um_s2 / (k**2 * self.amax)
        return np.minimum.reduce([np.ones_like(self.vmax), v_room, a_room, self.room])

    def reached(self, k: float, quantile: float) -> float:
        """Pooled ``quantile`` of ``|v|`` after the limit step, µm/s."""
        return float(np.quantile(k * self.scales(k)[self.owner] * self.speeds, quantile))


def _check_quantile(quantile: float) -> None:
    if not 0 < quantile <= 1:
        raise ConfigError(f"quantile must be in (0, 1], got {quantile!r}")


def velocity_reached(spec: NurbsSpec, *, quantile: float = 0.99, count: int = 8, seed: int = 0) -> float:
    """The ``quantile`` of ``|v|`` that a spec's trajectories reach, µm/s.

    Measured on ``count`` trajectories of 64 mean spacings each, from a fixed
    ``seed`` (so the answer is reproducible), sampled at 200 samples per mean
    spacing, after the limit step.

    Parameters
    ----------
    spec : NurbsSpec
        The settings (its duration and rate are not used).
    quantile : float
        Which quantile of ``|v|`` over all samples, in (0, 1]; 1 gives the max.
    count : int
        Calibration trajectories.
    seed : int
        Calibration seed.

    Returns
    -------
    float
        µm/s.

    Examples
    --------
    The paper's settings are slow:

    >>> round(velocity_reached(NurbsSpec(duration_s=1.0), count=2), -1)
    70.0
    """
    _check_quantile(quantile)
    return _Calibration(spec.validate(), count, seed).reached(1.0, quantile)


def spec_for_velocity(
    target_um_s: float, base: NurbsSpec | None = None, *, quantile: float = 0.99, count: int = 8, seed: int = 0
) -> NurbsSpec:
    """A spec whose trajectories reach ``target_um_s`` at the given ``|v|`` quantile.

    The time axis of ``base`` is rescaled by a factor ``k``: ``spacing_s`` is
    divided by ``k`` and ``filter_hz`` multiplied by ``k``, which keeps the
    trajectories' shape statistics and multiplies velocity by ``k`` and
    acceleration by ``k**2`` (exactly, in continuous time). ``k`` is the
    smallest factor at which calibration trajectories (see
    :func:`velocity_reached`), after the limit step, reach the target; the
    quantile itself is a statistical estimate, good to about 10 %. Everything
    else in ``base`` is kept.

    Because acceleration grows as ``k**2``, the acceleration limit caps what a
    shape can reach: the paper's settings (std 10 µm, 20 Hz filter at 0.2–0.4 s
    spacing) top out near a 99th percentile of 1300 µm/s under 3e5 µm/s²
    (their maximum |v| then reaches about 2200 µm/s). Wider swings
    (``std_um``), a lower ``filter_hz`` relative to the spacing, or a higher
    acceleration limit reach further.

    Parameters
    ----------
    target_um_s : float
        Wanted ``quantile`` of ``|v|``, µm/s.
    base : NurbsSpec, optional
        The spec to rescale; the paper's settings with 10 s trajectories by default.
    quantile : float
        Which quantile of ``|v|`` (over all samples) to place at the target.
    count, seed : int
        Calibration, as in :func:`velocity_reached`.

    Returns
    -------
    NurbsSpec

    Raises
    ------
    ConfigError
        If no time scale reaches the target within the limits; the message
        says how far the base can go.

    Examples
    --------
    >>> fast = spec_for_velocity(1000.0, NurbsSpec(duration_s=2.0), count=2)
    >>> 0.01 < fast.spacing_s[0] < 0.02, 200 < fast.filter_hz < 400
    (True, True)
    """
    base = (base or NurbsSpec(duration_s=10.0)).validate()
    _check_quantile(quantile)
    target = float(target_um_s)
    if not (math.isfinite(target) and target > 0):
        raise ConfigError(f"target_um_s must be a positive number, got {target_um_s!r}")
    cal = _Calibration(base, count, seed)
    if cal.reached(1.0, quantile) <= 0:
        raise ConfigError("the base spec's trajectories do not move (std_um = 0?)")
    k_free = target / cal.reached(1.0, quantile)  # the answer if no limit binds
    grid = np.geomspace(k_free / 8, 2 * k_free, 65)
    reached = np.array([cal.reached(k, quantile) for k in grid])
    above = np.flatnonzero(reached >= target)
    if above.size == 0 or above[0] == 0:
        if above.size == 0:
            best = int(np.argmax(reached))
            raise ConfigError(
                f"no time scale of this NURBS spec reaches a {quantile:g} quantile of "
                f"{target:g} µm/s within its limits (velocity {base.limits.velocity_um_s:g} "
                f"µm/s, acceleration {base.limits.acceleration_um_s2:g} µm/s²); the most it "
                f"reaches is {reached[best]:.4g} µm/s. Raise std_um, lower filter_hz, raise "
                "the limits, or ask for a lower target or quantile"
            )
        lo_k, hi_k = 0.0, grid[0]
    else:
        lo_k, hi_k = grid[above[0] - 1], grid[above[0]]
    for _ in range(40):  # bisection for the smallest k that reaches the target
        mid = 0.5 * (lo_k + hi_k)
        lo_k, hi_k = (mid, hi_k) if cal.reached(mid, quantile) < target else (lo_k, mid)
    k = hi_k
    if cal.scales(k).min() < base.min_scale:
        raise ConfigError(
            f"reaching {target:g} µm/s makes some trajectories exceed their limits more than "
            f"1/min_scale = {1 / base.min_scale:g} times; lower the target or relax the limits"
        )
    lo, hi = base.spacing_s
    fast = dataclasses.replace(
        base,
        spacing_s=(float(lo / k), float(hi / k)),
        filter_hz=None if base.filter_hz is None else float(base.filter_hz * k),
    )
    if fast.filter_hz is not None and fast.filter_hz >= base.rate_hz / 2:
        raise ConfigError(
            f"reaching {target:g} µm/s needs filter_hz {fast.filter_hz:.4g} Hz, beyond the "
            f"Nyquist frequency of rate_hz {base.rate_hz:g}; lower the target or raise rate_hz"
        )
    return fast.validate()
