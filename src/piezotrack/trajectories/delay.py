"""A known sensor delay: what the measurement must follow so that the stage follows the desired path.

A sensor that reads ``d`` seconds late reports ``y(t - d)``. A compensator that makes the
measurement follow ``yd`` leaves the stage itself ``d`` ahead of ``yd``: at 50 rad/s on a
±30 µm sine, 0.5 ms is 0.75 µm at the zero crossings. Making the measurement follow ``yd``
delayed by ``d`` puts the stage on ``yd``: :func:`desired_for_delay` gives that trajectory,
which is what a compensator is then given (``piezotrack compensate --sensor-delay-ms``).

>>> import numpy as np
>>> from piezotrack.trajectory import Trajectory
>>> d = desired_for_delay(Trajectory(1e-3, {"desired": np.arange(5.0)}), 2e-3)
>>> d["desired"].tolist()
[-2.0, -1.0, 0.0, 1.0, 2.0]
>>> desired_for_delay(Trajectory(1e-3, {"desired": np.full(4, 3.0)}), 0.5e-3)["desired"].tolist()
[3.0, 3.0, 3.0, 3.0]
"""

from __future__ import annotations

import math

import numpy as np

from piezotrack.errors import ConfigError
from piezotrack.trajectory import Trajectory

__all__ = ["MAX_DELAY_S", "delayed", "desired_for_delay"]

#: The longest sensor delay taken, s (longer is a setting in the wrong unit, not a sensor).
MAX_DELAY_S = 0.1


def delayed(x: np.ndarray, delay_s: float, dt: float) -> np.ndarray:
    """``x(t - delay_s)`` at the samples of ``x``: linear interpolation, and before the start the first
    sample's motion continued backwards (a trajectory at rest stays at rest; one that starts moving
    keeps its speed, so the delay adds no jump in acceleration)."""
    if isinstance(delay_s, bool) or not (math.isfinite(delay_s) and 0 <= delay_s <= MAX_DELAY_S):
        raise ConfigError(
            f"a sensor delay must be a number of seconds in [0, {MAX_DELAY_S:g}], got {delay_s!r}; "
            "give it in seconds here (--sensor-delay-ms takes milliseconds)"
        )
    x = np.asarray(x, dtype=float)
    if delay_s == 0:
        return x.copy()
    t = np.arange(x.size) * dt
    back = t - delay_s
    out = np.interp(back, t, x)
    slope = (x[1] - x[0]) / dt if x.size > 1 else 0.0
    early = back < 0
    out[early] = x[0] + slope * back[early]
    return out


def desired_for_delay(desired: Trajectory, delay_s: float) -> Trajectory:
    """``desired`` with its ``desired`` signal delayed by the sensor's ``delay_s``: what the measured
    position must follow for the stage to follow the original (see the module notes)."""
    return desired.with_signals(desired=delayed(desired["desired"], delay_s, desired.dt))
