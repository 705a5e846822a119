"""The plant contract: whatever turns a reference into a measured position.

The twin (:class:`piezotrack.twin.TwinPlant`), a replayed recording and a
real rig behind a driver all look the same to the rest of piezotrack:

* ``dt`` — the sample time of the servo loop, s;
* ``limits`` — the declared :class:`PlantLimits`;
* ``reset(seed)`` — the only place randomness is seeded;
* ``run(reference, ...)`` — play one reference (µm) and return a
  :class:`~piezotrack.trajectory.Trajectory` with at least ``reference`` and
  ``actual`` (and, where known, ``true`` and ``voltage``);
* ``run_batch(references, ...)`` — many at once, equal to one by one;
* ``inputs`` — the inputs it accepts (:data:`REFERENCE`, :data:`FEEDFORWARD`,
  disturbances): the names ``run`` takes, ``reference`` for the position
  reference of the loop and the keyword names of the others;
* ``feedback`` — the feedback law that runs inside it (one of
  :data:`FEEDBACK_LAWS`: ``"pi"``, ``"pismc"``, ``"open"`` for none,
  ``"other"`` for a law piezotrack does not know).

A tracking method reads ``inputs`` and ``feedback`` before it runs anything
(:func:`piezotrack.methods.check_supports`). A plant that can rebuild itself
with another feedback law (the twin) also implements
:class:`ReconfigurablePlant`.
"""

from __future__ import annotations

import dataclasses
import logging
from typing import Any, Protocol, runtime_checkable

import numpy as np

from piezotrack.errors import DataError
from piezotrack.motion import MotionRange, limit_reference
from piezotrack.trajectory import Trajectory

log = logging.getLogger(__name__)


@dataclasses.dataclass(frozen=True)
class PlantLimits(MotionRange):
    """What a plant declares it can take: a :class:`~piezotrack.motion.MotionRange`
    plus the amplifier's voltage range.

    Attributes
    ----------
    stroke_um : (float, float)
        Lowest and highest commandable position, µm.
    velocity_um_s : float
        Largest reference speed, µm/s, measured with
        :func:`piezotrack.motion.step_rates`. The twin refuses a closed-loop
        reference faster than this (naming the sample), as a rig driver should.
    acceleration_um_s2 : float
        Largest reference acceleration, µm/s².
    voltage_V : (float, float)
        Amplifier output range, V.
    """

    stroke_um: tuple[float, float] = (0.0, 60.0)
    velocity_um_s: float = 5000.0
    acceleration_um_s2: float = 1e6
    voltage_V: tuple[float, float] = (-30.0, 150.0)

    @property
    def motion(self) -> MotionRange:
        """The range of motion alone (without the voltage range)."""
        return MotionRange(self.stroke_um, self.velocity_um_s, self.acceleration_um_s2)


#: The input name of the loop's position reference, µm.
REFERENCE = "reference"
#: The input name of a feed-forward voltage added to the controller output, V.
FEEDFORWARD = "feedforward_V"
#: Feedback laws a plant may declare: PI, PI sliding-mode, none (open loop), one piezotrack does not know.
FEEDBACK_LAWS = ("pi", "pismc", "open", "other")


@runtime_checkable
class Plant(Protocol):
    """Anything that plays a reference and returns the measurement."""

    @property
    def dt(self) -> float: ...

    @property
    def limits(self) -> PlantLimits: ...

    @property
    def inputs(self) -> frozenset[str]: ...

    @property
    def feedback(self) -> str: ...

    def reset(self, seed: int | None = None) -> None: ...

    def run(self, reference: np.ndarray, **inputs: np.ndarray) -> Trajectory: ...

    def run_batch(self, references: np.ndarray, **inputs: np.ndarray) -> list[Trajectory]: ...


@runtime_checkable
class ReconfigurablePlant(Plant, Protocol):
    """A plant that can make a copy of itself with another feedback law (the twin does).

    ``with_feedback(law, **gains)`` returns a new plant, equal but for its
    feedback law (one of :data:`FEEDBACK_LAWS` but ``"other"``) and the
    given gains (e.g. ``smc_gain_V``); its noise is seeded anew.
    """

    def with_feedback(self, law: str, **gains: Any) -> Plant: ...


def inside_plant_limits(
    reference: np.ndarray, plant: Plant, name: str | None = None, *, what: str = "the compensated reference"
) -> np.ndarray:
    """``reference`` kept inside ``plant``'s declared stroke and speed (µm), with a warning where it was not.

    What a method computes may leave the plant's limits: a model's stroke may be
    wider than the plant's (``stroke_um`` given, or the recordings' range and a
    margin), its slew limit (the fastest sample-to-sample step of its training
    references) may pass the plant's declared speed by a fraction of a percent,
    and an ILC's learned reference may outrun both near the stage's reach. The
    plant takes only its own: the reference is clamped into ``limits.stroke_um``
    and each step limited to ``limits.velocity_um_s`` times the sample time
    (:func:`~piezotrack.motion.limit_reference`). ``what`` and ``name`` name it
    in the warnings.
    """
    lo, hi = plant.limits.stroke_um
    named = (what, name or "the trajectory")  # the "%s of %s" that each warning opens with
    reference = np.asarray(reference, dtype=float)
    clamped = np.clip(reference, lo, hi)
    outside = int(np.count_nonzero(clamped != reference))
    if outside:
        log.warning(
            "%s of %s left the plant's stroke [%g, %g] µm at %d samples (%.4g .. %.4g µm); clamped into it",
            *named,
            lo,
            hi,
            outside,
            float(np.min(reference)),
            float(np.max(reference)),
        )
    limited = limit_reference(clamped, (lo, hi), plant.limits.velocity_um_s * plant.dt)
    slowed = int(np.count_nonzero(limited != clamped))
    if slowed:
        log.warning(
            "%s of %s was faster than the plant's %g µm/s at %d samples; slew-limited to it",
            *named,
            plant.limits.velocity_um_s,
            slowed,
        )
    return limited


#: How far outside its stroke a run's true position may go, as a fraction of the stroke's span each side,
#: before the run counts as out of control (an overshoot stays well inside; a limit cycle does not).
STROKE_EXCURSION = 0.25


def check_true_position(run: Trajectory, limits: PlantLimits, what: str = "the run") -> None:
    """Refuse a run whose true position went far outside the declared stroke (:class:`DataError`).

    Beyond :data:`STROKE_EXCURSION` of the stroke's span past either end the
    loop did not follow its reference (a limit cycle, an unstable gain): such
    a run is no measurement of the stage, and no training data. Runs without a
    ``true`` signal (a rig's) are not checked.
    """
    if "true" not in run.signals:
        return
    x = np.asarray(run["true"], dtype=float)
    lo, hi = limits.stroke_um
    margin = STROKE_EXCURSION * (hi - lo)
    out = ~((x >= lo - margin) & (x <= hi + margin))
    if out.any():
        k = int(np.argmax(np.where(out, np.abs(np.nan_to_num(x - np.clip(x, lo, hi), nan=np.inf)), -1.0)))
        raise DataError(
            f"{what}: the true position reached {x[k]:.4g} µm at t = {k * run.dt:.4g} s (sample {k}), more than "
            f"{STROKE_EXCURSION:.0%} of the span outside the plant's stroke [{lo:g}, {hi:g}] µm "
            f"({int(out.sum())} samples): the loop did not follow its reference (a limit cycle or an unstable "
            "controller), so nothing is written; lower the controller's gains (e.g. controller.smc_gain_V) "
            "or slow the reference down"
        )


def describe_plant(plant: object) -> str:
    """What a plant declares, in words: its type, inputs and feedback law (for error messages)."""
    inputs = getattr(plant, "inputs", None)
    feedback = getattr(plant, "feedback", None)
    listed = ", ".join(sorted(inputs)) if inputs is not None else "nothing (no 'inputs')"
    law = repr(feedback) if feedback is not None else "nothing (no 'feedback')"
    return f"{type(plant).__name__} declares inputs {listed} and feedback {law}"


def as_reference_array(
    reference: np.ndarray | Trajectory, limits: PlantLimits, dt: float, *, check_stroke: bool = True
) -> np.ndarray:
    """Validate a reference (array or Trajectory) for a plant; returns (n,) floats.

    Raises :class:`DataError` for a wrong sample rate, NaN/inf, or positions
    outside the declared stroke.
    """
    if isinstance(reference, Trajectory):
        if not np.isclose(reference.dt, dt, rtol=1e-6):
            raise DataError(
                f"reference is sampled at {reference.rate_hz:g} Hz but the plant runs at "
                f"{1 / dt:g} Hz; resample it to the plant's rate"
            )
        reference = reference["reference"]
    arr = np.asarray(reference, dtype=float)
    if arr.ndim != 1 or arr.size == 0:
        raise DataError(f"a reference must be a non-empty 1-D array, got shape {arr.shape}")
    bad = ~np.isfinite(arr)
    if bad.any():
        i = int(np.argmax(bad))
        raise DataError(f"reference sample {i} is {arr[i]}; every sample must be a finite number")
    if check_stroke:
        lo, hi = limits.stroke_um
        tol = 1e-9 * max(1.0, hi - lo)
        out = (arr < lo - tol) | (arr > hi + tol)
        if out.any():
            i = int(np.argmax(out))
            raise DataError(
                f"reference sample {i} is {arr[i]:.6g} µm, outside the stroke "
                f"[{lo:g}, {hi:g}] µm; scale or clip the trajectory into the stroke"
            )
    return arr
