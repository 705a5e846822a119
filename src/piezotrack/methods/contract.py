"""What every tracking method looks like: two protocols, estimator manners and a registry.

A tracking method (PID, ILC, RBF-ILC, Closed-LSTM, PI-PISMC, Open-LSTM)
behaves like a scikit-learn estimator (:class:`piezotrack.estimator.Estimator`):

* the constructor only stores its hyper-parameters;
* ``fit(source)`` validates, learns, sets learned attributes ending in ``_``
  and returns the method itself; what ``source`` is depends on the method
  (recordings, a plant, or :class:`Trials` of a plant on one desired
  trajectory);
* ``track(plant, desired)`` plays a desired trajectory on a plant through the
  method and returns the recording with the ``desired`` signal added.

Methods come in two kinds, by what they command (``commands``):

* :class:`ReferenceMethod` — rewrite the loop's **reference** and leave its
  feedback alone (PID, the identity; ILC; RBF-ILC; Closed-LSTM);
* :class:`FeedforwardMethod` — play the desired trajectory as the reference
  and add a **feed-forward voltage** beside the loop (PI-PISMC, Open-LSTM).

A method states what it needs of a plant (``commands`` and
``needs_feedback``); :func:`check_supports` compares that with what the
plant declares (``plant.inputs``, ``plant.feedback``) and raises
:class:`UnsupportedPlantError` before anything runs. Calling ``track`` before
``fit`` raises :class:`NotFittedError`. Methods are registered by name in
:data:`METHODS` with :func:`register` (:func:`piezotrack.methods.make` builds
the built-in ones by name); :func:`score` runs one and measures its tracking
errors.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any, ClassVar, Protocol, TypeVar, runtime_checkable

import numpy as np

from piezotrack.analysis.metrics import TrackingErrors, tracking_errors
from piezotrack.errors import DataError, NotFittedError, PiezotrackError
from piezotrack.plant import FEEDFORWARD, REFERENCE, Plant, describe_plant
from piezotrack.trajectory import Trajectory

__all__ = [
    "METHODS",
    "FeedforwardMethod",
    "NotFittedError",
    "ReferenceMethod",
    "TrackingMethod",
    "Trials",
    "UnsupportedPlantError",
    "check_fitted",
    "check_supports",
    "desired_signal",
    "register",
    "score",
]


class UnsupportedPlantError(PiezotrackError, TypeError):
    """A method cannot run on the plant (or source) it was given; the message says what each declares."""


@runtime_checkable
class TrackingMethod(Protocol):
    """A learned or model-based way of making a plant follow a desired trajectory."""

    name: str
    #: What the method commands: :data:`~piezotrack.plant.REFERENCE` or :data:`~piezotrack.plant.FEEDFORWARD`.
    commands: ClassVar[str]
    #: The feedback laws it can run beside (None: any closed loop for a reference method, any at all otherwise).
    needs_feedback: ClassVar[tuple[str, ...] | None]

    def fit(self, source: Any) -> TrackingMethod: ...

    def track(self, plant: Plant, desired: Trajectory) -> Trajectory: ...


@runtime_checkable
class ReferenceMethod(TrackingMethod, Protocol):
    """A method that rewrites the reference of the plant's own closed loop (``commands == "reference"``)."""


@runtime_checkable
class FeedforwardMethod(TrackingMethod, Protocol):
    """A method that adds a voltage beside the loop (``commands == "feedforward_V"``).

    ``feedforward(desired_um)`` gives that voltage, V, for desired positions, µm.
    """

    def feedforward(self, desired_um: np.ndarray) -> np.ndarray: ...


@dataclasses.dataclass(frozen=True)
class Trials:
    """What a trial-learning method (ILC) fits on: a plant it may run again and again, and one desired trajectory.

    Attributes
    ----------
    plant : Plant
    desired : Trajectory
        With a ``desired`` signal, µm, at the plant's rate.
    """

    plant: Plant
    desired: Trajectory


def check_supports(method: object, plant: object) -> None:
    """Raise :class:`UnsupportedPlantError` unless ``plant`` declares what ``method`` needs.

    A reference method needs ``"reference"`` among ``plant.inputs`` and a
    closed loop (``plant.feedback != "open"``); a feed-forward method needs
    ``"feedforward_V"``; either may name the feedback laws it needs
    (``needs_feedback``).
    """
    commands = getattr(method, "commands", REFERENCE)
    laws = getattr(method, "needs_feedback", None)
    inputs = getattr(plant, "inputs", None)
    feedback = getattr(plant, "feedback", None)
    missing = []
    if inputs is None or commands not in inputs:
        missing.append(f"the input {commands!r}")
    if laws is not None and feedback not in laws:
        missing.append(f"feedback {' or '.join(map(repr, laws))}")
    elif laws is None and commands == REFERENCE and feedback in (None, "open"):
        missing.append("a closed loop (feedback other than 'open')")
    if missing:
        what = "rewrites the reference of a closed loop" if commands == REFERENCE else "adds a feed-forward voltage"
        raise UnsupportedPlantError(
            f"{type(method).__name__} {what} and needs {' and '.join(missing)}; {describe_plant(plant)}. "
            + (
                "Use a plant that declares them"
                + (" (a RigPlant subclass sets accepts_feedforward = True)" if commands == FEEDFORWARD else "")
                + ", or a method of the other kind."
            )
        )


#: Tracking methods by name (filled by :func:`register`).
METHODS: dict[str, type] = {}

_T = TypeVar("_T", bound=type)


def register(name: str) -> Callable[[_T], _T]:
    """Class decorator adding a method to :data:`METHODS` under ``name``.

    The class gets ``name`` as a class attribute.
    """

    def add(cls: _T) -> _T:
        known = METHODS.get(name)
        same = known is not None and (known.__module__, known.__qualname__) == (cls.__module__, cls.__qualname__)
        if known is not None and not same:  # re-imports of the same class (doctest collection) are fine
            raise ValueError(f"a tracking method is already registered as {name!r}: {METHODS[name]}")
        cls.name = name
        METHODS[name] = cls
        return cls

    return add


def score(
    method: TrackingMethod,
    plant: Plant,
    desired: Trajectory,
    *,
    skip_s: float = 0.0,
    signal: str = "actual",
    **track_options: Any,
) -> tuple[Trajectory, TrackingErrors]:
    """Track ``desired`` on ``plant`` with a fitted ``method`` and measure the errors.

    Parameters
    ----------
    method : TrackingMethod
        Fitted.
    plant : Plant
    desired : Trajectory
        With a ``desired`` signal, µm.
    skip_s : float
        Start of the run left out of the figures, s.
    signal : str
        The recorded position scored, ``"actual"`` (measured) or ``"true"``.
    **track_options
        Passed to ``method.track`` (e.g. ``allow_extrapolation``).

    Returns
    -------
    (Trajectory, TrackingErrors)
        The run (with ``desired``) and its figures (:func:`piezotrack.analysis.metrics.tracking_errors`).
    """
    run = method.track(plant, desired, **track_options)
    if signal not in run:
        raise DataError(f"the run has no {signal!r} signal to score (it has {', '.join(sorted(run.signals))})")
    return run, tracking_errors(run["desired"], run[signal], dt=run.dt, skip_s=skip_s)


def check_fitted(method: object, *attributes: str) -> None:
    """Raise :class:`NotFittedError` unless ``method`` has all the learned ``attributes``."""
    missing = [a for a in attributes if not hasattr(method, a)]
    if missing:
        cls = type(method).__name__
        raise NotFittedError(f"this {cls} is not fitted yet (no {', '.join(missing)}); call fit(...) before track(...)")


def desired_signal(desired: Trajectory, plant: Plant) -> np.ndarray:
    """The ``desired`` signal of a trajectory, checked against the plant's rate; µm, (n,)."""
    if not isinstance(desired, Trajectory):
        raise DataError(f"desired must be a Trajectory with a 'desired' signal, got {type(desired).__name__}")
    if not np.isclose(desired.dt, plant.dt, rtol=1e-6):
        raise DataError(
            f"the desired trajectory is sampled at {desired.rate_hz:g} Hz but the plant runs at "
            f"{1 / plant.dt:g} Hz; resample it to the plant's rate"
        )
    yd = np.asarray(desired["desired"], dtype=float)
    if yd.size < 2 or not np.isfinite(yd).all():
        raise DataError("the desired signal must have at least 2 finite samples")
    return yd
