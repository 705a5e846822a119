"""Desired trajectories: random NURBS excitation and test families, by name.

Every family is a function ``family(duration_s, rate_hz, **settings)``
returning positions in µm, an ndarray of shape ``(n,)``; :data:`FAMILIES`
maps the names a config file uses onto them and :func:`make` calls one by
name, rejecting unknown names and settings.

Examples
--------
>>> x = make("sine", duration_s=1.0, rate_hz=1000.0, omega_rad_s=50.0)
>>> x.shape, round(float(x.max()), 3)
((1000,), 60.0)
>>> make("square", duration_s=1.0)  # doctest: +ELLIPSIS
Traceback (most recent call last):
...
piezotrack.errors.ConfigError: unknown trajectory family 'square'; known: bandlimited, chirp, ...
"""

from __future__ import annotations

import inspect
from collections.abc import Callable

import numpy as np

from piezotrack.errors import ConfigError
from piezotrack.trajectories.bandlimited import bandlimited, motion_bound
from piezotrack.trajectories.coverage import Coverage, coverage
from piezotrack.trajectories.families import chirp, from_file, multisine, sample_times, sine, steps, triangle
from piezotrack.trajectories.nurbs import NurbsSpec, TrajectoryLimits, nurbs_trajectory, random_nurbs, rational_bspline
from piezotrack.trajectories.speed import spec_for_velocity, velocity_reached

__all__ = [
    "FAMILIES",
    "Coverage",
    "NurbsSpec",
    "TrajectoryLimits",
    "bandlimited",
    "chirp",
    "coverage",
    "from_file",
    "make",
    "motion_bound",
    "multisine",
    "nurbs_trajectory",
    "random_nurbs",
    "rational_bspline",
    "sample_times",
    "sine",
    "spec_for_velocity",
    "steps",
    "triangle",
    "velocity_reached",
]

#: Trajectory families by name; add to it to register a new one.
FAMILIES: dict[str, Callable[..., np.ndarray]] = {
    "sine": sine,
    "triangle": triangle,
    "multisine": multisine,
    "chirp": chirp,
    "steps": steps,
    "nurbs": nurbs_trajectory,
    "bandlimited": bandlimited,
}


def make(name: str, /, **kwargs: object) -> np.ndarray:
    """Generate a trajectory of the family called ``name``.

    Parameters
    ----------
    name : str
        A key of :data:`FAMILIES`.
    **kwargs
        The family's arguments (``duration_s``, ``rate_hz`` and its settings).

    Returns
    -------
    x : ndarray of shape (n,), µm

    Raises
    ------
    ConfigError
        For an unknown family, an unknown or missing argument (the message
        lists the family's parameters), or an impossible setting.
    """
    try:
        family = FAMILIES[name]
    except (KeyError, TypeError):
        known = ", ".join(sorted(FAMILIES))
        raise ConfigError(f"unknown trajectory family {name!r}; known: {known}") from None
    signature = inspect.signature(family)
    try:
        signature.bind(**kwargs)
    except TypeError as exc:
        params = ", ".join(p for p, v in signature.parameters.items() if v.kind is not v.VAR_KEYWORD)
        raise ConfigError(f"trajectory family {name!r}: {exc}; it takes: {params}") from None
    return family(**kwargs)
