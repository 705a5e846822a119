"""The plant contract: whatever turns a reference into a measured position.

The twin (:class:`piezotrack.twin.TwinPlant`), a replayed recording and a
real rig behind a driver all look the same to the rest of piezotrack:

* ``dt`` — the sample time of the servo loop, s;
* ``limits`` — the declared :class:`PlantLimits`;
* ``reset(seed)`` — the only place randomness is seeded;
* ``run(reference, ...)`` — play one reference (µm) and return a
  :class:`~piezotrack.trajectory.Trajectory` with at least ``reference`` and
  ``actual`` (and, where known, ``true`` and ``voltage``);
* ``run_batch(references, ...)`` — many at once, equal to one by one.
"""

from __future__ import annotations

import dataclasses
from typing import Protocol, runtime_checkable

import numpy as np

from piezotrack.errors import DataError
from piezotrack.motion import MotionRange
from piezotrack.trajectory import Trajectory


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
        :func:`piezotrack.motion.derivatives`. The twin refuses a closed-loop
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


@runtime_checkable
class Plant(Protocol):
    """Anything that plays a reference and returns the measurement."""

    @property
    def dt(self) -> float: ...

    @property
    def limits(self) -> PlantLimits: ...

    def reset(self, seed: int | None = None) -> None: ...

    def run(self, reference: np.ndarray, **inputs: np.ndarray) -> Trajectory: ...

    def run_batch(self, references: np.ndarray, **inputs: np.ndarray) -> list[Trajectory]: ...


def as_reference_array(reference: np.ndarray | Trajectory, limits: PlantLimits, dt: float,
                       *, check_stroke: bool = True) -> np.ndarray:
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
                f"reference sample {i} is {arr[i]:.6g} um, outside the stroke "
                f"[{lo:g}, {hi:g}] um; scale or clip the trajectory into the stroke"
            )
    return arr
