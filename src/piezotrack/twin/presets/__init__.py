"""Named twin configurations ("presets"): the reference twin, the paper's rig and other stage classes.

Each preset is a TOML file of twin overrides shipped with the package
(``piezotrack/twin/presets/NAME.toml``), with a ``[preset]`` table naming its
stage class and the sources of its parameters, and comments giving the
reason for every limit. A preset file is also a valid ``--plant`` file.

* :func:`names` lists the presets, :func:`info` describes one;
* :func:`load` takes a preset name or a path to a TOML file (a path wins
  when a file of that name exists) and returns the validated
  :class:`~piezotrack.twin.config.PlantConfig`;
* :func:`working_range`, :func:`scale_to_stroke` and :func:`scaled_sine` map
  the paper's test trajectories (on 0-60 µm) to a preset's own stroke.

Examples
--------
>>> "paper" in names() and "reference" in names()
True
>>> load("reference") == load(None)
True
>>> working_range(load("reference"))
(0.0, 60.0)
"""

from __future__ import annotations

import dataclasses
import os
from importlib import resources
from pathlib import Path

import numpy as np

from piezotrack.envelope import PAPER_RANGE_UM, WORKING_MARGIN, Envelope
from piezotrack.errors import ConfigError
from piezotrack.trajectory import Trajectory
from piezotrack.twin.config import PlantConfig, load_config

__all__ = [
    "PAPER_RANGE_UM",
    "PresetInfo",
    "envelope_of",
    "info",
    "load",
    "names",
    "path",
    "scale_to_stroke",
    "scaled_sine",
    "working_range",
]

#: The margin of a preset's working range inside its stroke, each side (the envelope's, 1/14 of the span).
MARGIN_FRACTION = WORKING_MARGIN


@dataclasses.dataclass(frozen=True)
class PresetInfo:
    """What a preset is: its name, stage class, parameter sources and file."""

    name: str
    stage_class: str
    source: str
    path: Path


def _folder() -> Path:
    return Path(str(resources.files(__name__)))


def names() -> tuple[str, ...]:
    """The preset names, sorted (``reference`` first)."""
    found = sorted(p.stem for p in _folder().glob("*.toml"))
    return tuple(sorted(found, key=lambda n: (n != "reference", n)))


def _unknown(name: str, what: str = "preset") -> ConfigError:
    return ConfigError(
        f"unknown {what} {name!r}: give a TOML file of twin overrides or one of the preset names "
        f"{', '.join(names())} (see 'piezotrack plant list')"
    )


def path(name: str) -> Path:
    """The packaged TOML file of preset ``name``; :class:`ConfigError` listing the names if unknown."""
    if name not in names():
        raise _unknown(name)
    return _folder() / f"{name}.toml"


def info(name: str) -> PresetInfo:
    """The ``[preset]`` table of preset ``name``."""
    from piezotrack.twin.config import read_preset_table

    file = path(name)
    table = read_preset_table(file)
    return PresetInfo(name=name, stage_class=table.get("stage_class", ""), source=table.get("source", ""), path=file)


def load(name_or_path: str | os.PathLike | None) -> PlantConfig:
    """The twin configuration of a preset name or a TOML file (None: the reference twin).

    A path wins when a file of that name exists; a name that is neither a
    file nor a preset raises :class:`ConfigError` listing the preset names.
    """
    if name_or_path is None:
        return load_config(None)
    text = os.fspath(name_or_path)
    if os.path.isfile(text):
        return load_config(text)
    if text in names():
        return load_config(path(text))
    raise _unknown(text, "preset or file")


def looks_like_name(text: str) -> bool:
    """True for a bare word (no folder, no suffix), which is meant as a preset name, not a file."""
    return os.sep not in text and "/" not in text and not Path(text).suffix


def working_range(config: PlantConfig) -> tuple[float, float]:
    """The stroke a preset's test trajectories span: its limits less :data:`MARGIN_FRACTION` each side, µm."""
    return envelope_of(config).working_um


def envelope_of(config: PlantConfig) -> Envelope:
    """The :class:`~piezotrack.envelope.Envelope` a twin of ``config`` declares (its stroke, speed, acceleration)."""
    motion = config.limits.motion
    return Envelope(tuple(motion.stroke_um), float(motion.velocity_um_s), float(motion.acceleration_um_s2))


def scale_to_stroke(position_um: np.ndarray | float, config: PlantConfig) -> np.ndarray:
    """Map positions on the paper's 0-60 µm to the same fractions of ``config``'s working range, µm.

    >>> float(scale_to_stroke(30.0, load("reference")))
    30.0
    """
    lo, hi = working_range(config)
    p_lo, p_hi = PAPER_RANGE_UM
    return lo + (np.asarray(position_um, dtype=float) - p_lo) * (hi - lo) / (p_hi - p_lo)


def scaled_sine(
    config: PlantConfig, omega: float, *, periods: int = 3, tail_s: float = 0.05, rate_hz: float | None = None
) -> Trajectory:
    """The paper's sine 30 + 30 sin(w t) µm mapped to ``config``'s stroke (:func:`scale_to_stroke`).

    Parameters
    ----------
    config : PlantConfig
    omega : float
        Angular frequency, rad/s.
    periods : int
        Whole periods, followed by ``tail_s`` seconds.
    rate_hz : float, optional
        Sample rate, Hz (default: the twin's loop rate).

    Returns
    -------
    Trajectory
        With one signal, ``desired`` (µm).

    >>> run = scaled_sine(load("reference"), 5.0, periods=1)
    >>> round(float(run["desired"].max()), 3)
    60.0
    """
    from piezotrack.trajectories import families

    rate = config.sampling.rate_hz if rate_hz is None else float(rate_hz)
    if omega <= 0 or periods < 1:
        raise ConfigError(f"scaled_sine needs omega > 0 rad/s and periods >= 1, got omega={omega}, periods={periods}")
    duration = periods * 2 * np.pi / omega + tail_s
    x = families.sine(duration, rate, omega_rad_s=omega)
    return Trajectory(1 / rate, {"desired": scale_to_stroke(x, config)}, name=f"sine {omega:g} rad/s")
