"""Iterative learning control: learn one trajectory's reference by repeating it.

Both methods keep the plant's closed loop and learn the *reference* it is
given, trial after trial, on one desired trajectory ``yd``:

* :class:`ILC`, a standard well-tuned ILC, the strong reference:
  ``u_{j+1}(k) = Q[u_j(k) + L e_j(k + p)]`` with ``u_0 = yd``,
  ``e_j = yd - y_j`` (measured), a phase lead of ``p`` samples (about the
  loop's delay), a learning gain ``L`` and a zero-phase Butterworth low-pass
  ``Q`` (``scipy.signal.filtfilt``); ``e_j(k + p) = 0`` past the end.
* :class:`RBFILC`, the seed paper's RBF-network ILC (its Eq. 21): the
  reference is ``r(k) = yd(k) + S(Z(k)) W`` with Gaussian radial basis
  functions ``S`` of ``Z(k) = (yd(k), ẏd(k))``, each scaled to [-1, 1] over
  the trajectory, on a square grid of centres; after each trial
  ``W <- W - alpha eps^T S(Z)`` with ``eps = y - yd`` (µm, the whole trial's
  samples, optionally advanced by a lead) and ``S(Z)`` the (n, m) matrix of
  basis values, i.e. the sample-by-sample update
  ``W <- W - alpha eps(k) S(Z(k))`` summed over the trial.

Every trial's reference is kept inside the plant's declared stroke and speed
(:func:`~piezotrack.plant.inside_plant_limits`, with a warning where it was not):
near the stage's reach the learned reference would outrun them.

``fit(Trials(plant, desired))`` runs the trials; ``track(plant, desired)`` replays the
learned reference and refuses any other desired trajectory: what an ILC
learns belongs to one trajectory, and a new one needs new trials.
"""

from __future__ import annotations

import logging
from typing import TypeVar

import numpy as np
from scipy.signal import butter, filtfilt

from piezotrack.analysis.metrics import tracking_errors
from piezotrack.errors import DataError
from piezotrack.estimator import Estimator
from piezotrack.methods.contract import (
    TRIALS,
    Trials,
    UnsupportedPlantError,
    check_fitted,
    check_supports,
    desired_signal,
    register,
)
from piezotrack.plant import REFERENCE, Plant, inside_plant_limits
from piezotrack.trajectory import Trajectory

__all__ = ["ILC", "RBFILC"]

logger = logging.getLogger(__name__)

_L = TypeVar("_L", bound="_TrialLearner")


def _advance(x: np.ndarray, samples: int) -> np.ndarray:
    """``x(k + samples)``, zero past the end."""
    if samples == 0:
        return x
    out = np.zeros_like(x)
    out[: x.size - samples] = x[samples:]
    return out


class _TrialLearner(Estimator):
    """Shared fit/track bookkeeping of the ILCs (subclasses define ``_learn``)."""

    commands = REFERENCE
    needs_feedback = None
    fits_on = (TRIALS,)
    tiny_params: dict = {"trials": 2}
    trials: int
    lead_samples: int

    def _check_common(self, n: int) -> None:
        if int(self.trials) != self.trials or self.trials < 1:
            raise DataError(f"trials must be a positive whole number, got {self.trials!r}")
        if int(self.lead_samples) != self.lead_samples or not 0 <= self.lead_samples < n:
            raise DataError(
                f"lead_samples must be a whole number in [0, {n}) for a {n}-sample trajectory, "
                f"got {self.lead_samples!r}"
            )

    def _trial(self, plant: Plant, reference: np.ndarray) -> tuple[np.ndarray, Trajectory]:
        """One run of ``reference`` kept inside the plant's stroke and speed: (the reference played, the run)."""
        played = inside_plant_limits(reference, plant, what=f"the {type(self).__name__} reference")
        return played, plant.run(played)

    def fit(self: _L, source: Trials, *, progress: bool = False) -> _L:
        """Run the learning trials of ``source.desired`` on ``source.plant``; returns ``self``.

        Sets ``reference_`` (the reference of the last trial, µm, as every trial's kept inside
        the plant's declared stroke and speed),
        ``history_`` (erms of the measured position per trial, µm, shape
        (trials,)) and ``desired_``.
        """
        if not isinstance(source, Trials):
            raise UnsupportedPlantError(
                f"{type(self).__name__}.fit takes Trials(plant, desired) (the plant it repeats the desired "
                f"trajectory on), got {type(source).__name__}"
            )
        plant, desired = source.plant, source.desired
        check_supports(self, plant)
        yd = desired_signal(desired, plant)
        self._check_common(yd.size)
        start = yd if source.start is None else self._start(source.start, yd)
        reference, history = self._learn(plant, yd, start)
        self.desired_ = yd
        self.dt_ = float(desired.dt)
        self.reference_ = reference
        self.history_ = np.asarray(history)
        logger.info("%s erms per trial (µm): %s", type(self).__name__, np.round(self.history_, 4))
        return self

    @staticmethod
    def _start(start: np.ndarray, yd: np.ndarray) -> np.ndarray:
        start = np.asarray(start, dtype=float)
        if start.shape != yd.shape or not np.isfinite(start).all():
            raise DataError(
                f"Trials.start must be a finite reference of the desired trajectory's {yd.size} samples, "
                f"got shape {start.shape}" + ("" if start.shape != yd.shape else " with NaN or inf")
            )
        return start

    def _learn(self, plant: Plant, yd: np.ndarray, start: np.ndarray) -> tuple[np.ndarray, list[float]]:
        """The reference played in the last trial, and the erms of every trial (the first plays ``start``)."""
        raise NotImplementedError

    def track(self, plant: Plant, desired: Trajectory, *, allow_extrapolation: bool = False) -> Trajectory:
        """Replay the learned reference; ``desired`` must be the trajectory fitted on (no envelope to leave)."""
        check_fitted(self, "reference_")
        check_supports(self, plant)
        yd = desired_signal(desired, plant)
        same = (
            yd.shape == self.desired_.shape
            and np.isclose(desired.dt, self.dt_, rtol=1e-9)
            and np.allclose(yd, self.desired_, rtol=0.0, atol=1e-9)
        )
        if not same:
            raise DataError(
                f"{type(self).__name__} learned its reference for one desired trajectory "
                f"({self.desired_.size} samples) and cannot track another: iterative learning "
                "must be re-run (fit(Trials(plant, desired))) for each new trajectory"
            )
        return plant.run(self.reference_).with_signals(desired=yd)


@register("ilc")
class ILC(_TrialLearner):
    """Standard ILC on the reference: ``u_{j+1} = Q[u_j + L e_j(k + p)]``.

    Parameters
    ----------
    trials : int
        Number of trials (runs of the plant), the first with ``u_0 = yd``.
    gain : float
        Learning gain ``L``.
    lead_samples : int
        Phase lead ``p``, samples. The loop's delay is about 35 samples; a
        shorter lead learns slightly slower but settles lower (less noise
        fed back), 25 was the best compromise on the default twin.
    q_cutoff_hz : float
        Corner of the Q low-pass, Hz.
    q_order : int
        Butterworth order of Q (applied forwards and backwards).

    Attributes
    ----------
    reference_ : ndarray of shape (n,), µm
        The reference of the last trial.
    history_ : ndarray of shape (trials,), µm
        Erms of the measured position against ``desired`` per trial.
    desired_ : ndarray of shape (n,), µm

    Examples
    --------
    >>> from piezotrack.twin import TwinPlant
    >>> plant = TwinPlant()
    >>> plant.reset(seed=0)
    >>> t = np.arange(4000) * plant.dt
    >>> desired = Trajectory(plant.dt, {"desired": 30 + 10 * np.sin(30 * t)})
    >>> ilc = ILC(trials=3).fit(Trials(plant, desired))
    >>> bool(ilc.history_[-1] < 0.2 * ilc.history_[0])
    True
    """

    display_name = "ILC"

    name = "ilc"

    def __init__(
        self,
        trials: int = 10,
        *,
        gain: float = 1.0,
        lead_samples: int = 25,
        q_cutoff_hz: float = 200.0,
        q_order: int = 2,
    ) -> None:
        self.store_params(locals())

    def _learn(self, plant: Plant, yd: np.ndarray, start: np.ndarray) -> tuple[np.ndarray, list[float]]:
        nyquist = 0.5 / plant.dt
        if not 0 < self.q_cutoff_hz < nyquist:
            raise DataError(
                f"q_cutoff_hz must be in (0, {nyquist:g}) Hz at this plant's rate, got {self.q_cutoff_hz!r}"
            )
        b, a = butter(self.q_order, self.q_cutoff_hz / nyquist)
        if yd.size <= 3 * max(len(a), len(b)):
            raise DataError(f"the desired trajectory is too short ({yd.size} samples) for Q")
        reference = start.copy()
        history = []
        for j in range(self.trials):
            played, run = self._trial(plant, reference)
            error = yd - run["actual"]
            history.append(tracking_errors(yd, run["actual"]).erms_um)
            if j < self.trials - 1:
                step = self.gain * _advance(error, self.lead_samples)
                reference = filtfilt(b, a, reference + step)
        return played, history


@register("rbf_ilc")
class RBFILC(_TrialLearner):
    """The seed paper's RBF-network ILC (Eq. 21): ``W <- W - alpha eps^T S(Z)``.

    Parameters
    ----------
    trials : int
        Number of trials (the paper: 5), the first with ``W = 0``.
    learning_rate : float
        ``alpha`` (the paper: 1.1e-4), µm of weight per µm·sample of error.
        The step grows with the trajectory's length; :meth:`fit` refuses a
        rate at which the update would diverge even on a unit-gain loop
        (``alpha * lambda_max(S^T S) >= 2``).
    centres : int
        Centres per input; the grid has ``centres**2`` Gaussians on [-1, 1]².
    width : float
        Standard deviation of each Gaussian, in grid spacings.
    lead_samples : int
        Advance of the error against the basis (0: Eq. 21 as written).

    Attributes
    ----------
    weights_ : ndarray of shape (centres**2,), µm
    stability_ : float
        ``alpha * lambda_max(S^T S)`` on the fitted trajectory (< 2).
    reference_, history_, desired_
        As in :class:`ILC`.
    """

    display_name = "RBF-ILC"

    name = "rbf_ilc"

    def __init__(
        self,
        trials: int = 5,
        *,
        learning_rate: float = 1.1e-4,
        centres: int = 13,
        width: float = 1.0,
        lead_samples: int = 0,
    ) -> None:
        self.store_params(locals())

    def _basis(self, yd: np.ndarray, dt: float) -> np.ndarray:
        """S(Z): Gaussian RBF values, shape (n, centres**2)."""
        z = np.stack([yd, np.gradient(yd, dt)], axis=1)
        lo, hi = z.min(axis=0), z.max(axis=0)
        span = np.where(hi > lo, hi - lo, 1.0)
        z = 2.0 * (z - lo) / span - 1.0
        grid = np.linspace(-1.0, 1.0, self.centres)
        sigma = self.width * (grid[1] - grid[0])
        # exp(-|z - c|^2 / 2 sigma^2) factorises over the two inputs
        g0 = np.exp(-((z[:, :1] - grid) ** 2) / (2 * sigma**2))
        g1 = np.exp(-((z[:, 1:] - grid) ** 2) / (2 * sigma**2))
        return (g0[:, :, None] * g1[:, None, :]).reshape(z.shape[0], -1)

    def _learn(self, plant: Plant, yd: np.ndarray, start: np.ndarray) -> tuple[np.ndarray, list[float]]:
        if int(self.centres) != self.centres or self.centres < 2:
            raise DataError(f"centres must be a whole number >= 2, got {self.centres!r}")
        if not self.width > 0 or not self.learning_rate > 0:
            raise DataError(f"width and learning_rate must be > 0, got {self.width!r}, {self.learning_rate!r}")
        basis = self._basis(yd, plant.dt)
        stability = self.learning_rate * float(np.linalg.eigvalsh(basis.T @ basis)[-1])
        if stability >= 2.0:
            raise DataError(
                f"learning_rate={self.learning_rate:g} makes Eq. 21 diverge on this "
                f"{yd.size}-sample trajectory (alpha*lambda_max = {stability:.2f} >= 2); "
                f"use learning_rate < {2 * self.learning_rate / stability:.3g}, fewer or wider "
                "centres, or a shorter trajectory"
            )
        weights = np.zeros(basis.shape[1])
        history = []
        for j in range(self.trials):
            reference = start + basis @ weights
            played, run = self._trial(plant, reference)
            eps = run["actual"] - yd
            history.append(tracking_errors(yd, run["actual"]).erms_um)
            if j < self.trials - 1:
                weights = weights - self.learning_rate * (_advance(eps, self.lead_samples) @ basis)
        self.weights_ = weights
        self.stability_ = stability
        return played, history
