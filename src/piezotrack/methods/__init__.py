"""Tracking methods: the contract every method keeps, and every built-in method by name.

* :mod:`piezotrack.methods.contract` — what a method is (:class:`TrackingMethod`,
  :class:`Trials`, the registry :data:`METHODS` and :func:`register`); it imports
  no method, so the methods themselves import it;
* this package adds :func:`make` (a registered method by name) and
  :func:`load_methods`, which import the built-in methods (Open-LSTM, which
  needs torch, on the first call).
"""

from __future__ import annotations

import inspect
from typing import Any

from piezotrack.errors import ConfigError
from piezotrack.methods import contract as _contract
from piezotrack.methods.contract import *  # noqa: F403 - the contract is this package's API

__all__ = [*_contract.__all__, "load_methods", "make"]


def load_methods() -> dict[str, type]:
    """Import the modules that register the built-in methods; returns :data:`METHODS`."""
    import piezotrack.baselines  # noqa: F401
    import piezotrack.baselines.open_lstm  # noqa: F401
    import piezotrack.learn.closed_lstm  # noqa: F401

    return METHODS


def make(name: str, **params: Any) -> TrackingMethod:
    """A registered method by name, built with ``params`` (its constructor arguments).

    Dotted keys set one field of a nested settings parameter (``"train.epochs"``,
    see :meth:`piezotrack.estimator.Estimator.set_params`).

    >>> make("pid")
    PID()
    >>> make("closed_lstm", **{"hidden": 8, "train.epochs": 2}).train.epochs
    2
    >>> make("ilc", trails=3)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    piezotrack.errors.ConfigError: ilc (ILC) takes no parameter 'trails'; its parameters are trials, gain, ...
    """
    load_methods()
    try:
        cls = METHODS[name]
    except KeyError:
        raise ConfigError(f"unknown tracking method {name!r}; choose one of {', '.join(sorted(METHODS))}") from None
    names = [p for p in inspect.signature(cls).parameters]
    unknown = [k for k in params if "." not in k and k not in names]
    if unknown:
        raise ConfigError(
            f"{name} ({cls.__name__}) takes no parameter {', '.join(map(repr, unknown))}; "
            f"its parameters are {', '.join(names) or '(none)'}"
        )
    plain = {k: v for k, v in params.items() if "." not in k}
    dotted = {k: v for k, v in params.items() if "." in k}
    method = cls(**plain)
    return method.set_params(**plain, **dotted) if dotted else method
