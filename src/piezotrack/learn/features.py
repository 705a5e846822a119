"""Input features of the inverse model and the rate change around it.

The inverse model runs at ``loop_rate / decimation`` (the *model rate*).
From a position trajectory sampled at the model rate it sees, at step j,
the window y(j-n … j+m) and, by feature set, the central-difference
velocities and accelerations at the same points (the paper's feature sets
1, 2 and 3). The window is padded at both ends by repeating the first and
last sample, i.e. the trajectory is taken to be at rest before and after.
Before that, a compensator continues the end of a desired trajectory with
:func:`extend_end` (the last motion, decelerated to rest), so that its last
samples are not compensated for a dead stop.

The model predicts, per step, either the reference itself or the
correction yr − y (``target``). Either way its output becomes a correction
c_m(j) = yr_m(j) − y_m(j), interpolated back to the loop rate (``interpolation``:
linear, cubic or quintic, see :func:`interpolation_weights`) and added to the
desired trajectory: yr(k) = yd(k) + c(k).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from piezotrack.errors import ConfigError, DataError
from piezotrack.learn.defaults import DEFAULT_INTERPOLATION, DEFAULT_MODEL_RATE_HZ, DEFAULT_WINDOW_MS

FEATURE_SETS = {"pos": 1, "pos+vel": 2, "pos+vel+acc": 3}
TARGETS = ("correction", "reference")

#: Interpolations of the model-rate correction to the loop rate: the model steps (relative to
#: j, for loop sample k = jD + r) each one weighs. Linear loses amplitude at high frequency
#: (7 % of a 150 Hz sine from a 1 kHz model, 1.8 % from 2 kHz); Catmull-Rom cubic 0.9 % and
#: 0.06 %; the 6-point (quintic) Lagrange 0.19 % and < 0.01 %. Each model step past j + 1
#: adds one model step to the preview (see :attr:`FeatureSpec.lookahead_steps`).
INTERPOLATIONS = {"linear": (0, 1), "cubic": (-1, 0, 1, 2), "quintic": (-2, -1, 0, 1, 2, 3)}


@dataclasses.dataclass(frozen=True)
class FeatureSpec:
    """Which features the inverse model sees.

    Parameters
    ----------
    features : {"pos", "pos+vel", "pos+vel+acc"}
        The paper's three feature sets.
    past, future : int
        n and m of the window y(j-n … j+m), in model steps.
    decimation : int
        Loop samples per model step (10: a 1 kHz model beside a 10 kHz loop).
    target : {"correction", "reference"}
        What the network predicts at each step.
    interpolation : {"linear", "cubic", "quintic"}
        How the model-rate correction becomes loop-rate samples
        (:data:`INTERPOLATIONS`, :func:`interpolation_weights`); "linear" is
        what model files without the field were made with.
    input_filter : tuple of float
        Taps (odd count 2H + 1, symmetric, sum 1) of the low-pass FIR applied
        at the loop rate to the positions before decimation: to the measured
        positions in training and to the desired trajectory at compensation,
        offline, streaming and in the generated C
        (:mod:`piezotrack.learn.prefilter`); () for none.
    """

    features: str = "pos+vel"
    past: int = 8
    future: int = 8
    decimation: int = 10
    target: str = "correction"
    interpolation: str = "linear"
    input_filter: tuple[float, ...] = ()

    def validate(self) -> FeatureSpec:
        if self.features not in FEATURE_SETS:
            raise ConfigError(f"features must be one of {', '.join(FEATURE_SETS)}, got {self.features!r}")
        if self.target not in TARGETS:
            raise ConfigError(f"target must be one of {', '.join(TARGETS)}, got {self.target!r}")
        for name in ("past", "future"):
            if getattr(self, name) < 0:
                raise ConfigError(f"window {name} must be >= 0, got {getattr(self, name)}")
        if self.decimation < 1:
            raise ConfigError(f"decimation must be >= 1, got {self.decimation}")
        if self.interpolation not in INTERPOLATIONS:
            raise ConfigError(f"interpolation must be one of {', '.join(INTERPOLATIONS)}, got {self.interpolation!r}")
        taps = self.input_filter
        if not isinstance(taps, tuple):
            raise ConfigError(f"input_filter must be a tuple of taps, got {type(taps).__name__}")
        if taps:
            w = np.asarray(taps, dtype=float)
            if (
                w.size % 2 == 0
                or w.size > MAX_FILTER_TAPS
                or not np.isfinite(w).all()
                or not np.array_equal(w, w[::-1])
                or abs(w.sum() - 1) > 1e-9
            ):
                raise ConfigError(
                    f"input_filter must be an odd number (at most {MAX_FILTER_TAPS}) of finite, symmetric taps "
                    f"summing to 1 (piezotrack.learn.prefilter.design), got {w.size} taps summing to {w.sum():.6g}"
                )
        return self

    @property
    def filter_half(self) -> int:
        """H of the input filter's 2H + 1 taps: loop samples it looks ahead (0 without one)."""
        return (len(self.input_filter) - 1) // 2 if self.input_filter else 0

    @property
    def lookahead_steps(self) -> int:
        """Model steps past c_m(j + 1) the interpolation needs (0 linear, 1 cubic, 2 quintic)."""
        return max(INTERPOLATIONS[self.interpolation]) - 1

    @property
    def channels(self) -> int:
        return FEATURE_SETS[self.features]

    @property
    def window(self) -> int:
        return self.past + self.future + 1

    @property
    def n_inputs(self) -> int:
        """Length of one feature vector."""
        return self.window * self.channels

    @property
    def preview_steps(self) -> int:
        """Model steps of future positions needed for one output (window + difference)."""
        return self.future + 1

    @property
    def history_steps(self) -> int:
        """Model steps of past positions needed for one output."""
        return self.past + 1


#: Most taps an input filter may have (see :data:`piezotrack.learn.prefilter.MAX_TAPS`).
MAX_FILTER_TAPS = 20_001
#: Fewest model steps a non-empty past or future window may hold.
MIN_WINDOW_STEPS = 2
#: Highest input-filter corner as a fraction of the model rate (just below its Nyquist frequency).
MAX_FILTER_FRACTION = 0.45


@dataclasses.dataclass(frozen=True)
class Timing:
    """The model rate, the windows and the input filter, defined in time.

    :meth:`resolve` turns them into a :class:`FeatureSpec` (model steps) and
    a filter corner (Hz) for a given loop rate, so a 100 Hz, 1 kHz, 5 kHz or
    20 kHz loop gets windows of the same milliseconds (or the fewest model
    steps that make a window) without any flag; :meth:`describe` says what
    it chose in one line.

    Parameters
    ----------
    model_rate_hz : float or None
        Rate of the inverse model, Hz; must divide the loop rate. None takes
        :data:`DEFAULT_MODEL_RATE_HZ` (500 Hz) with the nearest whole decimation,
        or the loop rate itself when the loop is slower.
    past_ms, future_ms : float or None
        Lengths of the past and future windows, ms (the paper's n and m in
        time). None (the default): :data:`DEFAULT_WINDOW_MS` (8 ms), or
        :data:`MIN_WINDOW_STEPS` model steps where 8 ms holds fewer (20 ms at
        a 100 Hz model). A value given that holds fewer than
        :data:`MIN_WINDOW_STEPS` steps is refused, naming one that works.
    filter_fraction : float or None
        Corner of the input filter (:mod:`piezotrack.learn.prefilter`) on the
        measured training input and the desired trajectory alike, as a
        fraction of the model rate (0.25: 250 Hz beside a 1 kHz model); None
        or 0 for none.
    interpolation : {"linear", "cubic", "quintic"} or None
        Interpolation of the correction to the loop rate; None keeps ``base``'s,
        or without ``base`` takes :data:`DEFAULT_INTERPOLATION` (cubic; see
        :data:`INTERPOLATIONS`).

    Examples
    --------
    >>> spec, filter_hz = Timing().resolve(5000.0)
    >>> spec.decimation, spec.past, spec.future, filter_hz, spec.interpolation
    (10, 4, 4, 125.0, 'cubic')
    >>> Timing().resolve(400.0)[0].decimation
    1
    >>> Timing().describe(100.0)
    'at 100 Hz: model 100 Hz, window 20,20 ms = 2,2 steps, input filter 25 Hz'
    """

    model_rate_hz: float | None = None
    past_ms: float | None = None
    future_ms: float | None = None
    filter_fraction: float | None = 0.25
    interpolation: str | None = None

    def resolve(self, loop_rate_hz: float, base: FeatureSpec | None = None) -> tuple[FeatureSpec, float | None]:
        """The feature spec (``base``'s feature set and target) and filter corner for a loop rate.

        Raises
        ------
        ConfigError
            A setting that cannot work at this loop rate; the message names it
            and a value that would work, and ``suggest`` holds that value
            (``window``: ``"PAST_MS,FUTURE_MS"``, ``model_rate``: Hz).
        """
        if not (np.isfinite(loop_rate_hz) and loop_rate_hz > 0):
            raise ConfigError(f"the loop rate must be a positive number of Hz, got {loop_rate_hz!r}")
        loop = float(loop_rate_hz)
        decimation = self._decimation(loop)
        model_rate = loop / decimation
        need_ms = 1e3 * MIN_WINDOW_STEPS / model_rate
        steps = {}
        for name in ("past_ms", "future_ms"):
            ms = getattr(self, name)
            if ms is None:  # the default: 8 ms, or the fewest steps that make a window
                steps[name] = max(int(round(DEFAULT_WINDOW_MS * 1e-3 * model_rate)), MIN_WINDOW_STEPS)
                continue
            if not (np.isfinite(ms) and ms >= 0):
                raise ConfigError(f"window {name} must be a number of ms >= 0, got {ms!r}")
            k = int(round(ms * 1e-3 * model_rate))
            if ms > 0 and k < MIN_WINDOW_STEPS:
                raise self._window_error(name, ms, k, loop, model_rate, need_ms)
            steps[name] = k
        filter_hz = None
        if self.filter_fraction:
            f = self.filter_fraction
            if not (np.isfinite(f) and 0 < f <= MAX_FILTER_FRACTION):
                raise ConfigError(
                    f"input filter fraction {f!r} of the model rate ({f * model_rate:g} Hz) must lie in "
                    f"(0, {MAX_FILTER_FRACTION}], below the model rate's Nyquist frequency "
                    f"{model_rate / 2:g} Hz; 0.25 is the default, 0 turns the filter off"
                )
            filter_hz = f * model_rate
        spec = dataclasses.replace(
            base or FeatureSpec(interpolation=DEFAULT_INTERPOLATION),
            past=steps["past_ms"],
            future=steps["future_ms"],
            decimation=decimation,
        )
        if self.interpolation is not None:
            spec = dataclasses.replace(spec, interpolation=self.interpolation)
        return spec.validate(), filter_hz

    def describe(self, loop_rate_hz: float, base: FeatureSpec | None = None) -> str:
        """What :meth:`resolve` chooses at a loop rate, in one line.

        >>> Timing().describe(10_000.0)
        'at 10000 Hz: model 500 Hz, window 8,8 ms = 4,4 steps, input filter 125 Hz'
        """
        spec, filter_hz = self.resolve(loop_rate_hz, base)
        return describe_spec(spec, loop_rate_hz, filter_hz)

    def _window_error(
        self, name: str, ms: float, k: int, loop: float, model_rate: float, need_ms: float
    ) -> ConfigError:
        """A window too short for the model rate: the window that works, and the model rate that would."""
        given = {n: getattr(self, n) for n in ("past_ms", "future_ms")}
        window = ",".join(f"{max(v if v is not None else DEFAULT_WINDOW_MS, need_ms):.3g}" for v in given.values())
        suggest = {"window": window}
        need_rate = 1e3 * MIN_WINDOW_STEPS / ms
        if need_rate <= loop * (1 + 1e-9):  # a model rate dividing the loop rate that makes ms enough
            rate = loop / max(1, int(np.floor(loop / need_rate + 1e-9)))
            suggest["model_rate"] = f"{rate:g}"
            other = f", or a model rate of at least {rate:g} Hz (model_rate_hz; it must divide the loop rate)"
        else:
            other = (
                f" (the model cannot run faster than the {loop:g} Hz loop, where {ms:g} ms still holds "
                f"fewer than {MIN_WINDOW_STEPS} steps)"
            )
        return ConfigError(
            f"window {name} = {ms:g} ms holds {k} model step(s) at the model rate of {model_rate:g} Hz; "
            f"give at least {need_ms:.3g} ms (window {window} ms){other}",
            suggest=suggest,
        )

    def _decimation(self, loop_rate_hz: float) -> int:
        if self.model_rate_hz is None:
            return max(1, int(round(loop_rate_hz / DEFAULT_MODEL_RATE_HZ)))
        rate = self.model_rate_hz
        if not (np.isfinite(rate) and rate > 0):
            raise ConfigError(f"the model rate must be a positive number of Hz, got {rate!r}")
        if rate > loop_rate_hz * (1 + 1e-9):
            raise ConfigError(
                f"model rate {rate:g} Hz is above the loop rate {loop_rate_hz:g} Hz; give at most {loop_rate_hz:g} Hz",
                suggest={"model_rate": f"{loop_rate_hz:g}"},
            )
        d = loop_rate_hz / rate
        if abs(d - round(d)) > 1e-6 * d:
            options = sorted({loop_rate_hz / max(1, k) for k in (int(np.floor(d)), int(np.ceil(d)))}, reverse=True)
            raise ConfigError(
                f"model rate {rate:g} Hz does not divide the loop rate {loop_rate_hz:g} Hz into whole model "
                f"steps; use {' or '.join(f'{o:g}' for o in options)} Hz",
                suggest={"model_rate": f"{options[0]:g}"},
            )
        return int(round(d))


def describe_spec(spec: FeatureSpec, loop_rate_hz: float, filter_hz: float | None) -> str:
    """One line: the model rate, the windows (ms and steps) and the input filter at a loop rate.

    >>> describe_spec(FeatureSpec(past=4, future=4, decimation=20), 10_000.0, None)
    'at 10000 Hz: model 500 Hz, window 8,8 ms = 4,4 steps, no input filter'
    """
    model_rate = loop_rate_hz / spec.decimation
    ms = ",".join(f"{1e3 * k / model_rate:.3g}" for k in (spec.past, spec.future))
    filt = f"input filter {filter_hz:g} Hz" if filter_hz else "no input filter"
    return f"at {loop_rate_hz:g} Hz: model {model_rate:g} Hz, window {ms} ms = {spec.past},{spec.future} steps, {filt}"


def check_filter(filter_hz: float | None, spec: FeatureSpec, loop_rate_hz: float) -> None:
    """Refuse an input-filter corner (Hz) at or above the model rate's Nyquist frequency."""
    if not filter_hz:
        return
    model_rate = loop_rate_hz / spec.decimation
    if not (np.isfinite(filter_hz) and 0 < filter_hz <= MAX_FILTER_FRACTION * model_rate):
        raise ConfigError(
            f"input filter {filter_hz!r} Hz must lie in (0, {MAX_FILTER_FRACTION * model_rate:g}] Hz, below the "
            f"Nyquist frequency {model_rate / 2:g} Hz of the {model_rate:g} Hz model rate; e.g. "
            f"{0.25 * model_rate:g} Hz"
        )


def decimate(signal: np.ndarray, decimation: int) -> np.ndarray:
    """Every ``decimation``-th sample, starting with the first (axis -1)."""
    return np.asarray(signal)[..., ::decimation]


def window_features(y_m: np.ndarray, spec: FeatureSpec, dt_m: float) -> np.ndarray:
    """Feature vectors for every model step.

    Parameters
    ----------
    y_m : ndarray of shape (..., T), µm
        Positions at the model rate.
    spec : FeatureSpec
    dt_m : float
        Model sample time, s.

    Returns
    -------
    ndarray of shape (..., T, spec.n_inputs)
        Ordered as [positions y(j-n … j+m), velocities (µm/s) …, accelerations (µm/s²) …].

    Examples
    --------
    >>> f = window_features(np.arange(5.0), FeatureSpec("pos+vel", 1, 1, 1), 1.0)
    >>> f[2].tolist()
    [1.0, 2.0, 3.0, 1.0, 1.0, 1.0]
    """
    y_m = np.asarray(y_m, dtype=float)
    if y_m.shape[-1] < 1:
        raise DataError("cannot compute features of an empty trajectory")
    pad = [(0, 0)] * (y_m.ndim - 1) + [(spec.past + 1, spec.future + 1)]
    yp = np.pad(y_m, pad, mode="edge")
    T = y_m.shape[-1]
    channels = [yp]
    if spec.channels >= 2:
        vel = np.zeros_like(yp)
        vel[..., 1:-1] = (yp[..., 2:] - yp[..., :-2]) / (2 * dt_m)
        channels.append(vel)
    if spec.channels >= 3:
        acc = np.zeros_like(yp)
        acc[..., 1:-1] = (yp[..., 2:] - 2 * yp[..., 1:-1] + yp[..., :-2]) / dt_m**2
        channels.append(acc)
    offsets = np.arange(-spec.past, spec.future + 1)
    index = (spec.past + 1) + np.arange(T)[:, None] + offsets[None, :]  # (T, window)
    return np.concatenate([ch[..., index] for ch in channels], axis=-1)


def interpolation_weights(interpolation: str, decimation: int) -> np.ndarray:
    """Weights of the model steps in each loop sample, shape (D, taps).

    Loop sample k = j·D + r is ``sum_i w[r, i] · c_m(j + o_i)`` with o the
    offsets of :data:`INTERPOLATIONS`, u = r / D: linear (1 − u, u);
    "cubic" the Catmull-Rom spline (exact for quadratics, continuous slope);
    "quintic" the 6-point Lagrange polynomial. Row 0 is exactly
    (0, …, 1, …, 0): a model-rate sample is passed through unchanged. Every
    row sums to 1 (within rounding).

    Examples
    --------
    >>> interpolation_weights("linear", 4)[1].tolist()
    [0.75, 0.25]
    >>> interpolation_weights("cubic", 2)[1].tolist()
    [-0.0625, 0.5625, 0.5625, -0.0625]
    """
    if interpolation not in INTERPOLATIONS:
        raise ConfigError(f"interpolation must be one of {', '.join(INTERPOLATIONS)}, got {interpolation!r}")
    if int(decimation) < 1:
        raise ConfigError(f"decimation must be >= 1, got {decimation}")
    offsets = INTERPOLATIONS[interpolation]
    u = np.arange(int(decimation)) / int(decimation)
    if interpolation == "cubic":
        u2, u3 = u * u, u * u * u
        return np.stack(
            [0.5 * (-u + 2 * u2 - u3), 0.5 * (2 - 5 * u2 + 3 * u3), 0.5 * (u + 4 * u2 - 3 * u3), 0.5 * (u3 - u2)],
            axis=1,
        )
    w = np.ones((u.size, len(offsets)))
    for i, a in enumerate(offsets):  # Lagrange basis polynomial of node a
        for b in offsets:
            if b != a:
                w[:, i] *= (u - b) / (a - b)
    return w


def correction_to_loop_rate(c_m: np.ndarray, n: int, decimation: int, interpolation: str = "linear") -> np.ndarray:
    """Interpolation of a model-rate correction to ``n`` loop samples.

    Loop sample k = j·D + r takes ``sum_i w[r, i] · c_m(j + o_i)``
    (:func:`interpolation_weights`); model steps before the first or past the
    last take the first or last value (so past the last model step it is held).
    Linear: c_m(j) + r/D · (c_m(j+1) − c_m(j)).
    """
    c_m = np.asarray(c_m, dtype=float)
    w = interpolation_weights(interpolation, decimation)
    offsets = np.asarray(INTERPOLATIONS[interpolation])
    k = np.arange(n)
    j, r = k // decimation, k % decimation
    index = np.clip(j[:, None] + offsets[None, :], 0, c_m.shape[-1] - 1)  # (n, taps)
    return np.sum(c_m[..., index] * w[r], axis=-1)


# ---------------------------------------------------------------------------------------------
# The end of a desired trajectory


def end_samples(spec: FeatureSpec) -> int:
    """Loop samples of desired trajectory the compensator needs past a sample: D · (m + 1 + e + L) + H.

    The preview of the streaming compensator (e = 1 when the features hold
    central differences, else 0; L = :attr:`FeatureSpec.lookahead_steps` of
    the interpolation; H = :attr:`FeatureSpec.filter_half`, the input
    filter's half-length); :func:`extend_end` continues a trajectory by this
    many samples so that its last sample has a full preview.

    >>> end_samples(FeatureSpec())  # pos+vel, future 8, D 10
    100
    >>> end_samples(FeatureSpec(input_filter=(0.25, 0.5, 0.25)))
    101
    """
    margin = 1 if spec.channels >= 2 else 0
    return spec.decimation * (spec.future + 1 + margin + spec.lookahead_steps) + spec.filter_half


#: Deceleration of :func:`extend_end` as a fraction of the model's trained |acceleration|.
END_DECELERATION_FRACTION = 0.5


def end_deceleration(trained_acceleration_um_s2: float) -> float:
    """The deceleration a compensator continues a trajectory's end with, µm/s².

    :data:`END_DECELERATION_FRACTION` of the largest |acceleration| the model
    was trained on; ``inf`` (stop at once, as at rest) when that is not a
    positive number.

    >>> end_deceleration(2e5), end_deceleration(0.0)
    (100000.0, inf)
    """
    a = END_DECELERATION_FRACTION * float(trained_acceleration_um_s2)
    return a if np.isfinite(a) and a > 0 else float("inf")


def end_tail(
    last: float,
    velocity_um_s: float,
    dt: float,
    samples: int,
    *,
    deceleration_um_s2: float,
    stroke_um: tuple[float, float],
) -> np.ndarray:
    """Positions continuing a motion past its end and bringing it to rest, µm.

    Sample i = 1 … ``samples`` after the end (at ``last`` µm moving at
    ``velocity_um_s``) is where a stage decelerating uniformly at ``a`` from
    that velocity would be i·dt later; once at rest it stays. ``a`` is
    ``deceleration_um_s2``, or more if the rest point would otherwise lie
    beyond ``stroke_um`` (then it stops exactly at the bound); starting at
    or beyond the bound it rests at once at ``last``. Speeds never exceed
    ``|velocity_um_s|``.

    Parameters
    ----------
    last : float
        The last position, µm.
    velocity_um_s : float
        The velocity there, µm/s.
    dt : float
        Sample time, s.
    samples : int
        Positions to return.
    deceleration_um_s2 : float
        The deceleration to rest, µm/s² (``inf``: rest at once).
    stroke_um : (float, float)
        The range the continuation stays in, µm.

    Returns
    -------
    ndarray of shape (samples,), µm

    Examples
    --------
    >>> end_tail(10.0, -2.0, 1.0, 3, deceleration_um_s2=1.0, stroke_um=(0.0, 60.0)).tolist()
    [8.5, 8.0, 8.0]
    """
    v0 = float(velocity_um_s)
    lo, hi = stroke_um
    room = (hi - last) if v0 > 0 else (last - lo)
    if samples <= 0:
        return np.empty(0)
    if v0 == 0 or not np.isfinite(v0) or room <= 0:
        return np.full(samples, float(last))
    speed = abs(v0)
    a = max(float(deceleration_um_s2), speed**2 / (2 * room))
    t = np.arange(1, samples + 1) * dt
    t_stop = speed / a
    travel = np.where(t < t_stop, speed * t - 0.5 * a * t**2, 0.5 * speed * t_stop)
    return last + np.sign(v0) * travel


def extend_end(
    desired: np.ndarray, dt: float, samples: int, *, deceleration_um_s2: float, stroke_um: tuple[float, float]
) -> np.ndarray:
    """The desired trajectory continued past its end by ``samples`` samples (see :func:`end_tail`).

    The end of a desired trajectory leaves the compensator without a preview
    for its last samples. Instead of taking it to stop dead (the window's
    own padding, an infinite deceleration the network never saw), the last
    motion is continued: from the last sample at the last velocity
    ``(yd[-1] - yd[-2]) / dt``, decelerating uniformly at
    ``deceleration_um_s2`` (:data:`END_DECELERATION_FRACTION` of the trained
    |acceleration| in :meth:`~piezotrack.learn.model.InverseModel.compensate`),
    never beyond ``stroke_um``. A trajectory that ends at rest is continued
    at rest, as before.

    Parameters
    ----------
    desired : ndarray of shape (n,), µm
        The desired trajectory to continue.
    dt : float
        Sample time, s.
    samples : int
        Samples to add (:func:`end_samples` gives a full preview).
    deceleration_um_s2 : float
        The deceleration to rest, µm/s² (> 0; ``inf`` stops at once).
    stroke_um : (float, float)
        The range the continuation stays in, µm (the trained envelope's).

    Returns
    -------
    ndarray of shape (n + samples,), µm
        ``desired`` followed by the continuation.

    Examples
    --------
    >>> extend_end(np.array([0.0, 1.0]), 1.0, 4, deceleration_um_s2=0.5, stroke_um=(0.0, 60.0)).tolist()
    [0.0, 1.0, 1.75, 2.0, 2.0, 2.0]
    """
    yd = np.asarray(desired, dtype=float)
    if yd.ndim != 1 or yd.size < 1:
        raise DataError(f"desired must be a non-empty 1-D array, got shape {yd.shape}")
    if not deceleration_um_s2 > 0:
        raise ConfigError(
            f"deceleration_um_s2 must be a number > 0 µm/s^2 (inf: stop at once), got {deceleration_um_s2!r}"
        )
    v0 = (yd[-1] - yd[-2]) / dt if yd.size >= 2 else 0.0
    tail = end_tail(yd[-1], v0, dt, samples, deceleration_um_s2=deceleration_um_s2, stroke_um=stroke_um)
    return np.concatenate([yd, tail])
