"""What every tracking method looks like: estimator manners and a registry.

A tracking method (PI-PISMC, ILC, Open-LSTM, Closed-LSTM) behaves like a
scikit-learn estimator:

* the constructor only stores its hyper-parameters;
* ``fit(...)`` validates, learns, sets learned attributes ending in ``_`` and
  returns the method itself;
* ``track(plant, desired)`` plays a desired trajectory on a plant through the
  method and returns the recording with the ``desired`` signal added.

Calling ``track`` before ``fit`` raises :class:`NotFittedError`. Methods are
registered by name in :data:`METHODS` with :func:`register`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol, TypeVar, runtime_checkable

import numpy as np

from piezotrack.errors import DataError, NotFittedError, PiezotrackError
from piezotrack.plant import Plant
from piezotrack.trajectory import Trajectory

__all__ = [
    "METHODS",
    "NotFittedError",
    "TrackingMethod",
    "UnsupportedPlantError",
    "check_fitted",
    "desired_signal",
    "register",
]


class UnsupportedPlantError(PiezotrackError, TypeError):
    """A method cannot run on the plant it was given."""


@runtime_checkable
class TrackingMethod(Protocol):
    """A learned or model-based way of making a plant follow a desired trajectory."""

    name: str

    def fit(self, *args: Any, **kwargs: Any) -> TrackingMethod: ...

    def track(self, plant: Plant, desired: Trajectory) -> Trajectory: ...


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
            raise ValueError(f"a tracking method is already registered as {name!r}: "
                             f"{METHODS[name]}")
        cls.name = name
        METHODS[name] = cls
        return cls

    return add


def check_fitted(method: object, *attributes: str) -> None:
    """Raise :class:`NotFittedError` unless ``method`` has all the learned ``attributes``."""
    missing = [a for a in attributes if not hasattr(method, a)]
    if missing:
        cls = type(method).__name__
        raise NotFittedError(
            f"this {cls} is not fitted yet (no {', '.join(missing)}); "
            "call fit(...) before track(...)"
        )


def desired_signal(desired: Trajectory, plant: Plant) -> np.ndarray:
    """The ``desired`` signal of a trajectory, checked against the plant's rate; µm, (n,)."""
    if not isinstance(desired, Trajectory):
        raise DataError(
            f"desired must be a Trajectory with a 'desired' signal, got {type(desired).__name__}"
        )
    if not np.isclose(desired.dt, plant.dt, rtol=1e-6):
        raise DataError(
            f"the desired trajectory is sampled at {desired.rate_hz:g} Hz but the plant runs at "
            f"{1 / plant.dt:g} Hz; resample it to the plant's rate"
        )
    yd = np.asarray(desired["desired"], dtype=float)
    if yd.size < 2 or not np.isfinite(yd).all():
        raise DataError("the desired signal must have at least 2 finite samples")
    return yd
