"""The digital twin of a closed-loop piezoelectric actuator.

The names below are imported on first use, so ``import piezotrack.twin`` (or
``from piezotrack.twin import PlantConfig``) does not load numba: only
:class:`TwinPlant` needs the compiled loop.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # pragma: no cover
    from piezotrack.twin.config import PlantConfig, load_config
    from piezotrack.twin.plant import TwinPlant

#: Public name -> the submodule that defines it.
_LAZY = {
    "PlantConfig": "piezotrack.twin.config",
    "load_config": "piezotrack.twin.config",
    "TwinPlant": "piezotrack.twin.plant",
}

__all__ = ["PlantConfig", "TwinPlant", "load_config"]


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'piezotrack.twin' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
