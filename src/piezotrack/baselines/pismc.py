"""PI-PISMC: an inverse Prandtl-Ishlinskii feed-forward with PI sliding-mode feedback.

The seed paper's second baseline (its Table 3). Two parts:

* **feed-forward** — a :class:`PrandtlIshlinskii` model identified in open
  loop; its analytic inverse turns the desired position into a voltage;
* **feedback** — a PI controller plus a sliding-mode term,
  ``u = PI(e) + K sat((e + lambda ∫e) / phi)``, in place of the plain PI.
  The twin implements this law itself (``controller.kind = "pismc"``); this
  module only chooses its gains (:func:`pismc_config`).

The feed-forward is added to the controller output. A closed loop starts at
rest with its integrator already holding the voltage for ``desired[0]``, so
the feed-forward is taken relative to its first value,
``ff = P^-1[yd] - P^-1[yd](0)``: the integrator keeps the DC part and the
slow creep, the feed-forward supplies the dynamic part, which the feedback
alone could only follow with the loop's ~3.5 ms lag.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence

import numpy as np

from piezotrack.baselines.prandtl_ishlinskii import DEFAULT_THRESHOLDS_V, PrandtlIshlinskii
from piezotrack.errors import DataError
from piezotrack.estimator import Estimator
from piezotrack.methods.contract import (
    PLANT,
    RECORDINGS,
    UnsupportedPlantError,
    check_fitted,
    open_loop_plant,
    play_feedforward,
    register,
    with_drive_voltage,
)
from piezotrack.plant import FEEDFORWARD, Plant, ReconfigurablePlant, describe_plant
from piezotrack.trajectory import Trajectory
from piezotrack.twin import PlantConfig

__all__ = ["PIPISMC", "identification_voltage", "pismc_config", "pismc_gains"]

logger = logging.getLogger(__name__)


def identification_voltage(
    dt: float, *, frequency_hz: float = 1.0, cycles: int = 6, low_V: float = 0.0, high_V: float = 150.0
) -> np.ndarray:
    """A full-range sine from ``low_V`` to ``high_V`` and back, starting at ``low_V``.

    Returns
    -------
    ndarray of shape (round(cycles / (frequency_hz * dt)),), V

    Examples
    --------
    >>> v = identification_voltage(1e-3, cycles=2)
    >>> v.shape, float(v[0]), float(v.max())
    ((2000,), 0.0, 150.0)
    """
    n = int(round(cycles / (frequency_hz * dt)))
    phase = 2 * np.pi * frequency_hz * dt * np.arange(n)
    return low_V + 0.5 * (high_V - low_V) * (1.0 - np.cos(phase))


#: The keywords of :func:`pismc_gains`: the PI sliding-mode law's gains (each also a :class:`PIPISMC` parameter).
_GAIN_NAMES = ("smc_lambda_per_s", "smc_gain_V", "smc_boundary_um", "kp_V_per_um", "ti_s")


def pismc_gains(
    *,
    smc_lambda_per_s: float,
    smc_gain_V: float,
    smc_boundary_um: float,
    kp_V_per_um: float | None = None,
    ti_s: float | None = None,
) -> dict[str, float]:
    """The controller fields of the PI sliding-mode law (``kind`` aside); None gains are left out.

    >>> pismc_gains(smc_lambda_per_s=3000.0, smc_gain_V=0.5, smc_boundary_um=2.0, ti_s=None)
    {'smc_lambda_per_s': 3000.0, 'smc_gain_V': 0.5, 'smc_boundary_um': 2.0}
    """
    gains = {
        "smc_lambda_per_s": smc_lambda_per_s,
        "smc_gain_V": smc_gain_V,
        "smc_boundary_um": smc_boundary_um,
        "kp_V_per_um": kp_V_per_um,
        "ti_s": ti_s,
    }
    return {k: v for k, v in gains.items() if v is not None}


def pismc_config(config: PlantConfig, **gains: float | None) -> PlantConfig:
    """``config`` with its feedback switched to the PI sliding-mode law and these gains (:func:`pismc_gains`).

    ``kp_V_per_um`` and ``ti_s`` of None keep the config's PI gains.

    >>> pismc_config(PlantConfig(), smc_lambda_per_s=3000.0, smc_gain_V=0.5,
    ...              smc_boundary_um=2.0).controller.kind
    'pismc'
    """
    return config.replace(controller={"kind": "pismc", **pismc_gains(**gains)})


@register("pi_pismc")
class PIPISMC(Estimator):
    """Inverse-PI feed-forward plus PI sliding-mode feedback.

    Parameters
    ----------
    thresholds : sequence of float, V
        Play-operator thresholds of the PI model.
    smc_lambda_per_s, smc_gain_V, smc_boundary_um : float
        Sliding surface ``s = e + lambda ∫e`` (1/s), switching gain ``K`` (V)
        and boundary layer ``phi`` (µm) of ``K sat(s / phi)``. The defaults
        were tuned on the default twin with the feed-forward on: they lower
        erms by up to 10 % against the feed-forward on plain PI (the
        feed-forward does the work). With ``phi`` = 20 µm the term is linear
        for the small errors left (it adds ``K/phi`` to Kp and
        ``K lambda/phi`` to Ki) and switches only on large ones.
    kp_V_per_um, ti_s : float or None
        PI gains of the feedback; None keeps the plant's.
    identification_hz, identification_cycles : float, int
        The open-loop identification drive, a 0-150 V sine
        (:func:`identification_voltage`).
    skip_s : float
        Start of the identification record left out of the fit (virgin curve
        and creep transient), s.
    seed : int or None
        Seeds the twins this method builds (open loop for :meth:`fit`, PISMC
        for :meth:`track`); None draws fresh noise.

    Attributes
    ----------
    model_ : PrandtlIshlinskii
        The identified hysteresis model.
    identification_ : Trajectory
        The open-loop record it was fitted on (``voltage``, ``actual``).

    Notes
    -----
    ``fit`` takes a plant that can be run in open loop (one declaring
    ``feedback == "open"`` and a ``feedforward_V`` input, or a
    :class:`~piezotrack.plant.ReconfigurablePlant` such as the twin, rebuilt
    in open loop here), on which it plays the identification drive, or an
    open-loop recording (a Trajectory with ``voltage`` and ``actual``) from
    any plant.

    ``track`` needs the PI sliding-mode feedback inside the plant and a
    feed-forward input. A reconfigurable plant running another controller is
    rebuilt with :meth:`closed_loop` (seeded with ``seed``); a plant that
    declares ``feedback == "pismc"`` is used as given (its own gains and
    seed); any other is refused before it runs.

    Examples
    --------
    >>> from piezotrack.twin import TwinPlant
    >>> method = PIPISMC(identification_cycles=3, seed=0).fit(TwinPlant())
    >>> t = np.arange(3000) * 1e-4
    >>> desired = Trajectory(1e-4, {"desired": 30 + 10 * np.sin(20 * t)})
    >>> run = method.track(TwinPlant(), desired)
    >>> sorted(run.signals)
    ['actual', 'desired', 'feedforward', 'reference', 'true', 'voltage']
    """

    name = "pi_pismc"
    display_name = "PI-PISMC"
    commands = FEEDFORWARD
    needs_feedback = ("pismc",)
    fits_on = (PLANT, RECORDINGS)
    tiny_params: dict = {"identification_hz": 2.0, "identification_cycles": 3, "skip_s": 0.5, "seed": 3}

    def __init__(
        self,
        thresholds: Sequence[float] = DEFAULT_THRESHOLDS_V,
        *,
        smc_lambda_per_s: float = 3000.0,
        smc_gain_V: float = 5.0,
        smc_boundary_um: float = 20.0,
        kp_V_per_um: float | None = None,
        ti_s: float | None = None,
        identification_hz: float = 1.0,
        identification_cycles: int = 6,
        skip_s: float = 1.0,
        seed: int | None = None,
    ) -> None:
        self.store_params(locals())

    def _seeded(self, plant: Plant) -> Plant:
        if self.seed is not None:
            plant.reset(seed=self.seed)
        return plant

    def fit(self, source: Plant | Trajectory | Sequence[Trajectory], *, progress: bool = False) -> PIPISMC:
        """Identify the PI model on a plant in open loop, or on an open-loop recording (or a list of one)."""
        if isinstance(source, (list, tuple)) and len(source) == 1:
            source = source[0]
        if isinstance(source, (list, tuple)):
            raise DataError(
                f"PIPISMC identifies its model on one open-loop recording, got {len(source)}; join them or pick one"
            )
        if isinstance(source, Trajectory):
            record = source
        elif (plant := open_loop_plant(source)) is not None:
            plant = self._seeded(plant)
            drive = identification_voltage(
                plant.dt, frequency_hz=self.identification_hz, cycles=self.identification_cycles
            )
            # this run's drive is its voltage where the plant (a rig) records no amplifier voltage
            record = with_drive_voltage(plant.run(np.zeros_like(drive), feedforward_V=drive))
        else:
            raise UnsupportedPlantError(
                "PIPISMC.fit takes a plant it can run in open loop (feedback 'open', or one that can "
                "switch its feedback, as the twin) or an open-loop recording (a Trajectory with 'voltage' "
                f"and 'actual'), got {describe_plant(source) if isinstance(source, Plant) else type(source).__name__}"
            )
        skip = int(round(self.skip_s / record.dt))
        if skip >= record.n:
            raise DataError(
                f"skip_s={self.skip_s} s covers the whole {record.duration:g} s identification "
                "record; lower skip_s or record longer"
            )
        self.model_ = PrandtlIshlinskii(self.thresholds).fit(record["voltage"], record["actual"], skip=skip)
        self.identification_ = record
        logger.info(
            "PI model identified: weights %s µm/V, residual %.3f µm rms",
            np.round(self.model_.weights_, 4),
            self.model_.rms_residual_,
        )
        return self

    def closed_loop(self, plant: ReconfigurablePlant) -> Plant:
        """``plant`` rebuilt with this method's PI sliding-mode feedback (seeded with ``seed``)."""
        gains = pismc_gains(**{name: getattr(self, name) for name in _GAIN_NAMES})
        plant = plant.with_feedback("pismc", **gains)
        if self.seed is not None:
            plant.reset(seed=self.seed)
        return plant

    def feedforward(self, desired_um: np.ndarray) -> np.ndarray:
        """Feed-forward voltage (V, shape (n,)) for a desired position (µm, shape (n,)).

        The inverse PI model's voltage relative to its first sample (see the
        module notes).
        """
        check_fitted(self, "model_")
        voltage = self.model_.inverse(desired_um)
        return voltage - voltage[0]

    def track(self, plant: Plant, desired: Trajectory, *, allow_extrapolation: bool = False) -> Trajectory:
        """Play ``desired`` with the feed-forward on the plant's PISMC loop (the PI inverse has no envelope)."""
        check_fitted(self, "model_")
        if getattr(plant, "feedback", None) != "pismc" and isinstance(plant, ReconfigurablePlant):
            plant = self.closed_loop(plant)
        return play_feedforward(self, plant, desired, self.feedforward)
