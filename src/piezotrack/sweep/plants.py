"""Plant entries of a sweep: a preset name or a plant TOML file, resolved in one place.

:func:`plant_config` is the one function every sweep and tune goes through to
turn an entry of a SPEC (``"reference"`` or ``"my_stage.toml"``) into a
:class:`~piezotrack.twin.config.PlantConfig`; :func:`working_range` says where
on that plant the paper's test sines are scaled to.
"""

from __future__ import annotations

import os
from pathlib import Path

from piezotrack.errors import ConfigError
from piezotrack.twin import presets
from piezotrack.twin.config import PlantConfig, load_config

__all__ = ["PRESETS", "plant_config", "working_range"]

#: The plant names a SPEC may use besides TOML paths (the twin's presets).
PRESETS: tuple[str, ...] = presets.names()


def plant_config(entry: str, *, base: str | os.PathLike | None = None) -> PlantConfig:
    """The twin configuration a SPEC's plant entry names.

    Parameters
    ----------
    entry : str
        A preset name (``piezotrack plant list``) or a path to a plant TOML file;
        an existing file wins over a preset of the same name.
    base : path-like, optional
        Folder a relative path is taken from (the SPEC's folder).

    Examples
    --------
    >>> plant_config("reference").sensor.noise_rms_um
    0.05
    """
    if not isinstance(entry, str) or not entry:
        raise ConfigError(f"a plant entry must be a preset name ({', '.join(PRESETS)}) or a TOML path, got {entry!r}")
    path = Path(entry)
    if not path.is_absolute() and base is not None:
        path = Path(base) / path
    if path.suffix == ".toml" and path.is_file():
        return load_config(path)
    if entry in PRESETS:
        return presets.load(entry)
    raise ConfigError(
        f"plant {entry!r} is neither a preset ({', '.join(PRESETS)}) nor an existing "
        f"plant TOML file (looked for {path})"
    )


def working_range(config: PlantConfig) -> tuple[float, float]:
    """Centre and half-span (µm) the paper's sines ``30 + 30 sin(w t)`` are scaled to on a plant.

    The presets' rule (:func:`piezotrack.twin.presets.working_range`), so the
    reference twin (stroke -5..65 µm) gets the paper's own 30 ± 30 µm.

    >>> working_range(plant_config("reference"))
    (30.0, 30.0)
    """
    envelope = presets.envelope_of(config)
    return envelope.centre_um, envelope.half_span_um
