"""Adding a tracking method: a constant-gain feed-forward beside the twin's PI loop.

The method learns one number, the inverse of the plant's static gain
(V per µm) from a slow open-loop voltage ramp, and adds
``gain * (yd - yd[0])`` to the controller output. It is scored by the same
function as the paper's methods (:func:`piezotrack.methods.score`) beside PID
on a 30 rad/s sine. Run: ``python examples/toy_feedforward.py``.
"""

import numpy as np

from piezotrack.estimator import Estimator
from piezotrack.methods import PLANT, check_fitted, check_supports, desired_signal, fit_method, make, register, score
from piezotrack.plant import FEEDFORWARD
from piezotrack.trajectory import Trajectory
from piezotrack.twin import TwinPlant


@register("constant_gain")
class ConstantGain(Estimator):
    """Feed-forward ``gain_ * (yd - yd[0])``, V, with ``gain_`` the inverse static gain, V/µm."""

    display_name = "constant gain"  # the name tables show
    commands = FEEDFORWARD  # adds a voltage beside the loop (a reference method would say REFERENCE)
    needs_feedback = None  # any feedback law
    fits_on = (PLANT,)  # what fit takes: a plant (others: recordings, trials, nothing)
    tiny_params = {"ramp_s": 0.1}  # a configuration piezotrack.checks.check_method fits in a moment

    def __init__(self, ramp_V: float = 100.0, ramp_s: float = 0.5) -> None:
        self.store_params(locals())  # the constructor only stores its arguments

    def fit(self, source, *, progress: bool = False):
        """``source``: a plant that can be switched to open loop (the twin)."""
        plant = source.with_feedback("open")
        drive = np.linspace(0.0, self.ramp_V, int(self.ramp_s / plant.dt))
        run = plant.run(np.zeros_like(drive), feedforward_V=drive)
        self.gain_ = 1.0 / np.polyfit(drive, run["actual"], 1)[0]
        return self

    def feedforward(self, desired_um: np.ndarray) -> np.ndarray:
        """The voltage it adds for desired positions, V (a feed-forward method's one extra member)."""
        check_fitted(self, "gain_")
        return self.gain_ * (desired_um - desired_um[0])

    def track(self, plant, desired: Trajectory, *, allow_extrapolation: bool = False) -> Trajectory:
        check_supports(self, plant)
        yd = desired_signal(desired, plant)
        return plant.run(yd, feedforward_V=self.feedforward(yd)).with_signals(desired=yd)


if __name__ == "__main__":
    plant = TwinPlant()
    t = np.arange(int(2 * 2 * np.pi / 30 / plant.dt)) * plant.dt
    desired = Trajectory(plant.dt, {"desired": 30 + 10 * np.sin(30 * t - np.pi / 2)}, name="sine 30 rad/s")
    for name in ("pid", "constant_gain"):
        plant.reset(seed=0)
        method = fit_method(make(name), plant=plant)
        _, errors = score(method, plant, desired, skip_s=2 * np.pi / 30)
        print(f"{name:>14s} erms {errors.erms_um:.4f} µm")
