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
5. **Limits.** Velocity and acceleration are computed with :func:`numpy.gradient`;
   if they, or the filtered position, exceed ``limits``, the deviation about
   the trajectory's mean is scaled down by the single factor that makes all of
   them fit (velocity and acceleration scale with it exactly). A factor below
   ``min_scale`` means the spec asks far more than the limits allow and is a
   :class:`~piezotrack.errors.ConfigError`, as is any residual violation.

Covering a velocity range
-------------------------
With the paper's spacing the trajectories are slow: the 99th percentile of
``|v|`` is about 70 µm/s and the maximum about 110 µm/s with the default spec
(:func:`velocity_reached`), while the paper's fastest test,
``30 + 30 sin(50 t)``, moves at up to 1500 µm/s. Steps 1–4 commute with a
change of time scale: dividing ``spacing_s`` by ``k`` and multiplying
``filter_hz`` by ``k`` gives trajectories ``x(k t)`` with the same
statistics, velocity times ``k`` and acceleration times ``k**2``.
:func:`spec_for_velocity` uses this to return the spec whose 99th percentile
of ``|v|`` (after the limit step) is a chosen target, or to say that the
acceleration limit makes the target unreachable for that shape. A data set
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

from piezotrack.errors import ConfigError, DataError
from piezotrack.trajectories.families import sample_times

__all__ = [
    "Coverage",
    "NurbsSpec",
    "TrajectoryLimits",
    "coverage",
    "nurbs_trajectory",
    "random_nurbs",
    "rational_bspline",
    "spec_for_velocity",
    "velocity_reached",
]

SeedLike = int | np.random.Generator | np.random.SeedSequence | None

#: Relative slack of the limit check (floating-point rounding of the scaling).
_RTOL = 1e-9


@dataclasses.dataclass(frozen=True)
class TrajectoryLimits:
    """What the actuator can be asked to do.

    Parameters
    ----------
    position_um : (float, float)
        Stroke, µm.
    velocity_um_s : float
        Largest allowed ``|v|``, µm/s.
    acceleration_um_s2 : float
        Largest allowed ``|a|``, µm/s².
    """

    position_um: tuple[float, float] = (0.0, 60.0)
    velocity_um_s: float = 3000.0
    acceleration_um_s2: float = 3e5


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
        spacing gives faster trajectories (:func:`spec_for_velocity`).
    degree : int
        Degree of the B-spline (3: cubic).
    weight_range : (float, float)
        Range of the uniform random rational weights (> 0).
    filter_hz : float or None
        Corner of the zero-phase Butterworth low-pass, Hz; None: no filter.
    filter_order : int
        Order of that filter (the forward-backward pass doubles it).
    limits : TrajectoryLimits
        Stroke, velocity and acceleration limits to respect.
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
    limits: TrajectoryLimits = dataclasses.field(default_factory=TrajectoryLimits)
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
                raise ConfigError(
                    f"{name} must be a finite number (>= 0 for a spread), got {value!r}"
                )
        _check_range("spacing_s", self.spacing_s, "s")
        _check_range("weight_range", self.weight_range, "")
        if int(self.degree) != self.degree or self.degree < 1:
            raise ConfigError(f"degree must be a positive integer, got {self.degree!r}")
        if self.filter_hz is not None and not (0 < self.filter_hz < self.rate_hz / 2):
            raise ConfigError(
                f"filter_hz must be None or in (0, rate_hz/2) = (0, {self.rate_hz / 2:g}) Hz, "
                f"got {self.filter_hz!r}"
            )
        if int(self.filter_order) != self.filter_order or self.filter_order < 1:
            raise ConfigError(f"filter_order must be a positive integer, got {self.filter_order!r}")
        if not 0 < self.min_scale <= 1:
            raise ConfigError(f"min_scale must be in (0, 1], got {self.min_scale!r}")
        lim = self.limits
        if not isinstance(lim, TrajectoryLimits):
            raise ConfigError(f"limits must be a TrajectoryLimits, got {type(lim).__name__}")
        lo, hi = (float(v) for v in lim.position_um)
        if not (math.isfinite(lo) and math.isfinite(hi) and hi - lo > 2 * self.margin_um):
            raise ConfigError(
                f"the stroke {lim.position_um} µm less a margin of {self.margin_um} µm at each "
                "end leaves no room; widen limits.position_um or lower margin_um"
            )
        for name in ("velocity_um_s", "acceleration_um_s2"):
            value = getattr(lim, name)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"limits.{name} must be a positive number, got {value!r}")
        return self

    @property
    def band_um(self) -> tuple[float, float]:
        """The stroke less the margin at each end, µm."""
        lo, hi = self.limits.position_um
        return (float(lo) + self.margin_um, float(hi) - self.margin_um)


def _check_range(name: str, value: Sequence[float], unit: str) -> None:
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a pair (low, high), got {value!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo <= hi):
        unit = f", {unit}" if unit else ""
        raise ConfigError(f"{name} must be (low, high) with 0 < low <= high{unit}; got {value!r}")


@dataclasses.dataclass(frozen=True)
class Coverage:
    """The range of motion a trajectory or a data set covers.

    Attributes
    ----------
    position_min_um, position_max_um : float
        Extremes of the position, µm.
    velocity_max_um_s : float
        Largest ``|v|``, µm/s.
    acceleration_max_um_s2 : float
        Largest ``|a|``, µm/s².
    velocity_p01_um_s, velocity_p99_um_s : float
        1st and 99th percentiles of ``|v|`` over all samples, µm/s.
    n : int
        Number of samples.
    """

    position_min_um: float
    position_max_um: float
    velocity_max_um_s: float
    acceleration_max_um_s2: float
    velocity_p01_um_s: float
    velocity_p99_um_s: float
    n: int

    def covers(self, other: Coverage) -> bool:
        """Whether ``other``'s positions, velocities and accelerations lie within these.

        Examples
        --------
        >>> wide = Coverage(0.0, 60.0, 2000.0, 1e5, 1.0, 1500.0, 10)
        >>> narrow = Coverage(5.0, 55.0, 1500.0, 8e4, 0.5, 1400.0, 10)
        >>> wide.covers(narrow), narrow.covers(wide)
        (True, False)
        """
        return (
            self.position_min_um <= other.position_min_um
            and other.position_max_um <= self.position_max_um
            and other.velocity_max_um_s <= self.velocity_max_um_s
            and other.acceleration_max_um_s2 <= self.acceleration_max_um_s2
        )

    def as_dict(self) -> dict[str, float | int]:
        """The fields as a JSON-ready dict."""
        return dataclasses.asdict(self)


def _derivatives(x: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Velocity and acceleration by central differences (:func:`numpy.gradient`)."""
    v = np.gradient(x, dt, axis=-1)
    return v, np.gradient(v, dt, axis=-1)


def coverage(x: np.ndarray | Sequence[np.ndarray], dt: float) -> Coverage:
    """What range of motion trajectories cover.

    Parameters
    ----------
    x : ndarray of shape (n,), or a sequence of such arrays (or a 2-D array, one row each), µm
        One trajectory or a data set of them; derivatives are taken per
        trajectory and the figures pooled over all samples.
    dt : float
        Sample time, s.

    Returns
    -------
    Coverage

    Examples
    --------
    >>> from piezotrack.trajectories.families import sine
    >>> c = coverage(sine(2 * np.pi / 5, 10000.0, omega_rad_s=50.0), 1e-4)
    >>> round(c.position_min_um, 3), round(c.position_max_um, 3)
    (0.0, 60.0)
    >>> round(c.velocity_max_um_s), round(c.acceleration_max_um_s2, -2)
    (1500, 75000.0)
    """
    if not (np.isfinite(dt) and dt > 0):
        raise DataError(f"dt must be a positive number of seconds, got {dt!r}")
    arrays = [np.asarray(x, dtype=float)] if np.ndim(x) == 1 else [np.asarray(r, float) for r in x]
    if not arrays:
        raise DataError("coverage needs at least one trajectory, got none")
    for i, arr in enumerate(arrays):
        if arr.ndim != 1 or arr.size < 3:
            raise DataError(
                f"trajectory {i} must be 1-D with at least 3 samples, got shape {arr.shape}"
            )
        if not np.all(np.isfinite(arr)):
            raise DataError(f"trajectory {i} contains NaN or infinite positions")
    speeds, accels = zip(*(_derivatives(a, dt) for a in arrays), strict=True)
    speed = np.abs(np.concatenate(speeds))
    p01, p99 = np.percentile(speed, [1.0, 99.0])
    return Coverage(
        position_min_um=float(min(a.min() for a in arrays)),
        position_max_um=float(max(a.max() for a in arrays)),
        velocity_max_um_s=float(speed.max()),
        acceleration_max_um_s2=float(max(np.abs(a).max() for a in accels)),
        velocity_p01_um_s=float(p01),
        velocity_p99_um_s=float(p99),
        n=int(speed.size),
    )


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
        raise ConfigError(
            "times, values and weights must be 1-D of one length, with positive weights"
        )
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


def _control_points(
    spec: NurbsSpec, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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
    sos = signal.butter(
        int(spec.filter_order), spec.filter_hz, btype="low", fs=spec.rate_hz, output="sos"
    )
    return signal.sosfiltfilt(sos, x)[extra : extra + t.size]


def _extremes(x: np.ndarray, spec: NurbsSpec) -> tuple[float, float, float]:
    """Max |v| (µm/s), max |a| (µm/s²) and the deviation scale the position band allows."""
    v, a = _derivatives(x, 1.0 / spec.rate_hz)
    lo, hi = spec.band_um
    mean = float(x.mean())
    room = 1.0
    if lo < mean < hi:  # otherwise no scaling helps; the final check reports it
        if x.max() > hi:
            room = min(room, (hi - mean) / (x.max() - mean))
        if x.min() < lo:
            room = min(room, (mean - lo) / (mean - x.min()))
    return float(np.abs(v).max()), float(np.abs(a).max()), room


def _scale(vmax: float, amax: float, room: float, limits: TrajectoryLimits) -> float:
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


def random_nurbs(
    spec: NurbsSpec | Sequence[NurbsSpec], seed: SeedLike = None, count: int = 1
) -> list[np.ndarray]:
    """Random NURBS training trajectories within the spec's limits.

    Parameters
    ----------
    spec : NurbsSpec or sequence of NurbsSpec
        The settings. With several specs, trajectory ``i`` uses
        ``spec[i % len(spec)]``: a batch that mixes speeds (see
        :func:`spec_for_velocity`).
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
    duration_s: float,
    rate_hz: float = 10000.0,
    *,
    seed: SeedLike = None,
    **settings: object,
) -> np.ndarray:
    """One random NURBS trajectory: the ``"nurbs"`` family of the registry.

    Parameters
    ----------
    duration_s : float
        Length, s.
    rate_hz : float
        Sample rate, Hz.
    seed : int, numpy Generator, SeedSequence or None
        Randomness, as in :func:`random_nurbs`.
    **settings
        Any other :class:`NurbsSpec` field; ``limits`` may be a dict of
        :class:`TrajectoryLimits` fields, and pairs may be lists (as read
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
        raise ConfigError(
            f"unknown NURBS setting(s) {', '.join(unknown)}; known: {', '.join(known)}"
        )
    clean: dict[str, object] = {}
    for key, value in settings.items():
        if key == "limits" and isinstance(value, dict):
            lim_known = {f.name for f in dataclasses.fields(TrajectoryLimits)}
            if set(value) - lim_known:
                raise ConfigError(
                    f"unknown limits key(s) {', '.join(sorted(set(value) - lim_known))}; "
                    f"known: {', '.join(sorted(lim_known))}"
                )
            value = TrajectoryLimits(
                **{k: tuple(v) if isinstance(v, list) else v for k, v in value.items()}
            )
        clean[key] = tuple(value) if isinstance(value, list) else value
    spec = NurbsSpec(duration_s=duration_s, rate_hz=rate_hz, **clean)
    return random_nurbs(spec, seed=seed)[0]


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
        cal = dataclasses.replace(
            spec, duration_s=_CAL_SPACINGS * mean_spacing, rate_hz=rate
        ).validate()
        speeds, extremes = [], []
        for child in _seed_sequences(seed, count):
            x = _raw(cal, np.random.default_rng(child))
            speeds.append(np.abs(_derivatives(x, 1.0 / rate)[0]))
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


def velocity_reached(
    spec: NurbsSpec, *, quantile: float = 0.99, count: int = 8, seed: int = 0
) -> float:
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
    target_um_s: float,
    base: NurbsSpec | None = None,
    *,
    quantile: float = 0.99,
    count: int = 8,
    seed: int = 0,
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
