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
from piezotrack.excitation import DEFAULT_STROKE_UM
from piezotrack.twin.config import PlantConfig, load_config

__all__ = ["PRESETS", "excitation_range", "plant_config", "working_range"]

#: The plant names a SPEC may use besides TOML paths.
PRESETS: tuple[str, ...] = ("reference",)

#: The reference twin's nominal working range (0-60 µm) as a fraction of its
#: declared stroke (-5..65 µm): the sines use this central part of any stroke.
WORKING_FRACTION = 60.0 / 70.0


def plant_config(entry: str, *, base: str | os.PathLike | None = None) -> PlantConfig:
    """The twin configuration a SPEC's plant entry names.

    Parameters
    ----------
    entry : str
        A preset name (one of :data:`PRESETS`) or a path to a plant TOML file.
    base : path-like, optional
        Folder a relative path is taken from (the SPEC's folder).

    Examples
    --------
    >>> plant_config("reference").sensor.noise_rms_um
    0.05
    """
    if not isinstance(entry, str) or not entry:
        raise ConfigError(f"a plant entry must be a preset name ({', '.join(PRESETS)}) or a TOML path, "
                          f"got {entry!r}")
    if entry == "reference":
        return load_config(None)
    path = Path(entry)
    if not path.is_absolute() and base is not None:
        path = Path(base) / path
    if path.suffix != ".toml" or not path.is_file():
        raise ConfigError(f"plant {entry!r} is neither a preset ({', '.join(PRESETS)}) nor an existing "
                          f"plant TOML file (looked for {path})")
    return load_config(path)


def working_range(config: PlantConfig) -> tuple[float, float]:
    """Centre and half-span (µm) the paper's sines ``30 + 30 sin(w t)`` are scaled to on a plant.

    The central :data:`WORKING_FRACTION` of the declared stroke, so the
    reference twin (stroke -5..65 µm) gets the paper's own 30 ± 30 µm.

    >>> working_range(plant_config("reference"))
    (30.0, 30.0)
    """
    lo, hi = config.limits.stroke_min_um, config.limits.stroke_max_um
    return (lo + hi) / 2, round((hi - lo) / 2 * WORKING_FRACTION, 9)


def excitation_range(config: PlantConfig) -> tuple[float, float]:
    """The position range (µm) a trial's training references span on a plant.

    The same rule as ``piezotrack excite``: the nominal -2..62 µm
    (:data:`~piezotrack.excitation.DEFAULT_STROKE_UM`) narrowed to the plant's
    declared stroke, so a trial trains on what the CLI's default flow trains on.

    >>> excitation_range(plant_config("reference"))
    (-2.0, 62.0)
    """
    lo = max(DEFAULT_STROKE_UM[0], config.limits.stroke_min_um)
    hi = min(DEFAULT_STROKE_UM[1], config.limits.stroke_max_um)
    if not hi > lo:
        raise ConfigError(f"the plant's stroke {config.limits.stroke_min_um:g}..{config.limits.stroke_max_um:g} um "
                          f"does not overlap the excitation's nominal range {DEFAULT_STROKE_UM} um")
    return float(lo), float(hi)
