"""PID: the plant's own loop, given the desired trajectory as its reference unchanged.

The identity among the reference methods: what every other method is
compared with ("PID" in the seed paper's tables). It learns nothing; ``fit``
only records that it was called, so it keeps the manners of the others
(``track`` before ``fit`` is an error) and runs through the same code.

Examples
--------
>>> import numpy as np
>>> from piezotrack.twin import TwinPlant
>>> plant = TwinPlant()
>>> plant.reset(seed=0)
>>> desired = Trajectory(plant.dt, {"desired": np.full(200, 30.0)})
>>> run = PID().fit(plant).track(plant, desired)
>>> bool(np.array_equal(run["reference"], desired["desired"]))
True
"""

from __future__ import annotations

from typing import Any

from piezotrack.estimator import Estimator
from piezotrack.methods.contract import NOTHING, check_fitted, check_supports, desired_signal, register
from piezotrack.plant import REFERENCE, Plant
from piezotrack.trajectory import Trajectory

__all__ = ["PID"]


@register("pid")
class PID(Estimator):
    """Run the desired trajectory as the reference of the plant's own (PI) loop.

    Attributes
    ----------
    fitted_ : bool
        True once :meth:`fit` ran.
    """

    name = "pid"
    display_name = "PID"
    commands = REFERENCE
    needs_feedback = None
    fits_on = (NOTHING,)
    tiny_params: dict = {}

    def __init__(self) -> None:
        pass

    def fit(self, source: Any = None, *, progress: bool = False) -> PID:
        """Nothing to learn: any source (a plant, recordings, or None) is accepted; returns ``self``."""
        self.fitted_ = True
        return self

    def track(self, plant: Plant, desired: Trajectory, *, allow_extrapolation: bool = False) -> Trajectory:
        """Play ``desired`` as the reference; the recording with ``desired`` added (no envelope to leave)."""
        check_fitted(self, "fitted_")
        check_supports(self, plant)
        yd = desired_signal(desired, plant)
        return plant.run(yd).with_signals(desired=yd)
