"""The range of motion a trajectory or a data set covers.

:func:`coverage` measures position extremes, velocity and acceleration
(central differences) of one or many trajectories; :meth:`Coverage.covers`
says whether a data set's range holds another's, e.g. whether training data
cover the trajectories a model will be asked to track.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from piezotrack.errors import DataError

__all__ = ["Coverage", "coverage", "derivatives"]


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


def derivatives(x: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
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
    speeds, accels = zip(*(derivatives(a, dt) for a in arrays), strict=True)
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
