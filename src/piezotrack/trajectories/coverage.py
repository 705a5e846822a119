"""The range of motion a trajectory or a data set covers.

:func:`coverage` measures the :class:`~piezotrack.motion.MotionRange` of one
or many trajectories (with :func:`piezotrack.motion.derivatives`, the one
derivative every range check uses) plus the spread of their speed;
:meth:`Coverage.covers` says whether a data set's range holds another's,
e.g. whether training data cover the trajectories a model will be asked to
track. A model trained on references enforces exactly ``coverage(...).motion``
widened by its tolerance (:class:`piezotrack.learn.model.Envelope`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from piezotrack.errors import DataError
from piezotrack.motion import MotionRange, derivatives

__all__ = ["Coverage", "coverage", "derivatives"]


@dataclasses.dataclass(frozen=True)
class Coverage:
    """The range of motion a data set covers, and how its speed is spread.

    Attributes
    ----------
    motion : MotionRange
        Stroke, largest ``|v|`` and largest ``|a|`` over all samples.
    velocity_p01_um_s, velocity_p99_um_s : float
        1st and 99th percentiles of ``|v|`` over all samples, µm/s.
    n : int
        Number of samples.

    The flat names of the report (:meth:`as_dict`, the ``excite`` coverage
    file) are read-only views of ``motion``: ``position_min_um``,
    ``position_max_um``, ``velocity_max_um_s``, ``acceleration_max_um_s2``.
    """

    motion: MotionRange
    velocity_p01_um_s: float
    velocity_p99_um_s: float
    n: int

    @property
    def position_min_um(self) -> float:
        return float(self.motion.stroke_um[0])

    @property
    def position_max_um(self) -> float:
        return float(self.motion.stroke_um[1])

    @property
    def velocity_max_um_s(self) -> float:
        return float(self.motion.velocity_um_s)

    @property
    def acceleration_max_um_s2(self) -> float:
        return float(self.motion.acceleration_um_s2)

    def covers(self, other: Coverage | MotionRange) -> bool:
        """Whether ``other``'s positions, velocities and accelerations lie within these.

        Examples
        --------
        >>> wide = Coverage(MotionRange((0.0, 60.0), 2000.0, 1e5), 1.0, 1500.0, 10)
        >>> narrow = Coverage(MotionRange((5.0, 55.0), 1500.0, 8e4), 0.5, 1400.0, 10)
        >>> wide.covers(narrow), narrow.covers(wide)
        (True, False)
        """
        return self.motion.covers(other.motion if isinstance(other, Coverage) else other)

    def as_dict(self) -> dict[str, float | int]:
        """The figures as a flat JSON-ready dict (the ``excite`` coverage file's keys)."""
        return {
            "position_min_um": self.position_min_um,
            "position_max_um": self.position_max_um,
            "velocity_max_um_s": self.velocity_max_um_s,
            "acceleration_max_um_s2": self.acceleration_max_um_s2,
            "velocity_p01_um_s": float(self.velocity_p01_um_s),
            "velocity_p99_um_s": float(self.velocity_p99_um_s),
            "n": int(self.n),
        }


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
            raise DataError(f"trajectory {i} must be 1-D with at least 3 samples, got shape {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise DataError(f"trajectory {i} contains NaN or infinite positions")
    speed = np.abs(np.concatenate([derivatives(a, dt)[0] for a in arrays]))
    p01, p99 = np.percentile(speed, [1.0, 99.0])
    return Coverage(
        motion=MotionRange.covering(arrays, dt),
        velocity_p01_um_s=float(p01),
        velocity_p99_um_s=float(p99),
        n=int(speed.size),
    )
