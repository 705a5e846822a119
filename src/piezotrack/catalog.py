"""Every built-in tracking method, by name: the registry filled, and a front function.

:mod:`piezotrack.methods` holds the registry (:data:`~piezotrack.methods.METHODS`)
but imports no method; this module sits above the methods and loads them all,
so that :func:`make` knows every name. Open-LSTM (torch) is imported on the
first call.
"""

from __future__ import annotations

import inspect
from typing import Any

from piezotrack.errors import ConfigError
from piezotrack.methods import METHODS, TrackingMethod

__all__ = ["METHODS", "load_methods", "make"]


def load_methods() -> dict[str, type]:
    """Import the modules that register the built-in methods; returns :data:`METHODS`."""
    import piezotrack.baselines  # noqa: F401
    import piezotrack.baselines.open_lstm  # noqa: F401
    import piezotrack.learn.closed_lstm  # noqa: F401

    return METHODS


def make(name: str, **params: Any) -> TrackingMethod:
    """A registered method by name, built with ``params`` (its constructor arguments).

    >>> make("pid")
    PID()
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
    unknown = [k for k in params if k not in names]
    if unknown:
        raise ConfigError(
            f"{name} ({cls.__name__}) takes no parameter {', '.join(map(repr, unknown))}; "
            f"its parameters are {', '.join(names) or '(none)'}"
        )
    return cls(**params)
