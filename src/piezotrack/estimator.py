"""Estimator manners shared by every tracking method: parameters from the signature.

:class:`Estimator` derives, as scikit-learn's ``BaseEstimator`` does, the
method's parameters from its constructor's signature:

* :meth:`Estimator.get_params` — the constructor arguments as stored;
* :meth:`Estimator.set_params` — change some, refusing unknown names;
* :meth:`Estimator.clone` — a new, unfitted method with equal (copied) parameters;
* :meth:`Estimator.is_fitted` — whether ``fit`` left learned attributes
  (public names ending in ``_``);
* ``repr`` — the class and the parameters that differ from the defaults.

:func:`json_params` is the same parameters as JSON values (dataclasses
flattened to dicts), the form a model cache keys on and a report records.

Examples
--------
>>> class Gain(Estimator):
...     def __init__(self, gain=1.0, *, lead=0):
...         self.gain = gain
...         self.lead = lead
>>> g = Gain(2.0)
>>> g.get_params()
{'gain': 2.0, 'lead': 0}
>>> g
Gain(gain=2.0)
>>> g.clone().set_params(lead=3).get_params()
{'gain': 2.0, 'lead': 3}
>>> g.set_params(delay=1)
Traceback (most recent call last):
...
piezotrack.errors.ConfigError: Gain has no parameter 'delay'; its parameters are gain, lead
"""

from __future__ import annotations

import copy
import dataclasses
import inspect
from collections.abc import Mapping
from typing import Any, ClassVar, TypeVar

import numpy as np

from piezotrack.errors import ConfigError

__all__ = ["Estimator", "json_params", "jsonable", "param_names"]

_E = TypeVar("_E", bound="Estimator")


def param_names(cls: type) -> list[str]:
    """The constructor's parameter names of ``cls`` (no ``self``, no ``*args``/``**kwargs``)."""
    init = cls.__init__
    if init is object.__init__:
        return []
    kinds = (inspect.Parameter.VAR_POSITIONAL, inspect.Parameter.VAR_KEYWORD)
    return [name for name, p in inspect.signature(init).parameters.items() if name != "self" and p.kind not in kinds]


def jsonable(value: Any) -> Any:
    """``value`` as JSON-ready data: dataclasses and mappings to dicts, tuples to lists, numpy scalars to numbers."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {k: jsonable(v) for k, v in dataclasses.asdict(value).items()}
    if isinstance(value, Mapping):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    return value


def json_params(estimator: object) -> dict[str, Any]:
    """The constructor arguments an estimator stored, as JSON values (scikit-learn's ``get_params``)."""
    return {name: jsonable(getattr(estimator, name)) for name in param_names(type(estimator))}


class Estimator:
    """Base class owning parameter handling; subclasses only store their arguments in ``__init__``.

    A subclass's constructor must store every argument under its own name
    and do nothing else (no validation: ``fit`` validates); the one line
    ``self.store_params(locals())`` does exactly that.
    """

    def store_params(self, arguments: Mapping[str, Any]) -> None:
        """Store each constructor argument found in ``arguments`` (the constructor's ``locals()``)."""
        for name in param_names(type(self)):
            setattr(self, name, arguments[name])

    def get_params(self) -> dict[str, Any]:
        """The constructor arguments, by name, as stored (not copied)."""
        return {name: getattr(self, name) for name in param_names(type(self))}

    #: Parameters that hold a settings dataclass, by name, with its class: a dotted key
    #: (``set_params(**{"train.epochs": 2})``) sets one field of it (see :meth:`set_params`).
    nested: ClassVar[Mapping[str, type]] = {}

    def set_params(self: _E, **params: Any) -> _E:
        """Set some constructor arguments; returns ``self``. Unknown names are a :class:`ConfigError`.

        A dotted key ``"train.epochs"`` sets one field of a nested settings parameter
        (one named in :attr:`nested`): the current settings with that field replaced, or the
        settings class's defaults with it where the parameter is None.
        """
        params = self._resolve_nested(params)
        names = param_names(type(self))
        unknown = [k for k in params if k not in names]
        if unknown:
            raise ConfigError(
                f"{type(self).__name__} has no parameter {', '.join(map(repr, unknown))}; "
                f"its parameters are {', '.join(names) or '(none)'}"
            )
        for key, value in params.items():
            setattr(self, key, value)
        return self

    def _resolve_nested(self, params: Mapping[str, Any]) -> dict[str, Any]:
        """``params`` with dotted keys folded into their settings objects."""
        plain: dict[str, Any] = {}
        fields: dict[str, dict[str, Any]] = {}
        for key, value in params.items():
            prefix, dot, field = key.partition(".")
            if not dot:
                plain[key] = value
                continue
            cls = self.nested.get(prefix)
            if cls is None:
                nested = ", ".join(self.nested) or "(none)"
                raise ConfigError(
                    f"{type(self).__name__}: parameter {key!r}: a dotted parameter must start with one of {nested}"
                )
            known = [f.name for f in dataclasses.fields(cls)]
            if field not in known:
                raise ConfigError(
                    f"{type(self).__name__}: parameter {key!r}: {cls.__name__} has no field {field!r}; "
                    f"its fields are {', '.join(known)}"
                )
            fields.setdefault(prefix, {})[field] = value
        for prefix, values in fields.items():
            if prefix in plain:
                raise ConfigError(
                    f"{type(self).__name__}: both {prefix!r} and {prefix}.* parameters are given; use one"
                )
            current = getattr(self, prefix, None)
            cls = self.nested[prefix]
            plain[prefix] = dataclasses.replace(current, **values) if current is not None else cls(**values)
        return plain

    def clone(self: _E) -> _E:
        """A new, unfitted estimator of the same class with deep copies of the parameters."""
        return type(self)(**copy.deepcopy(self.get_params()))

    def is_fitted(self) -> bool:
        """Whether ``fit`` has run: a public attribute ending in ``_`` exists."""
        return any(k.endswith("_") and not k.startswith("_") for k in vars(self))

    def __repr__(self) -> str:
        defaults = {
            name: p.default
            for name, p in inspect.signature(type(self).__init__).parameters.items()
            if p.default is not inspect.Parameter.empty
        }
        shown = []
        for name, value in self.get_params().items():
            default = defaults.get(name, inspect.Parameter.empty)
            try:
                same = default is not inspect.Parameter.empty and bool(value == default)
            except Exception:  # noqa: BLE001 - arrays and odd types: show them
                same = False
            if not same:
                shown.append(f"{name}={value!r}")
        return f"{type(self).__name__}({', '.join(shown)})"
