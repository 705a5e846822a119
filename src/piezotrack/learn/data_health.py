"""Data-health detectors for real recordings: what a lab file holds that the twin's never does.

Each detector is pure NumPy, takes a signal or a :class:`~piezotrack.trajectory.Trajectory`
and returns a small frozen dataclass with ``found`` (bool), ``mask`` (the affected samples,
bool of shape (n,)), ``count`` (how many) and ``description`` (one line), plus what it
measured:

* :func:`detect_quantisation` — a signal on a grid of levels (an encoder, a coarse ADC,
  positions written with few decimals) and its step;
* :func:`detect_saturation` — a saturated closed loop: the actual position runs at its
  speed limit while the reference runs away, or the voltage sits at a rail; the mask is
  dilated by :data:`SATURATION_DILATE` samples each side, for training to leave out;
* :func:`detect_step_reference` — a reference that jumps (square waves); then
  :func:`motion_envelope` takes a model's envelope and slew limit from the motion the loop
  actually made, not from the infinite speed of the steps;
* :func:`detect_leading_transient` — open loop: a leading rest and a step (with ringing)
  before the steady excitation; returns where the usable part starts;
* :func:`detect_orientation` — the orientation of a hysteresis loop (input u, output y): a
  piezo's is counter-clockwise (the output lags the input); clockwise means swapped
  columns, an inverted sign, or an output leading its input.

:func:`assess_recording` runs every detector that applies to a recording and returns a
:class:`HealthReport`.

Examples
--------
>>> t = np.arange(5000) * 2e-4
>>> u = 150 * np.sin(2 * np.pi * t)
>>> y = 15 * np.sin(2 * np.pi * t - 0.2)   # the output lags its input
>>> detect_orientation(u, y).orientation
'counter-clockwise'
>>> detect_orientation(y, u).found        # the columns swapped
True
>>> detect_quantisation(np.round(10 * np.sin(np.linspace(0, 20, 4000)), 1)).step
0.1
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from piezotrack.errors import DataError
from piezotrack.motion import MotionRange, step_rates
from piezotrack.trajectory import Trajectory

__all__ = [
    "SATURATION_DILATE",
    "Finding",
    "HealthReport",
    "LeadingTransient",
    "MotionEnvelope",
    "Orientation",
    "Quantisation",
    "Saturation",
    "StepReference",
    "assess_recording",
    "detect_leading_transient",
    "detect_orientation",
    "detect_quantisation",
    "detect_saturation",
    "detect_step_reference",
    "motion_envelope",
]

#: Samples added to each side of a saturated stretch in :func:`detect_saturation`'s mask.
SATURATION_DILATE = 5
#: A signal counts as quantised when it takes at most this share of its length as distinct levels.
QUANTISED_LEVEL_FRACTION = 0.5
#: ... or when at least this share of its samples repeat their predecessor exactly ...
REPEAT_FRACTION = 0.05
#: ... or when its step is at least this share of its median non-zero sample-to-sample change.
COARSE_STEP_FRACTION = 0.1
#: A speed counts as "at the limit" from this fraction of the largest observed speed.
SPEED_LIMIT_FRACTION = 0.9
#: A reference jump: a one-sample change this many times the largest one-sample change of the actual position
#: (a 100 Hz servo's square waves jump 2-5x further in one sample than its speed-limited position moves) ...
STEP_FACTOR = 1.5
#: ... and this many times the larger of the reference's own changes one sample before and after.
STEP_ISOLATION = 5.0
#: Below this |correlation| of output and input there is no loop to judge (and no sign).
MIN_CORRELATION = 0.3
#: The relative enclosed area per cycle below which a (u, y) path is taken as no loop at all.
LOOP_AREA_FLOOR = 2e-3


def _as_1d(x: np.ndarray, what: str) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim != 1:
        raise DataError(f"{what} must be 1-D, got shape {a.shape}")
    return a


def _dilate(mask: np.ndarray, width: int) -> np.ndarray:
    if width <= 0 or not mask.any():
        return mask.copy()
    kernel = np.ones(2 * width + 1)
    return np.convolve(mask.astype(float), kernel, mode="same") > 0.5


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) of each run of True (stop exclusive)."""
    if not mask.any():
        return []
    m = np.concatenate([[False], mask, [False]])
    edges = np.flatnonzero(np.diff(m.astype(np.int8)))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))


@dataclasses.dataclass(frozen=True)
class Finding:
    """What every detector returns (its result adds what it measured).

    Attributes
    ----------
    found : bool
        The detector found its pathology.
    mask : ndarray of bool, shape (n,)
        The affected samples.
    count : int
        How many (the detector says what it counts).
    description : str
        One line, for the report.
    """

    found: bool
    mask: np.ndarray
    count: int
    description: str


# --- quantisation -------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Quantisation(Finding):
    """Whether a signal sits on a grid of levels, and the grid's step.

    Attributes
    ----------
    signal : str
        The signal's name (:func:`detect_quantisation`'s ``name``).
    found : bool
        The values lie on a grid of ``step`` that shows: they take few distinct levels (at
        most :data:`QUANTISED_LEVEL_FRACTION` of the samples), or at least
        :data:`REPEAT_FRACTION` of the samples repeat their predecessor, or the step is at
        least :data:`COARSE_STEP_FRACTION` of the median sample-to-sample change.
    step : float
        The smallest common step of the distinct values (the grid), in the signal's unit;
        0.0 where there is no grid.
    levels : int
        Distinct values.
    mask : ndarray of bool, shape (n,)
        Samples equal to their predecessor (the flat stretches the grid makes: speed reads 0 there).
    count : int
        ``mask.sum()``.
    description : str
    """

    signal: str
    step: float
    levels: int


def _grid_step(values: np.ndarray) -> float:
    """The smallest common step of sorted distinct values, or 0.0 if they sit on no grid."""
    if values.size < 3:
        return 0.0
    scale = max(float(np.max(np.abs(values))), 1e-300)
    d = np.diff(values)
    d = d[d > 1e-9 * scale]  # parsing noise of decimal text
    if d.size < 2:
        return 0.0
    for q in np.unique(np.round(np.sort(d)[: min(d.size, 64)], 12))[:5]:
        if not q > 0:
            continue
        ratio = d / q
        if np.mean(np.abs(ratio - np.round(ratio)) < 0.02) >= 0.98:
            return float(np.round(q, 12))
    return 0.0


def detect_quantisation(x: np.ndarray, *, name: str = "signal") -> Quantisation:
    """Detect a quantised signal and its step (see :class:`Quantisation`).

    Parameters
    ----------
    x : ndarray of shape (n,)
        A measured signal.
    name : str
        Its name, for the description.
    """
    x = _as_1d(x, name)
    finite = x[np.isfinite(x)]
    values = np.unique(finite)
    levels = int(values.size)
    step = _grid_step(values)
    repeats = np.zeros(x.size, bool)
    if x.size > 1:
        repeats[1:] = x[1:] == x[:-1]
    moves = np.abs(np.diff(finite))
    moves = moves[moves > 0]
    coarse = bool(moves.size and step >= COARSE_STEP_FRACTION * float(np.median(moves)))
    found = bool(
        step > 0
        and (levels <= QUANTISED_LEVEL_FRACTION * max(finite.size, 1) or repeats.mean() >= REPEAT_FRACTION or coarse)
    )
    mask = repeats if found else np.zeros(x.size, bool)
    count = int(mask.sum())
    if found:
        description = (
            f"{name} is quantised in steps of {step:.4g} ({levels} distinct levels in {x.size} samples; "
            f"{count} samples repeat their predecessor)"
        )
    else:
        description = f"{name} is not quantised ({levels} distinct levels in {x.size} samples)"
    return Quantisation(found, mask, count, description, signal=name, step=step if found else 0.0, levels=levels)


# --- a saturated closed loop --------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Saturation(Finding):
    """Samples where a closed loop ran saturated.

    Attributes
    ----------
    found : bool
    mask : ndarray of bool, shape (n,)
        The saturated samples, dilated by :data:`SATURATION_DILATE` each side: leave them
        out of training (the loop did not follow its reference there).
    count : int
        ``mask.sum()``.
    speed_limit : float
        The largest observed |speed| of the actual position, unit/s.
    speed_samples : int
        Undilated samples at the speed limit while the reference ran away.
    rail_samples : int
        Undilated samples with the voltage sitting at a rail (0 without a voltage).
    description : str
    """

    speed_limit: float
    speed_samples: int
    rail_samples: int


def detect_saturation(
    rec: Trajectory,
    *,
    speed_fraction: float = SPEED_LIMIT_FRACTION,
    min_plateau: int = 3,
    dilate: int = SATURATION_DILATE,
    rail_V: tuple[float, float] | None = None,
) -> Saturation:
    """Find where a closed loop ran saturated (a speed limit, or the voltage at a rail).

    A sample is saturated by speed when the actual position moves at ≥ ``speed_fraction``
    of its largest observed speed, in one direction for at least ``min_plateau``
    samples (a plateau of the speed, not a peak), while the reference runs away: the
    tracking error exceeds the distance the actual position covers in one sample at that
    speed and 5 % of its travel, and varies over the plateau (relatively)
    more than twice as much as the speed does (a linear loop's speed follows its error). It is saturated by the
    voltage when ``voltage`` holds its extreme value (or a bound of ``rail_V``) exactly
    for at least ``min_plateau`` samples.

    Parameters
    ----------
    rec : Trajectory
        With ``reference`` and ``actual`` (and optionally ``voltage``).
    speed_fraction, min_plateau, dilate : float, int, int
    rail_V : (float, float), optional
        The amplifier's rails, V; by default the recorded voltage's own extremes.
    """
    for needed in ("reference", "actual"):
        if needed not in rec:
            raise DataError(
                f"recording {rec.name or '(unnamed)'} has no {needed}; saturation is judged on a closed "
                "loop's reference and actual"
            )
    y = np.asarray(rec["actual"], float)
    r = np.asarray(rec["reference"], float)
    n = y.size
    speed = np.zeros(n)
    if n > 1:
        speed = np.gradient(y, rec.dt)
    vmax = float(np.max(np.abs(speed))) if n else 0.0
    by_speed = np.zeros(n, bool)
    if vmax > 0 and n > min_plateau:
        fast = np.abs(speed) >= speed_fraction * vmax
        err = np.abs(r - y)
        # farther than one sample's travel at full speed: at 100 Hz a whole step takes a few samples
        away = err > max(vmax * rec.dt, 0.05 * float(np.ptp(y)))
        for sign in (1.0, -1.0):
            run_mask = fast & (np.sign(speed) == sign)
            for a, b in _runs(run_mask):
                if b - a < min_plateau or not away[a:b].any():
                    continue
                # a linear loop moves in proportion to its error: where the speed is flat and the
                # error is not, the loop is at a limit
                e, v = err[a:b], np.abs(speed[a:b])
                if np.ptp(e) / max(float(np.mean(e)), 1e-300) > 2.0 * np.ptp(v) / float(np.mean(v)) + 0.1:
                    by_speed[a:b] = True
    by_rail = np.zeros(n, bool)
    if "voltage" in rec and n > min_plateau:
        v = np.asarray(rec["voltage"], float)
        lo, hi = (float(np.min(v)), float(np.max(v))) if rail_V is None else (float(rail_V[0]), float(rail_V[1]))
        span = max(float(np.ptp(v)), 1e-12)
        tol = 1e-6 * span
        at = (
            ((np.abs(v - lo) <= tol) | (np.abs(v - hi) <= tol))
            if rail_V is None
            else ((v <= lo + tol) | (v >= hi - tol))
        )
        for a, b in _runs(at):
            if b - a >= min_plateau:
                by_rail[a:b] = True
    mask = _dilate(by_speed | by_rail, dilate)
    count = int(mask.sum())
    found = count > 0
    if found:
        parts = []
        if by_speed.any():
            parts.append(
                f"{int(by_speed.sum())} samples at the speed limit ({vmax:.4g}/s) with the reference running away"
            )
        if by_rail.any():
            parts.append(f"{int(by_rail.sum())} samples with the voltage at a rail")
        description = (
            f"{rec.name or 'recording'}: saturated closed loop, "
            + " and ".join(parts)
            + f"; {count} samples (with {dilate} each side) left out of training"
        )
    else:
        description = f"{rec.name or 'recording'}: no saturation found"
    return Saturation(
        found,
        mask,
        count,
        description,
        speed_limit=vmax,
        speed_samples=int(by_speed.sum()),
        rail_samples=int(by_rail.sum()),
    )


# --- step references and the motion envelope ----------------------------------------------------


@dataclasses.dataclass(frozen=True)
class StepReference(Finding):
    """Jumps of a reference: one-sample changes far above any the actual position makes.

    Attributes
    ----------
    found : bool
    mask : ndarray of bool, shape (n,)
        The samples a jump lands on.
    count : int
        Jumps.
    largest_jump : float
        Largest one-sample change of the reference, in its unit.
    actual_step : float
        Largest one-sample change of the actual position.
    description : str
    """

    largest_jump: float
    actual_step: float
    transient: np.ndarray | None = None


#: A step response lasts until the tracking error is back under this share of the jump.
SETTLED_FRACTION = 0.05


def _step_transients(r: np.ndarray, y: np.ndarray, jumps: np.ndarray, dilate: int) -> np.ndarray:
    """Samples from each jump until the actual position has settled to within
    :data:`SETTLED_FRACTION` of the jump (or the next jump), dilated by ``dilate``."""
    out = np.zeros(r.size, bool)
    starts = np.flatnonzero(jumps)
    ends = np.r_[starts[1:], r.size]
    err = np.abs(r - y)
    for a, b in zip(starts, ends, strict=True):
        size = abs(float(r[a] - r[a - 1])) if a > 0 else float(err[a])
        settled = np.flatnonzero(err[a:b] <= SETTLED_FRACTION * size)
        stop = a + int(settled[0]) if settled.size else b
        out[a:stop] = True
    return _dilate(out, dilate)


def detect_step_reference(rec: Trajectory, *, factor: float = STEP_FACTOR) -> StepReference:
    """Find the jumps of ``rec["reference"]`` against the motion of ``rec["actual"]``."""
    r = np.asarray(rec["reference"], float)
    y = np.asarray(rec["actual"], float)
    mask = np.zeros(r.size, bool)
    if r.size < 2:
        return StepReference(False, mask, 0, "too short to judge steps", largest_jump=0.0, actual_step=0.0)
    dr = np.abs(np.diff(r))
    dy = float(np.max(np.abs(np.diff(y))))
    floor = 1e-12 * max(float(np.ptp(r)), 1.0)
    # a jump: beyond any one-sample move of the actual position, and isolated: far beyond the reference's
    # own changes just before and after it (a square wave's steps among none). A fast smooth reference
    # outruns a loop that lags and attenuates it, sample after sample: that is no step.
    neighbours = np.maximum(np.r_[0.0, dr[:-1]], np.r_[dr[1:], 0.0])
    mask[1:] = (dr > factor * max(dy, floor)) & (dr > STEP_ISOLATION * neighbours)
    count = int(mask.sum())
    largest = float(dr.max())
    name = rec.name or "recording"
    if count:
        description = (
            f"{name}: the reference jumps {count} times (up to {largest:.4g} in one sample, against at most "
            f"{dy:.4g} of the actual position); the envelope comes from the actual motion"
        )
    else:
        description = f"{name}: the reference has no steps"
    transient = _step_transients(r, y, mask, SATURATION_DILATE) if count else np.zeros(r.size, bool)
    return StepReference(
        bool(count), mask, count, description, largest_jump=largest, actual_step=dy, transient=transient
    )


@dataclasses.dataclass(frozen=True)
class MotionEnvelope:
    """What a model's envelope and slew limit should be, and where they came from.

    Attributes
    ----------
    envelope : MotionRange
        Stroke (of the references and the actual positions), |velocity| and |acceleration|.
    rate_limit_um_s : float
        The slew limit, ``envelope.velocity_um_s``.
    source : {"reference", "actual"}
        ``"actual"`` when a reference had steps: then speed and acceleration are the
        actual position's, the motion the loop really made.
    description : str
    """

    envelope: MotionRange
    rate_limit_um_s: float
    source: str
    description: str


def motion_envelope(
    recordings: Sequence[Trajectory],
    *,
    masks: Sequence[np.ndarray] | None = None,
    steps: Sequence[StepReference | None] | None = None,
) -> MotionEnvelope:
    """The envelope a model trained on closed-loop ``recordings`` should have.

    Without steps in any reference: the references' range of motion (as
    ``MotionRange.covering``). With steps: the stroke of the references and actual
    positions together, the |velocity| and |acceleration| of the actual positions
    (outside ``masks``, e.g. the saturated samples, when given). ``steps`` are the
    recordings' :func:`detect_step_reference` findings when already made.
    """
    if not recordings:
        raise DataError("motion_envelope needs at least one recording, got none")
    dt = recordings[0].dt
    if steps is None or any(s is None for s in steps):  # steps: each recording's, when already found
        steps = [detect_step_reference(r) for r in recordings]
    if not any(s.found for s in steps):
        env = MotionRange.covering([r["reference"] for r in recordings], dt)
        return MotionEnvelope(
            env, env.velocity_um_s, "reference", f"envelope of the references: |v| <= {env.velocity_um_s:.4g} µm/s"
        )
    lo = min(min(float(np.min(r["reference"])), float(np.min(r["actual"]))) for r in recordings)
    hi = max(max(float(np.max(r["reference"])), float(np.max(r["actual"]))) for r in recordings)
    vel, acc = 0.0, 0.0
    for i, rec in enumerate(recordings):
        speed, accel = step_rates(np.asarray(rec["actual"], float), rec.dt)
        keep = np.ones(speed.size, bool) if masks is None else ~np.asarray(masks[i], bool)
        if keep.any():
            vel = max(vel, float(np.max(speed[keep])))
            acc = max(acc, float(np.max(accel[keep])))
    env = MotionRange((lo, hi), max(vel, 1e-9), max(acc, 1e-9))
    jumps = sum(s.count for s in steps)
    return MotionEnvelope(
        env,
        env.velocity_um_s,
        "actual",
        f"the references jump ({jumps} steps): envelope from the actual motion, |v| <= {vel:.4g} µm/s, "
        f"|a| <= {acc:.4g} µm/s^2",
    )


# --- a leading rest and a step with ringing (open loop) ------------------------------------------


@dataclasses.dataclass(frozen=True)
class LeadingTransient(Finding):
    """A rest and steps at the start of an open-loop recording, before the steady excitation.

    Attributes
    ----------
    found : bool
    start : int
        Index of the first usable sample (0 when nothing was found).
    rest_end : int
        End (exclusive) of the leading rest (0: none).
    steps : tuple of (int, float)
        Each leading step: the sample it lands on and its size, in the input's unit.
    ringing : bool
        The output rang after a step (overshot its settled value by more than 5 % of its change).
    mask : ndarray of bool, shape (n,)
        ``[0, start)``.
    count : int
        ``start``.
    description : str
        E.g. "0.00-3.42 s: rest, then a -87 V step with ringing".
    """

    start: int
    rest_end: int
    steps: tuple[tuple[int, float], ...]
    ringing: bool


def _noise_level(u: np.ndarray) -> float:
    """A robust sample-to-sample noise level of ``u`` (from the second difference's MAD)."""
    if u.size < 5:
        return 0.0
    d2 = np.diff(u, 2)
    return float(1.4826 * np.median(np.abs(d2 - np.median(d2))) / np.sqrt(6.0))


def detect_leading_transient(
    u: np.ndarray,
    dt: float,
    *,
    y: np.ndarray | None = None,
    unit: str = "V",
    min_hold_s: float = 0.01,
    tolerance: float | None = None,
) -> LeadingTransient:
    """Find a leading rest and steps of the input ``u`` before its steady excitation.

    The rest is the leading stretch where ``u`` stays within ``tolerance`` of its first
    value; a step is a change of more than ten ``tolerance`` within a few samples after
    which ``u`` holds a level for at least ``min_hold_s``. The usable part starts where
    ``u`` leaves the last held level. Ringing is judged on ``y`` (the output) over each
    hold.

    Parameters
    ----------
    u : ndarray of shape (n,)
        The input (a voltage).
    dt : float
        Sample time, s.
    y : ndarray of shape (n,), optional
        The output (a position), to tell ringing.
    unit : str
        The input's unit, for the description.
    min_hold_s : float
        The shortest rest or held step level, s.
    tolerance : float, optional
        "Constant within noise", in ``u``'s unit; default the larger of 6 noise levels and
        0.5 % of ``u``'s span.
    """
    u = _as_1d(u, "input")
    n = u.size
    empty = LeadingTransient(
        False, np.zeros(n, bool), 0, "no leading rest or step", start=0, rest_end=0, steps=(), ringing=False
    )
    if n < 10:
        return empty
    span = float(np.ptp(u))
    if not span > 0:
        return empty
    tol = float(tolerance) if tolerance is not None else max(6.0 * _noise_level(u), 0.005 * span)
    hold = max(int(round(min_hold_s / dt)), 3)
    ramp = max(3, hold // 4)  # samples a step may take to land

    def held_until(k: int, level: float) -> int:
        away = np.flatnonzero(np.abs(u[k:] - level) > tol)
        return n if away.size == 0 else k + int(away[0])

    rest_end = held_until(0, float(np.median(u[: min(hold, n)])))
    if rest_end < hold:
        rest_end = 0
    k = rest_end
    steps: list[tuple[int, float]] = []
    ringing = False
    level = float(np.median(u[max(k - hold, 0) : k])) if k else float(u[0])
    while k < n - hold:
        land = min(k + ramp, n - 1)
        new = float(np.median(u[land : min(land + hold, n)]))
        if abs(new - level) <= 10 * tol:
            break
        end = held_until(land, new)
        if end - land < hold:
            break  # a fast excitation, not a held step
        steps.append((k, new - level))
        if y is not None:
            yy = np.asarray(y, float)[k:end]
            settled = float(np.median(yy[-max(hold // 2, 1) :]))
            before = float(np.asarray(y, float)[max(k - 1, 0)])
            change = abs(settled - before)
            if change > 0:
                over = np.max(yy - settled) if settled > before else np.max(settled - yy)
                ringing |= bool(over > 0.05 * change)
        level, k = new, end
    start = k if (rest_end or steps) else 0
    if start >= n - hold:
        return dataclasses.replace(
            empty, description=f"the input holds levels to the end ({n * dt:.2f} s): no steady excitation found"
        )
    if start == 0:
        return empty
    parts = ["rest"] if rest_end else []
    for _, size in steps:
        parts.append(f"a {size:+.3g} {unit} step" + (" with ringing" if ringing else ""))
    what = ", then ".join(parts)
    description = f"0.00-{start * dt:.2f} s: {what}"
    mask = np.zeros(n, bool)
    mask[:start] = True
    return LeadingTransient(
        True, mask, start, description, start=start, rest_end=rest_end, steps=tuple(steps), ringing=ringing
    )


# --- the orientation of a hysteresis loop --------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Orientation(Finding):
    """The orientation of an input-output loop.

    Attributes
    ----------
    orientation : {"counter-clockwise", "clockwise", "none"}
        Of the path (u, y) (u across, y up); "none" where it encloses no area to speak of.
    gain_sign : float
        +1.0 or -1.0: the sign of the correlation of y with u.
    relative_area : float
        Signed area enclosed per cycle over (span of u x span of y); > 0 counter-clockwise.
    lag_samples : int
        Lag of y behind u by cross-correlation (> 0: the output lags).
    found : bool
        A wrong loop: clockwise, or an output that falls as its input rises.
    mask : ndarray of bool, shape (n,)
        All samples when found (the whole recording is affected).
    count : int
    description : str
    """

    orientation: str
    gain_sign: float
    relative_area: float
    lag_samples: int


def _lag(u: np.ndarray, y: np.ndarray, max_lag: int) -> int:
    a = u - u.mean()
    b = y - y.mean()
    n = a.size
    size = 1 << int(np.ceil(np.log2(2 * n)))
    xc = np.fft.irfft(np.fft.rfft(b, size) * np.conj(np.fft.rfft(a, size)), size)
    lags = np.r_[np.arange(0, max_lag + 1), np.arange(-max_lag, 0)]
    vals = np.r_[xc[: max_lag + 1], xc[size - max_lag :]]
    return int(lags[int(np.argmax(np.abs(vals)))])


def detect_orientation(
    u: np.ndarray, y: np.ndarray, *, input_name: str = "voltage", output_name: str = "actual"
) -> Orientation:
    """The loop orientation of hysteresis data; a wrong one (for a piezo) is ``found``.

    A piezo's loop is counter-clockwise with a positive gain: the output lags the input.
    A clockwise loop (positive area after taking out the gain's sign) means an output
    leading its input — swapped columns, or a loop that runs the other way round; a
    negative gain means an inverted sign.
    """
    u = _as_1d(u, input_name)
    y = _as_1d(y, output_name)
    if u.shape != y.shape:
        raise DataError(f"{input_name} and {output_name} must have the same length, got {u.size} and {y.size}")
    n = u.size
    ok = np.isfinite(u) & np.isfinite(y)
    u, y = u[ok], y[ok]
    su, sy = float(np.ptp(u)) if u.size else 0.0, float(np.ptp(y)) if y.size else 0.0
    if u.size < 10 or not (su > 0 and sy > 0):
        return Orientation(
            False,
            np.zeros(n, bool),
            0,
            "too little motion to judge a loop",
            orientation="none",
            gain_sign=1.0,
            relative_area=0.0,
            lag_samples=0,
        )
    c = float(np.corrcoef(u, y)[0, 1])
    sign = 1.0 if c >= 0 else -1.0
    area = 0.5 * float(np.sum(u[:-1] * y[1:] - u[1:] * y[:-1]))
    cycles = max(float(np.sum(np.abs(np.diff(u)))) / (2 * su), 0.5)
    rel = area / cycles / (su * sy)
    lag = _lag(u, y, max(1, min(u.size // 4, 10000)))
    if abs(rel) < LOOP_AREA_FLOOR:
        orientation = "none"
    else:
        orientation = "counter-clockwise" if rel > 0 else "clockwise"
    io = f"{output_name} against {input_name}"
    if abs(c) < MIN_CORRELATION:
        found = False
        orientation = "none"
        description = f"{io} barely correlate (correlation {c:.2f}): no loop to judge"
    elif sign < 0:
        found = True
        description = (
            f"{io} falls as it rises (correlation {c:.2f}): an inverted sign or swapped columns; "
            "a piezo's displacement rises with its voltage"
        )
    elif orientation == "clockwise":
        found = True
        description = (
            f"the {io} loop runs clockwise (area {rel:.3g} of its box per cycle, {output_name} leads by "
            f"{-lag} samples): output leading input, swapped columns or a time shift; a piezo's loop is "
            "counter-clockwise"
        )
    else:
        found = False
        description = f"the {io} loop is {orientation} (area {rel:.3g} of its box per cycle)"
    mask = np.full(n, found)
    return Orientation(
        found,
        mask,
        int(mask.sum()),
        description,
        orientation=orientation,
        gain_sign=sign,
        relative_area=rel,
        lag_samples=lag,
    )


# --- the whole recording ------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class HealthReport:
    """Every applicable detector's finding on one recording.

    Attributes
    ----------
    name : str
        The recording's name.
    n : int
        Its samples.
    quantisation : tuple of Quantisation
        One per measured signal examined (``actual``, ``voltage``).
    saturation, step_reference : Saturation or None
        Closed loop (``reference`` and ``actual``) only.
    leading : LeadingTransient or None
        Open loop (``voltage`` and ``actual`` without ``reference``) only.
    orientation : Orientation or None
        Open loop only.
    """

    name: str
    n: int
    quantisation: tuple[Quantisation, ...]
    saturation: Saturation | None
    step_reference: StepReference | None
    leading: LeadingTransient | None
    orientation: Orientation | None

    @property
    def findings(self) -> tuple:
        """The detectors' results that found something."""
        every = [*self.quantisation, self.saturation, self.step_reference, self.leading, self.orientation]
        return tuple(f for f in every if f is not None and f.found)

    @property
    def exclude_mask(self) -> np.ndarray:
        """Samples to leave out of training: saturated samples, the step responses of a reference
        that jumps (no inverse with a short preview undoes a step), and the leading rest/steps."""
        mask = np.zeros(self.n, bool)
        if self.saturation is not None:
            mask |= self.saturation.mask
        if self.step_reference is not None and self.step_reference.transient is not None:
            mask |= self.step_reference.transient
        if self.leading is not None:
            mask |= self.leading.mask
        return mask

    @property
    def descriptions(self) -> tuple[str, ...]:
        """One line per finding."""
        return tuple(f.description for f in self.findings)

    def __str__(self) -> str:
        lines = self.descriptions
        return f"{self.name or 'recording'}: " + ("; ".join(lines) if lines else "nothing found")


def assess_recording(rec: Trajectory, *, rail_V: tuple[float, float] | None = None) -> HealthReport:
    """Run every detector that applies to ``rec`` and collect their findings.

    A recording with ``reference`` and ``actual`` is a closed loop (saturation, step
    references); one with ``voltage`` and ``actual`` but no ``reference`` is open loop
    (leading rest and steps, loop orientation). ``actual`` and ``voltage`` are checked for
    quantisation in either case.
    """
    quant = tuple(detect_quantisation(rec[s], name=s) for s in ("actual", "voltage") if s in rec)
    closed = "reference" in rec and "actual" in rec
    open_loop = not closed and "voltage" in rec and "actual" in rec
    saturation = detect_saturation(rec, rail_V=rail_V) if closed else None
    steps = detect_step_reference(rec) if closed else None
    leading = orientation = None
    if open_loop:
        leading = detect_leading_transient(rec["voltage"], rec.dt, y=rec["actual"])
        start = leading.start
        orientation = detect_orientation(rec["voltage"][start:], rec["actual"][start:])
        if start:
            full = np.zeros(rec.n, bool)
            full[start:] = orientation.mask
            orientation = dataclasses.replace(orientation, mask=full)
    return HealthReport(rec.name, rec.n, quant, saturation, steps, leading, orientation)
