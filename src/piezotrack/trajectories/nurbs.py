"""Random NURBS excitation trajectories (the paper's Sec. 3.3, Eq. 11).

A training trajectory is made in five steps:

1. **Control points.** Times ``t_i = t_{i-1} + dt_i`` with spacings
   ``dt_i`` uniform in ``spacing_s`` (Eq. 11, 0.2–0.4 s in the paper), values
   ``x_i ~ Normal(mean_um, std_um)`` (25 and 10 µm in the paper) and rational
   weights ``w_i`` uniform in ``weight_range``. The points start before
   ``t = 0`` and end after ``duration_s`` by ``degree + 1`` spacings plus the
   filter's settling time (``4 / filter_hz``), so the returned samples never
   see the spline's clamped ends (where the weights act hardest) or the
   filter's start-up: a trajectory starts and ends mid-motion.
2. **Stroke.** The values are clipped into the stroke less ``margin_um``.
   Clipping (not rescaling) keeps the paper's distribution for the ~99 % of
   points already inside; and because a NURBS with positive weights stays in
   the convex hull of its control points, the curve stays inside too.
3. **Rational B-spline** of degree ``degree`` with clamped knots placed by
   averaging the control-point times, evaluated at the sample times as the
   ratio of two :class:`scipy.interpolate.BSpline` s: ``sum N_i w_i x_i`` over
   ``sum N_i w_i``.
4. **Zero-phase low-pass**: a Butterworth filter of order ``filter_order`` and
   corner ``filter_hz``, run forwards and backwards
   (:func:`scipy.signal.sosfiltfilt`).
5. **Limits.** Velocity and acceleration are computed with
   :func:`piezotrack.motion.step_rates` (central differences and sample steps);
   if they, or the filtered position, exceed ``limits``, the deviation about
   the trajectory's mean is scaled down by the single factor that makes all of
   them fit (velocity and acceleration scale with it exactly). A factor below
   ``min_scale`` means the spec asks far more than the limits allow and is a
   :class:`~piezotrack.errors.ConfigError`, as is any residual violation.

Covering a velocity range
-------------------------
With the paper's spacing the trajectories are slow: the 99th percentile of
``|v|`` is about 70 µm/s and the maximum about 110 µm/s with the default spec
(:func:`~piezotrack.trajectories.speed.velocity_reached`), while the paper's
fastest test, ``30 + 30 sin(50 t)``, moves at up to 1500 µm/s.
:mod:`piezotrack.trajectories.speed` rescales time to choose a spec by the
99th percentile of ``|v|`` it reaches. A data set
that covers slow and fast motion mixes specs across a batch::

    specs = [spec_for_velocity(v, base) for v in (100.0, 400.0, 1000.0)]
    data = random_nurbs(specs, seed=0, count=30)  # trajectory i uses specs[i % 3]
    coverage(data, 1 / base.rate_hz).covers(coverage(test, 1 / base.rate_hz))
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
from scipy import interpolate, signal

from piezotrack.errors import ConfigError
from piezotrack.motion import MotionRange, step_rates
from piezotrack.trajectories.families import sample_times

__all__ = ["NurbsSpec", "TrajectoryLimits", "nurbs_trajectory", "random_nurbs", "rational_bspline"]

SeedLike = int | np.random.Generator | np.random.SeedSequence | None

#: Relative slack of the limit check (floating-point rounding of the scaling).
_RTOL = 1e-9


def TrajectoryLimits(  # noqa: N802 - kept as the name its users know; it builds the one type
    stroke_um: tuple[float, float] = (0.0, 60.0), velocity_um_s: float = 3000.0, acceleration_um_s2: float = 3e5
) -> MotionRange:
    """What the actuator can be asked to do: a :class:`~piezotrack.motion.MotionRange`
    with the generator's defaults (the paper's 0–60 µm stage, 3000 µm/s, 3e5 µm/s²).

    Parameters
    ----------
    stroke_um : (float, float)
        Stroke, µm.
    velocity_um_s : float
        Largest allowed ``|v|``, µm/s.
    acceleration_um_s2 : float
        Largest allowed ``|a|``, µm/s².

    Examples
    --------
    >>> TrajectoryLimits(velocity_um_s=40.0)
    MotionRange(stroke_um=(0.0, 60.0), velocity_um_s=40.0, acceleration_um_s2=300000.0)
    """
    return MotionRange(stroke_um, velocity_um_s, acceleration_um_s2)


@dataclasses.dataclass(frozen=True)
class NurbsSpec:
    """Settings of the random NURBS generator (see the module notes).

    Parameters
    ----------
    duration_s : float
        Length of each trajectory, s.
    rate_hz : float
        Sample rate, Hz (the 10 kHz servo loop).
    mean_um, std_um : float
        Mean and standard deviation of the control-point values, µm.
    spacing_s : (float, float)
        Range of the uniform random time between control points, s. Shorter
        spacing gives faster trajectories
        (:func:`~piezotrack.trajectories.speed.spec_for_velocity`).
    degree : int
        Degree of the B-spline (3: cubic).
    weight_range : (float, float)
        Range of the uniform random rational weights (> 0).
    filter_hz : float or None
        Corner of the zero-phase Butterworth low-pass, Hz; None: no filter.
    filter_order : int
        Order of that filter (the forward-backward pass doubles it).
    limits : MotionRange
        Stroke, velocity and acceleration limits to respect (default
        :func:`TrajectoryLimits` ``()``).
    margin_um : float
        Distance kept from each end of the stroke, µm.
    min_scale : float
        Smallest acceptable deviation scaling in the limit step; below it the
        spec is rejected rather than producing a nearly flat trajectory.
    """

    duration_s: float
    rate_hz: float = 10000.0
    mean_um: float = 25.0
    std_um: float = 10.0
    spacing_s: tuple[float, float] = (0.2, 0.4)
    degree: int = 3
    weight_range: tuple[float, float] = (0.5, 2.0)
    filter_hz: float | None = 20.0
    filter_order: int = 4
    limits: MotionRange = dataclasses.field(default_factory=TrajectoryLimits)
    margin_um: float = 1.0
    min_scale: float = 0.2

    def validate(self) -> NurbsSpec:
        """Raise :class:`~piezotrack.errors.ConfigError` on an impossible setting.

        Returns
        -------
        spec : NurbsSpec
            ``self``, so ``spec.validate()`` can be chained.

        Examples
        --------
        >>> NurbsSpec(duration_s=1.0, spacing_s=(0.4, 0.2)).validate()  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        piezotrack.errors.ConfigError: spacing_s must be (low, high) with 0 < low <= high...
        """
        sample_times(self.duration_s, self.rate_hz)  # checks duration and rate
        for name in ("mean_um", "std_um", "margin_um"):
            value = getattr(self, name)
            if not math.isfinite(value) or (name != "mean_um" and value < 0):
                raise ConfigError(f"{name} must be a finite number (>= 0 for a spread), got {value!r}")
        _check_range("spacing_s", self.spacing_s, "s")
        _check_range("weight_range", self.weight_range, "")
        if int(self.degree) != self.degree or self.degree < 1:
            raise ConfigError(f"degree must be a positive integer, got {self.degree!r}")
        if self.filter_hz is not None and not (0 < self.filter_hz < self.rate_hz / 2):
            raise ConfigError(
                f"filter_hz must be None or in (0, rate_hz/2) = (0, {self.rate_hz / 2:g}) Hz, got {self.filter_hz!r}"
            )
        if int(self.filter_order) != self.filter_order or self.filter_order < 1:
            raise ConfigError(f"filter_order must be a positive integer, got {self.filter_order!r}")
        if not 0 < self.min_scale <= 1:
            raise ConfigError(f"min_scale must be in (0, 1], got {self.min_scale!r}")
        lim = self.limits
        if not isinstance(lim, MotionRange):
            raise ConfigError(f"limits must be a MotionRange, got {type(lim).__name__}")
        lim.validate("limits")
        for name in ("velocity_um_s", "acceleration_um_s2"):
            value = getattr(lim, name)
            if not math.isfinite(value):
                raise ConfigError(f"limits.{name} must be a finite positive number, got {value!r}")
        lo, hi = (float(v) for v in lim.stroke_um)
        if not hi - lo > 2 * self.margin_um:
            raise ConfigError(
                f"the stroke {lim.stroke_um} µm less a margin of {self.margin_um} µm at each "
                "end leaves no room; widen limits.stroke_um or lower margin_um"
            )
        return self

    @property
    def band_um(self) -> tuple[float, float]:
        """The stroke less the margin at each end, µm."""
        lo, hi = self.limits.stroke_um
        return (float(lo) + self.margin_um, float(hi) - self.margin_um)


def _check_range(name: str, value: Sequence[float], unit: str) -> None:
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a pair (low, high), got {value!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo <= hi):
        unit = f", {unit}" if unit else ""
        raise ConfigError(f"{name} must be (low, high) with 0 < low <= high{unit}; got {value!r}")


def rational_bspline(
    times: np.ndarray, values: np.ndarray, weights: np.ndarray, degree: int, t: np.ndarray
) -> np.ndarray:
    """Evaluate a rational B-spline (NURBS) function of time.

    Knots are clamped at the first and last control-point time, with the
    interior knots the running means of ``degree`` consecutive control-point
    times (de Boor's averaging), so control point ``i`` pulls the curve near
    ``times[i]``.

    Parameters
    ----------
    times : ndarray of shape (m,), s
        Increasing control-point times, ``m >= degree + 1``.
    values : ndarray of shape (m,), µm
        Control-point values.
    weights : ndarray of shape (m,)
        Positive rational weights.
    degree : int
        Spline degree.
    t : ndarray of shape (n,), s
        Where to evaluate, within ``[times[0], times[-1]]``.

    Returns
    -------
    x : ndarray of shape (n,), µm
        ``sum_i N_i(t) w_i x_i / sum_i N_i(t) w_i``.

    Examples
    --------
    Equal weights and constant values give that constant:

    >>> tt = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    >>> x = rational_bspline(tt, np.full(5, 7.0), np.array([1, 2, 1, 2, 1.0]), 3,
    ...                      np.linspace(0, 4, 9))
    >>> np.allclose(x, 7.0)
    True
    """
    m = times.size
    if not (values.shape == weights.shape == (m,) and np.all(weights > 0)):
        raise ConfigError("times, values and weights must be 1-D of one length, with positive weights")
    if m < degree + 1:
        raise ConfigError(f"a degree-{degree} spline needs at least {degree + 1} control points")
    interior = np.convolve(times[1:-1], np.ones(degree) / degree, mode="valid")
    ends = np.ones(degree + 1)
    knots = np.concatenate([times[0] * ends, interior, times[-1] * ends])
    numerator = interpolate.BSpline(knots, weights * values, degree, extrapolate=False)
    denominator = interpolate.BSpline(knots, weights, degree, extrapolate=False)
    return numerator(t) / denominator(t)


def _padding_s(spec: NurbsSpec) -> tuple[float, float]:
    """Time kept beyond each end: (filter settling, spline end effects), s."""
    filter_pad = 0.0 if spec.filter_hz is None else 4.0 / spec.filter_hz
    return filter_pad, (spec.degree + 1) * spec.spacing_s[1]


def _control_points(spec: NurbsSpec, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Times, clipped values and weights; always the same number of draws per spec.

    The control points start ``sum(_padding_s)`` before ``t = 0`` and end at
    least as far after ``duration_s``, so neither the clamped ends of the
    spline (where the rational weights act hardest) nor the filter's start-up
    reach the samples returned.
    """
    lo_s, hi_s = spec.spacing_s
    pad = sum(_padding_s(spec))
    m = int(math.ceil((spec.duration_s + 2 * pad) / lo_s)) + 2
    spacing = rng.uniform(lo_s, hi_s, m - 1)
    values = rng.normal(spec.mean_um, spec.std_um, m)
    weights = rng.uniform(*spec.weight_range, m)
    times = np.concatenate([[0.0], np.cumsum(spacing)]) - pad
    return times, np.clip(values, *spec.band_um), weights


def _raw(spec: NurbsSpec, rng: np.random.Generator) -> np.ndarray:
    """Steps 1-4: the filtered trajectory before the limit step, µm."""
    t = sample_times(spec.duration_s, spec.rate_hz)
    times, values, weights = _control_points(spec, rng)
    if spec.filter_hz is None:
        return rational_bspline(times, values, weights, int(spec.degree), t)
    extra = int(math.ceil(_padding_s(spec)[0] * spec.rate_hz))
    k = np.arange(-extra, t.size + extra)
    x = rational_bspline(times, values, weights, int(spec.degree), k / spec.rate_hz)
    sos = signal.butter(int(spec.filter_order), spec.filter_hz, btype="low", fs=spec.rate_hz, output="sos")
    return signal.sosfiltfilt(sos, x)[extra : extra + t.size]


def _extremes(x: np.ndarray, spec: NurbsSpec) -> tuple[float, float, float]:
    """Max |v| (µm/s), max |a| (µm/s²) and the deviation scale the position band allows."""
    v, a = step_rates(x, 1.0 / spec.rate_hz)  # the measure MotionRange checks with
    lo, hi = spec.band_um
    mean = float(x.mean())
    room = 1.0
    if lo < mean < hi:  # otherwise no scaling helps; the final check reports it
        if x.max() > hi:
            room = min(room, (hi - mean) / (x.max() - mean))
        if x.min() < lo:
            room = min(room, (mean - lo) / (mean - x.min()))
    return float(np.abs(v).max()), float(np.abs(a).max()), room


def _scale(vmax: float, amax: float, room: float, limits: MotionRange) -> float:
    """The single deviation factor (<= 1) that brings all three within the limits."""
    v_room = limits.velocity_um_s / vmax if vmax > 0 else 1.0
    a_room = limits.acceleration_um_s2 / amax if amax > 0 else 1.0
    return min(1.0, v_room, a_room, room)


def _limit(x: np.ndarray, spec: NurbsSpec) -> np.ndarray:
    """Step 5: scale the deviation about the mean until the limits hold."""
    vmax, amax, room = _extremes(x, spec)
    scale = _scale(vmax, amax, room, spec.limits)
    if scale < spec.min_scale:
        raise ConfigError(
            f"the NURBS spec exceeds its limits {1 / scale:.3g} times over (max |v| "
            f"{vmax:.4g} µm/s, max |a| {amax:.4g} µm/s²; limits "
            f"{spec.limits.velocity_um_s:g} and {spec.limits.acceleration_um_s2:g}); "
            "lengthen spacing_s, lower filter_hz or std_um, or raise the limits"
        )
    if scale < 1.0:
        mean = float(x.mean())
        x = mean + scale * (1.0 - 1e-12) * (x - mean)  # strictly inside, not on the limit
    lo, hi = spec.band_um
    vmax, amax, _ = _extremes(x, spec)
    violated = (
        x.min() < lo - _RTOL * abs(lo)
        or x.max() > hi + _RTOL * abs(hi)
        or vmax > spec.limits.velocity_um_s * (1 + _RTOL)
        or amax > spec.limits.acceleration_um_s2 * (1 + _RTOL)
    )
    if violated:
        raise ConfigError(
            f"the NURBS spec cannot be kept inside its limits (positions "
            f"{x.min():.4g}..{x.max():.4g} µm against {lo:g}..{hi:g}, max |v| {vmax:.4g} µm/s, "
            f"max |a| {amax:.4g} µm/s²); check mean_um, margin_um and limits"
        )
    return x


def _seed_sequences(seed: SeedLike, count: int) -> list[np.random.SeedSequence]:
    if isinstance(seed, np.random.Generator):
        # Draw fresh entropy from the caller's generator, so it advances.
        seed = np.random.SeedSequence(seed.integers(0, 2**63, size=4).tolist())
    elif not isinstance(seed, np.random.SeedSequence):
        seed = np.random.SeedSequence(seed)
    return seed.spawn(count)


def random_nurbs(spec: NurbsSpec | Sequence[NurbsSpec], seed: SeedLike = None, count: int = 1) -> list[np.ndarray]:
    """Random NURBS training trajectories within the spec's limits.

    Parameters
    ----------
    spec : NurbsSpec or sequence of NurbsSpec
        The settings. With several specs, trajectory ``i`` uses
        ``spec[i % len(spec)]``: a batch that mixes speeds (see
        :func:`~piezotrack.trajectories.speed.spec_for_velocity`).
    seed : int, numpy Generator, SeedSequence or None
        Randomness. Trajectory ``i`` gets its own child of the seed's
        :class:`~numpy.random.SeedSequence`, so the same int gives the same
        trajectories, and the first ones do not depend on ``count``. A
        Generator or SeedSequence object advances, so successive calls with
        the same object differ.
    count : int
        Number of trajectories.

    Returns
    -------
    trajectories : list of ndarray of shape (n,), µm
        A list, not an array, since mixed specs may differ in length
        (``np.stack`` it when they do not).

    Raises
    ------
    ConfigError
        For an invalid spec, or one that cannot meet its limits.

    Examples
    --------
    >>> spec = NurbsSpec(duration_s=2.0)
    >>> a, b = random_nurbs(spec, seed=1, count=2)
    >>> a.shape, bool(np.array_equal(a, random_nurbs(spec, seed=1)[0]))
    ((20000,), True)
    >>> bool(1.0 <= a.min() and a.max() <= 59.0)
    True
    """
    specs = [spec] if isinstance(spec, NurbsSpec) else list(spec)
    if not specs or not all(isinstance(s, NurbsSpec) for s in specs):
        raise ConfigError("spec must be a NurbsSpec or a non-empty sequence of NurbsSpec")
    if int(count) != count or count < 1:
        raise ConfigError(f"count must be a positive integer, got {count!r}")
    for s in specs:
        s.validate()
    children = _seed_sequences(seed, int(count))
    out = []
    for i, child in enumerate(children):  # a loop over trajectories, not samples
        s = specs[i % len(specs)]
        out.append(_limit(_raw(s, np.random.default_rng(child)), s))
    return out


def nurbs_trajectory(
    duration_s: float, rate_hz: float = 10000.0, *, seed: SeedLike = None, **settings: object
) -> np.ndarray:
    """One random NURBS trajectory: the ``"nurbs"`` family of the registry.

    Parameters
    ----------
    duration_s, rate_hz : float
        Length (s) and sample rate (Hz).
    seed : int, numpy Generator, SeedSequence or None
        Randomness, as in :func:`random_nurbs`.
    **settings
        Any other :class:`NurbsSpec` field; ``limits`` may be a dict of
        :class:`~piezotrack.motion.MotionRange` fields (missing ones take
        :func:`TrajectoryLimits`' defaults), and pairs may be lists (as read
        from a config file).

    Returns
    -------
    x : ndarray of shape (n,), µm

    Examples
    --------
    >>> nurbs_trajectory(1.0, 1000.0, seed=3, spacing_s=[0.1, 0.2]).shape
    (1000,)
    >>> nurbs_trajectory(1.0, colour="red")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    piezotrack.errors.ConfigError: unknown NURBS setting(s) colour; known: mean_um, std_um, ...
    """
    fixed = ("duration_s", "rate_hz")
    known = [f.name for f in dataclasses.fields(NurbsSpec) if f.name not in fixed]
    unknown = sorted(set(settings) - set(known))
    if unknown:
        raise ConfigError(f"unknown NURBS setting(s) {', '.join(unknown)}; known: {', '.join(known)}")
    clean: dict[str, object] = {}
    for key, value in settings.items():
        if key == "limits" and isinstance(value, dict):
            lim_known = {f.name for f in dataclasses.fields(MotionRange)}
            if "position_um" in value:
                raise ConfigError(
                    "limits.position_um was renamed limits.stroke_um (same meaning, µm); write stroke_um instead"
                )
            if set(value) - lim_known:
                raise ConfigError(
                    f"unknown limits key(s) {', '.join(sorted(set(value) - lim_known))}; "
                    f"known: {', '.join(sorted(lim_known))}"
                )
            value = TrajectoryLimits(**{k: tuple(v) if isinstance(v, list) else v for k, v in value.items()})
        clean[key] = tuple(value) if isinstance(value, list) else value
    spec = NurbsSpec(duration_s=duration_s, rate_hz=rate_hz, **clean)
    return random_nurbs(spec, seed=seed)[0]
