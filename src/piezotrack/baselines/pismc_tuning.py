"""PI-PISMC's sliding-mode gains tuned on a plant: Nelder-Mead on the tracking error.

:class:`~piezotrack.baselines.pismc.PIPISMC` adds ``K sat((e + lambda ∫e) / phi)`` to the
PI loop; its three gains (``smc_lambda_per_s``, ``smc_gain_V``, ``smc_boundary_um``,
:data:`GAINS`) decide how much it gains over the feed-forward on plain PI.
:func:`tune_pismc_gains` searches them on any plant that can rebuild itself with other
feedback gains (a :class:`~piezotrack.plant.ReconfigurablePlant`, such as the twin):
the inverse Prandtl-Ishlinskii model is identified once, then Nelder-Mead (scipy) in log
space minimises the rms over the tuning trajectories of their erms (measured output).
:func:`tune_pismc_gains_from` does so from several starts (:data:`STARTS`), because the
error can be flat along a ridge of gains; :func:`best_tuning` keeps the lowest.

Tune on trajectories that are not the tests: :func:`tuning_references` gives references
of ``piezotrack excite``'s kind on the plant's range of motion, which reach the speeds of
the paper's test sines without being sines; :func:`tuning_multisine` a 0.5-10 Hz multisine.

Examples
--------
>>> import numpy as np
>>> from piezotrack.baselines.pismc import PIPISMC
>>> from piezotrack.trajectory import Trajectory
>>> from piezotrack.twin import TwinPlant
>>> plant = TwinPlant()
>>> t = np.arange(3000) * plant.dt
>>> desired = [Trajectory(plant.dt, {"desired": 30 + 10 * np.sin(40 * t)})]
>>> method = PIPISMC(identification_cycles=2, seed=0).fit(plant)
>>> found = tune_pismc_gains(plant, desired, start=(300.0, 0.5, 50.0), evals=12, skip_s=0.05, method=method)
>>> sorted(found.gains) == sorted(GAINS), found.erms_um <= found.start_erms_um
(True, True)
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Sequence

import numpy as np

from piezotrack.analysis.metrics import tracking_errors
from piezotrack.baselines.pismc import PIPISMC
from piezotrack.methods.contract import UnsupportedPlantError
from piezotrack.plant import Plant, ReconfigurablePlant, describe_plant
from piezotrack.trajectories import families
from piezotrack.trajectories.excitation import plant_references
from piezotrack.trajectory import Trajectory

__all__ = [
    "GAINS",
    "REFUSED_LOSS",
    "STARTS",
    "PismcTuning",
    "best_tuning",
    "tracking_loss",
    "tune_pismc_gains",
    "tune_pismc_gains_from",
    "tuning_multisine",
    "tuning_references",
]

#: The tuned gains, in the order of a start: lambda (1/s), K (V), phi (µm).
GAINS = ("smc_lambda_per_s", "smc_gain_V", "smc_boundary_um")
#: Starting gains of :func:`tune_pismc_gains_from` (lambda 1/s, K V, phi µm): PIPISMC's defaults first.
STARTS: tuple[tuple[float, float, float], ...] = (
    (3000.0, 5.0, 20.0),
    (1000.0, 15.0, 6.0),
    (300.0, 5.0, 2.0),
    (10000.0, 50.0, 30.0),
)
#: The loss of a gain set the plant refuses or on which a run diverges, µm (far above any erms).
REFUSED_LOSS = 1e3


@dataclasses.dataclass(frozen=True)
class PismcTuning:
    """One tuning's outcome.

    Attributes
    ----------
    gains : dict of str to float
        The tuned gains (:data:`GAINS`), the keyword arguments of :class:`PIPISMC`.
    erms_um : float
        The tuning loss at ``gains``: the rms over the tuning trajectories of their erms, µm.
    start : dict of str to float
        The gains the search started from.
    start_erms_um : float
        The tuning loss at ``start``, µm.
    evaluations : int
        Tuning losses computed (each runs every tuning trajectory once).
    """

    gains: dict[str, float]
    erms_um: float
    start: dict[str, float]
    start_erms_um: float
    evaluations: int


def tuning_references(plant: Plant, *, count: int = 6, duration_s: float = 3.0, seed: int = 11) -> list[Trajectory]:
    """``count`` references of ``piezotrack excite --plant``'s kind on ``plant`` (``duration_s`` each).

    They span the plant's working range at the excitation's cycle of speeds (about 80 to
    2,200 µm/s on the ``paper`` preset), the test sines' speeds included; none is a sine.
    """
    refs = plant_references(count, duration_s, 1 / plant.dt, plant.limits.motion, seed=seed)
    return [Trajectory(plant.dt, {"desired": r}, name=f"tuning excitation {i}") for i, r in enumerate(refs)]


def tuning_multisine(plant: Plant, *, duration_s: float = 3.0, seed: int = 11) -> Trajectory:
    """A multisine at 0.5, 1.5, 3, 6 and 10 Hz on 5-55 µm (``duration_s``, random phases), none of the test sines."""
    rate_hz = 1 / plant.dt
    x = families.multisine(duration_s, rate_hz, frequencies_hz=(0.5, 1.5, 3.0, 6.0, 10.0), seed=seed)
    return Trajectory(plant.dt, {"desired": x}, name="tuning multisine")


def tracking_loss(method: PIPISMC, plant: Plant, desired: Sequence[Trajectory], *, skip_s: float = 0.5) -> float:
    """The rms over ``desired`` of the erms (measured output, the first ``skip_s`` not scored) of
    ``method`` at its current gains, µm; :data:`REFUSED_LOSS` where the plant refuses the gains or a
    run diverges."""
    squares = []
    for d in desired:
        try:
            run = method.track(plant, d)
        except ValueError:  # an unstable gain set is refused (ConfigError) or diverges (DataError)
            return REFUSED_LOSS
        squares.append(tracking_errors(d["desired"], run["actual"], dt=d.dt, skip_s=skip_s).erms_um ** 2)
    return float(np.sqrt(np.mean(squares)))


def _check_plant(plant: Plant) -> None:
    if not isinstance(plant, ReconfigurablePlant):
        raise UnsupportedPlantError(
            "tuning PI-PISMC's gains rebuilds the plant with each gain set (a ReconfigurablePlant's "
            f"with_feedback, as the twin has); {describe_plant(plant)}"
        )


def tune_pismc_gains(
    plant: Plant,
    desired: Sequence[Trajectory],
    *,
    start: Sequence[float] | None = None,
    evals: int = 300,
    skip_s: float = 0.5,
    seed: int = 0,
    method: PIPISMC | None = None,
) -> PismcTuning:
    """PI-PISMC's sliding-mode gains that minimise :func:`tracking_loss` on ``desired``.

    Parameters
    ----------
    plant : ReconfigurablePlant
        The plant to tune on (e.g. :class:`~piezotrack.twin.TwinPlant`); every evaluation
        rebuilds it with the gains tried (``with_feedback("pismc", ...)``), seeded with ``seed``.
    desired : sequence of Trajectory
        The tuning trajectories (a ``desired`` signal each, at the plant's rate); not the tests.
    start : (float, float, float), optional
        Starting gains (lambda 1/s, K V, phi µm); default: ``method``'s gains (PIPISMC's defaults).
    evals : int
        Most loss evaluations; Nelder-Mead stops sooner once converged (gains within 1 % and
        the loss within 1e-4 µm).
    skip_s : float
        Start of each trajectory left out of its erms, s.
    seed : int
        Seeds the identification and every run (with ``method``, its own seed does).
    method : PIPISMC, optional
        An identified PI-PISMC to tune (it is copied, not changed); default
        ``PIPISMC(seed=seed)`` identified on ``plant``. Giving one saves identifying again
        for each start.

    Returns
    -------
    PismcTuning

    Raises
    ------
    UnsupportedPlantError
        If ``plant`` cannot rebuild itself with other gains.
    """
    from scipy.optimize import minimize

    _check_plant(plant)
    if not desired:
        raise ValueError("tune_pismc_gains needs at least one tuning trajectory")
    tuned = copy.copy(method) if method is not None else PIPISMC(seed=seed).fit(plant)
    first = np.asarray(start if start is not None else [getattr(tuned, g) for g in GAINS], dtype=float)
    if first.shape != (len(GAINS),) or not np.all(np.isfinite(first) & (first > 0)):
        raise ValueError(f"start must be {len(GAINS)} positive gains {GAINS}, got {start!r}")
    x0 = np.log(first)
    seen: dict[bytes, float] = {}

    def loss(theta: np.ndarray) -> float:
        key = np.asarray(theta, dtype=float).tobytes()
        if key not in seen:
            for name, value in zip(GAINS, np.exp(theta), strict=True):
                setattr(tuned, name, float(value))  # the model is identified once; only the feedback changes
            seen[key] = tracking_loss(tuned, plant, desired, skip_s=skip_s)
        return seen[key]

    start_loss = loss(x0)
    result = minimize(loss, x0, method="Nelder-Mead", options={"maxfev": evals, "xatol": 1e-2, "fatol": 1e-4})
    best = (result.x, float(result.fun)) if float(result.fun) <= start_loss else (x0, start_loss)
    return PismcTuning(
        gains=dict(zip(GAINS, (float(v) for v in np.exp(best[0])), strict=True)),
        erms_um=best[1],
        start=dict(zip(GAINS, (float(v) for v in first), strict=True)),
        start_erms_um=start_loss,
        evaluations=len(seen),
    )


def tune_pismc_gains_from(
    plant: Plant,
    desired: Sequence[Trajectory],
    starts: Sequence[Sequence[float]] = STARTS,
    *,
    seed: int = 0,
    method: PIPISMC | None = None,
    **options: float,
) -> list[PismcTuning]:
    """:func:`tune_pismc_gains` from each of ``starts`` (one identification for all); one result each.

    ``options`` are :func:`tune_pismc_gains`'s ``evals`` and ``skip_s``.
    """
    _check_plant(plant)
    method = method if method is not None else PIPISMC(seed=seed).fit(plant)
    return [tune_pismc_gains(plant, desired, start=s, seed=seed, method=method, **options) for s in starts]


def best_tuning(tunings: Sequence[PismcTuning]) -> PismcTuning:
    """The tuning of the lowest loss (the first on a tie)."""
    return min(tunings, key=lambda t: t.erms_um)
