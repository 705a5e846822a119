"""One range of motion, one derivative, one check.

A range of motion says how far, how fast and how hard a position may move:
the stroke (lowest and highest position, µm), the largest ``|velocity|``
(µm/s) and the largest ``|acceleration|`` (µm/s²). The same
:class:`MotionRange` is what a plant declares it accepts
(:class:`piezotrack.plant.PlantLimits` adds the amplifier's voltage range),
what a NURBS generator keeps its trajectories inside, what a data set covers
(:func:`piezotrack.trajectories.coverage.coverage`) and the envelope a
trained model holds a desired trajectory to
(:class:`piezotrack.learn.model.Envelope`).

Speed and acceleration are always measured with :func:`step_rates`: the
larger of the central difference (:func:`derivatives`) and the
sample-to-sample step (``|Δx|/dt``, ``|Δ²x|/dt²``) at the sample rate of the
signal. Central differences alone read a signal that alternates every sample
(chatter at the Nyquist rate) as standing still; the step does not. A range
measured on training data and a range checked on a desired trajectory or a
plant's reference use the same measure, sample by sample.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Sequence

import numpy as np

from piezotrack.errors import ConfigError, RangeError, shown

__all__ = ["MotionRange", "RangeFinding", "derivatives", "limit_reference", "step_rates", "QUANTITIES"]

#: The three quantities a range bounds, in the order they are checked.
QUANTITIES = ("position", "velocity", "acceleration")
_UNITS = {"position": "µm", "velocity": "µm/s", "acceleration": "µm/s^2"}


def derivatives(x: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Velocity and acceleration by central differences (:func:`numpy.gradient`).

    Parameters
    ----------
    x : ndarray of shape (..., n), µm
        Positions, time on the last axis.
    dt : float
        Sample time, s.

    Returns
    -------
    v : ndarray of shape (..., n), µm/s
    a : ndarray of shape (..., n), µm/s²
        Zeros where there are fewer than 2 samples (no motion to measure);
        the first and last samples use one-sided differences.

    Examples
    --------
    >>> v, a = derivatives(np.array([0.0, 1.0, 4.0, 9.0]), 1.0)
    >>> v.tolist(), a.tolist()
    ([1.0, 2.0, 4.0, 5.0], [1.0, 1.5, 1.5, 1.0])
    """
    x = np.asarray(x, dtype=float)
    if x.shape[-1] < 2:
        return np.zeros_like(x), np.zeros_like(x)
    v = np.gradient(x, dt, axis=-1)
    return v, np.gradient(v, dt, axis=-1)


def step_rates(x: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """|Speed| and |acceleration| per sample, the measure every range of motion uses.

    At each sample, the larger of the central difference (:func:`derivatives`)
    and the sample-to-sample steps touching it: ``|x[k] - x[k-1]| / dt`` and
    ``|x[k+1] - x[k]| / dt`` for the speed, the second difference
    ``|x[k+1] - 2 x[k] + x[k-1]| / dt²`` (at ``k`` and its neighbours) for the
    acceleration. A smooth signal measures the same either way (to the order
    of ``dt``); a signal alternating every sample, which central differences
    read as standing still, is measured by its steps.

    Parameters
    ----------
    x, dt : ndarray of shape (..., n), float
        As :func:`derivatives`: positions (µm, time on the last axis) and the sample time (s).

    Returns
    -------
    speed : ndarray of shape (..., n), µm/s, >= 0
    acceleration : ndarray of shape (..., n), µm/s², >= 0
        Zeros where there are fewer than 2 samples.

    Examples
    --------
    >>> speed, acc = step_rates(np.array([30.0, 35.0, 30.0, 35.0, 30.0]), 1e-4)
    >>> speed.tolist()
    [50000.0, 50000.0, 50000.0, 50000.0, 50000.0]
    >>> float(acc.max())
    1000000000.0
    >>> derivatives(np.array([30.0, 35.0, 30.0, 35.0, 30.0]), 1e-4)[0][1:-1].tolist()  # chatter unseen
    [0.0, 0.0, 0.0]
    """
    x = np.asarray(x, dtype=float)
    v, a = derivatives(x, dt)
    speed, acc = np.abs(v), np.abs(a)
    if x.shape[-1] < 2:
        return speed, acc
    with np.errstate(over="ignore", invalid="ignore"):
        step = np.abs(np.diff(x, axis=-1)) / dt
        speed[..., 1:] = np.maximum(speed[..., 1:], step)
        speed[..., :-1] = np.maximum(speed[..., :-1], step)
        if x.shape[-1] >= 3:
            second = np.abs(np.diff(x, 2, axis=-1)) / dt**2  # at samples 1 .. n-2
            acc[..., 1:-1] = np.maximum(acc[..., 1:-1], second)
            acc[..., :-2] = np.maximum(acc[..., :-2], second)  # the ends, and each sample's neighbours,
            acc[..., 2:] = np.maximum(acc[..., 2:], second)  # as the central stencil reaches them
    return speed, acc


@dataclasses.dataclass(frozen=True)
class RangeFinding:
    """One way a trajectory leaves a range of motion.

    Attributes
    ----------
    quantity : str
        ``"position"``, ``"velocity"`` or ``"acceleration"`` (the last two as ``|.|``).
    sample : int
        Index of the worst sample (the one furthest outside).
    time_s : float
        Its time from the trajectory's first sample, s.
    value : float
        The quantity there (position, ``|v|`` or ``|a|``), in ``unit``.
    limit : float
        The bound it passes, in ``unit`` (tolerance included).
    count : int
        How many samples are outside for this quantity.
    unit : str
        ``"µm"``, ``"µm/s"`` or ``"µm/s^2"``.
    """

    quantity: str
    sample: int
    time_s: float
    value: float
    limit: float
    count: int
    unit: str

    @property
    def excess(self) -> float:
        """How far outside the worst sample is, in ``unit``."""
        return abs(self.value - self.limit)

    def __str__(self) -> str:
        label = self.quantity if self.quantity == "position" else f"|{self.quantity}|"
        return (
            f"{label} reaches {self.value:.4g} {self.unit} at sample {self.sample} "
            f"(t = {self.time_s:.4g} s), beyond the bound {self.limit:.4g} {self.unit} by "
            f"{self.excess:.3g} {self.unit} ({self.count} samples outside)"
        )


@dataclasses.dataclass(frozen=True)
class MotionRange:
    """How far, how fast and how hard a position may move (or did move).

    Attributes
    ----------
    stroke_um : (float, float)
        Lowest and highest position, µm.
    velocity_um_s : float
        Largest ``|velocity|``, µm/s (``inf``: no bound).
    acceleration_um_s2 : float
        Largest ``|acceleration|``, µm/s² (``inf``: no bound).

    Examples
    --------
    >>> r = MotionRange((0.0, 60.0), 2000.0, 1e5)
    >>> t = np.arange(1000) * 1e-4
    >>> r.findings(30 + 10 * np.sin(50 * t), 1e-4)
    ()
    >>> [f.quantity for f in r.findings(30 + 30 * np.sin(100 * t), 1e-4)]
    ['velocity', 'acceleration']
    """

    stroke_um: tuple[float, float]
    velocity_um_s: float
    acceleration_um_s2: float

    # --- building -----------------------------------------------------------------

    @classmethod
    def of(cls, x: np.ndarray, dt: float) -> MotionRange:
        """The range positions sampled every ``dt`` s cover (time on the last axis).

        Examples
        --------
        >>> MotionRange.of(np.array([0.0, 1.0, 4.0, 9.0]), 1.0)
        MotionRange(stroke_um=(0.0, 9.0), velocity_um_s=5.0, acceleration_um_s2=2.0)
        """
        x = np.asarray(x, dtype=float)
        if x.size == 0:
            raise RangeError("a range of motion needs at least one sample, got an empty array")
        speed, acc = step_rates(x, dt)
        return cls((float(np.min(x)), float(np.max(x))), float(np.max(speed)), float(np.max(acc)))

    @classmethod
    def covering(cls, signals: Sequence[np.ndarray], dt: float) -> MotionRange:
        """The smallest range holding every signal of a list (each its own trajectory)."""
        ranges = [cls.of(x, dt) for x in signals]
        if not ranges:
            raise RangeError("a range of motion needs at least one trajectory, got none")
        return cls(
            (min(r.stroke_um[0] for r in ranges), max(r.stroke_um[1] for r in ranges)),
            max(r.velocity_um_s for r in ranges),
            max(r.acceleration_um_s2 for r in ranges),
        )

    def validate(self, where: str = "limits") -> MotionRange:
        """Raise :class:`~piezotrack.errors.ConfigError` for an impossible range; returns ``self``.

        ``where`` prefixes the field names in the message (``limits.stroke_um``).
        """
        try:
            lo, hi = (float(v) for v in self.stroke_um)
        except (TypeError, ValueError):
            raise ConfigError(
                f"{where}.stroke_um must be a pair (lowest, highest) in µm, got {shown(self.stroke_um)}"
            ) from None
        if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
            raise ConfigError(f"{where}.stroke_um must be finite with lowest < highest, got {shown(self.stroke_um)}")
        for name in ("velocity_um_s", "acceleration_um_s2"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, numbers.Real) or not value > 0:
                raise ConfigError(f"{where}.{name} must be a positive number (inf for no bound), got {shown(value)}")
        return self

    def widened(self, tolerance: float) -> MotionRange:
        """This range grown by ``tolerance`` of its size: the stroke by that fraction of its
        span at each end, the velocity and acceleration bounds by that fraction.

        Examples
        --------
        >>> MotionRange((0.0, 60.0), 1000.0, 1e5).widened(0.05)
        MotionRange(stroke_um=(-3.0, 63.0), velocity_um_s=1050.0, acceleration_um_s2=105000.0)
        """
        lo, hi = (float(v) for v in self.stroke_um)
        span = max(hi - lo, 1e-9)
        return MotionRange(
            (lo - tolerance * span, hi + tolerance * span),
            self.velocity_um_s * (1 + tolerance),
            self.acceleration_um_s2 * (1 + tolerance),
        )

    # --- comparing and checking ---------------------------------------------------

    def covers(self, other: MotionRange) -> bool:
        """Whether ``other`` lies within this range (stroke, velocity and acceleration).

        Examples
        --------
        >>> wide, narrow = MotionRange((0, 60), 2000, 1e5), MotionRange((5, 55), 1500, 8e4)
        >>> wide.covers(narrow), narrow.covers(wide)
        (True, False)
        """
        return (
            self.stroke_um[0] <= other.stroke_um[0]
            and other.stroke_um[1] <= self.stroke_um[1]
            and other.velocity_um_s <= self.velocity_um_s
            and other.acceleration_um_s2 <= self.acceleration_um_s2
        )

    def findings(
        self, x: np.ndarray, dt: float, *, tolerance: float = 0.0, quantities: Sequence[str] = QUANTITIES
    ) -> tuple[RangeFinding, ...]:
        """Where positions ``x`` (sampled every ``dt`` s) leave this range.

        Every sample is checked against :meth:`widened` ``(tolerance)``, speed
        and acceleration as :func:`step_rates` measures them (so chatter at
        the sample rate is seen); one finding per quantity outside, naming its
        worst sample.

        Parameters
        ----------
        x : ndarray of shape (n,), µm
        dt : float
            Sample time, s.
        tolerance : float
            Relative slack (see :meth:`widened`); 0 checks the range itself.
        quantities : sequence of str
            Which of :data:`QUANTITIES` to check.

        Returns
        -------
        tuple of RangeFinding
            Empty when ``x`` lies inside.
        """
        unknown = sorted(set(quantities) - set(QUANTITIES))
        if unknown:
            raise ConfigError(f"unknown quantity {', '.join(map(repr, unknown))}; choose from {', '.join(QUANTITIES)}")
        x = np.asarray(x, dtype=float)
        bound = self.widened(tolerance) if tolerance else self
        speed, acc = step_rates(x, dt)
        lo, hi = bound.stroke_um
        checks = {
            "position": (x, lo, hi),
            "velocity": (speed, -np.inf, bound.velocity_um_s),
            "acceleration": (acc, -np.inf, bound.acceleration_um_s2),
        }
        found = []
        for quantity in QUANTITIES:
            if quantity not in quantities:
                continue
            values, low, high = checks[quantity]
            out = (values < low) | (values > high)
            if not out.any():
                continue
            j = int(np.argmax(np.where(out, np.abs(values - np.clip(values, low, high)), -1.0)))
            found.append(
                RangeFinding(
                    quantity=quantity,
                    sample=j,
                    time_s=j * dt,
                    value=float(values[j]),
                    limit=float(high if values[j] > high else low),
                    count=int(out.sum()),
                    unit=_UNITS[quantity],
                )
            )
        return tuple(found)

    def require(
        self,
        x: np.ndarray,
        dt: float,
        *,
        tolerance: float = 0.0,
        quantities: Sequence[str] = QUANTITIES,
        what: str = "the trajectory",
        advice: str = "",
    ) -> None:
        """Raise :class:`~piezotrack.errors.RangeError` if ``x`` leaves this range.

        The error carries the findings (``.findings``, and the first one's
        ``.quantity``, ``.sample``, ``.value``, ``.limit``); its message starts
        with ``what`` and ends with ``advice``.
        """
        found = self.findings(x, dt, tolerance=tolerance, quantities=quantities)
        if found:
            text = "; ".join(str(f) for f in found)
            tail = f"; {advice}" if advice else ""
            raise RangeError(f"{what} leaves the range of motion: {text}{tail}", findings=found)


def limit_reference(reference: np.ndarray, stroke_um: tuple[float, float], max_step_um: float) -> np.ndarray:
    """Clamp to the stroke, then limit each sample-to-sample change to ``max_step_um``.

    The slew limit is causal (each sample follows the previous output), as it
    would run inside a servo loop. The clamp sends a non-finite value to a
    bound, so the result is always finite and inside the stroke.
    """
    r = np.asarray(reference, dtype=float)
    lo, hi = stroke_um
    r = np.where(r >= lo, np.where(r <= hi, r, hi), lo)  # NaN-proof: a NaN goes to the lower bound
    step = np.diff(r)
    if r.size < 2 or np.all(np.abs(step) <= max_step_um):
        return r
    out = r.copy()
    for k in range(1, out.size):  # rare path: only when the limit binds
        out[k] = min(max(r[k], out[k - 1] - max_step_um), out[k - 1] + max_step_um)
    return out
