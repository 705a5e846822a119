"""Training excitation: random NURBS references that cover a velocity range.

The paper's control-point spacing (0.2–0.4 s) only reaches about 100 µm/s
on a 60 µm stroke; test trajectories such as 30 + 30 sin(50 t) µm reach
1500 µm/s. :func:`excitation_specs` therefore spreads a batch over several
speeds, from the paper's spacing up to ``velocity_um_s`` (the 99th
percentile of |v| of the fastest member), so a model trained on it covers
everything in between.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from piezotrack.errors import ConfigError
from piezotrack.plant import Plant
from piezotrack.trajectories.nurbs import NurbsSpec, TrajectoryLimits, random_nurbs
from piezotrack.trajectories.speed import spec_for_velocity
from piezotrack.trajectory import Trajectory

#: Default position range of the excitation, µm: 2 µm past the nominal 0–60 µm
#: working range on both sides, so trajectories touching 0 or 60 µm stay inside.
DEFAULT_STROKE_UM = (-2.0, 62.0)
#: Default speed of the fastest excitation references (p99 of |v|), µm/s: a third above the
#: 1500 µm/s of the paper's fastest test sine, so its turnarounds lie inside the training data
#: (at 1600 µm/s the 50 rad/s sine was the worst tracked at 2, 5 and 20 kHz loops; see
#: benchmarks/loop_rates.py).
DEFAULT_VELOCITY_UM_S = 2000.0
#: The reference twin's declared stroke, µm, on which the two defaults above are set.
REFERENCE_STROKE_UM = (-5.0, 65.0)


def training_range(stroke_um: tuple[float, float]) -> tuple[float, float]:
    """The positions the default excitation spans on a plant of declared ``stroke_um``, µm.

    The stroke less the same fraction of its span on each side as
    :data:`DEFAULT_STROKE_UM` leaves of :data:`REFERENCE_STROKE_UM` (3/70), so
    every stage's test trajectories, scaled to its stroke, lie inside.

    >>> training_range((-5.0, 65.0))
    (-2.0, 62.0)
    >>> training_range((0.0, 140.0))
    (6.0, 134.0)
    """
    lo, hi = (float(v) for v in stroke_um)
    if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
        raise ConfigError(f"a stroke must be two finite positions, lowest first, got {stroke_um}")
    ref_lo, ref_hi = REFERENCE_STROKE_UM
    margin = (DEFAULT_STROKE_UM[0] - ref_lo) / (ref_hi - ref_lo) * (hi - lo)
    return round(lo + margin, 9), round(hi - margin, 9)


def default_velocity(stroke_um: tuple[float, float]) -> float:
    """:data:`DEFAULT_VELOCITY_UM_S` scaled by the stroke's span over the reference twin's, µm/s.

    >>> default_velocity((-5.0, 65.0)), default_velocity((0.0, 14.0))
    (2000.0, 400.0)
    """
    ref_lo, ref_hi = REFERENCE_STROKE_UM
    return round(DEFAULT_VELOCITY_UM_S * (float(stroke_um[1]) - float(stroke_um[0])) / (ref_hi - ref_lo), 9)


def excitation_specs(
    duration_s: float,
    rate_hz: float,
    *,
    velocity_um_s: float = DEFAULT_VELOCITY_UM_S,
    stroke_um: tuple[float, float] = DEFAULT_STROKE_UM,
    levels: int = 4,
    mean_um: float | None = None,
    std_um: float | None = None,
) -> list[NurbsSpec]:
    """NURBS specs from slow to ``velocity_um_s`` (p99 of |v|), geometric in between.

    Control points follow Normal(mean, std) (default: the middle of the
    position range and 0.3 of its span), clipped into the range. The default
    range reaches 2 µm past the nominal 0–60 µm working range, so desired
    trajectories that touch 0 or 60 µm turn around inside the training data
    (on the twin this, with the wider spread, lowered the 50 rad/s sine's
    Closed-LSTM erms by about a quarter).
    """
    lo, hi = stroke_um
    limits = TrajectoryLimits(
        stroke_um=(lo, hi), velocity_um_s=2.5 * velocity_um_s, acceleration_um_s2=max(4e5, 250.0 * velocity_um_s)
    )
    base = NurbsSpec(
        duration_s=duration_s,
        rate_hz=rate_hz,
        mean_um=(lo + hi) / 2 if mean_um is None else mean_um,
        std_um=0.3 * (hi - lo) if std_um is None else std_um,
        limits=limits,
        margin_um=0.5,
    )
    targets = np.geomspace(velocity_um_s / 8, velocity_um_s, levels) if levels > 1 else [velocity_um_s]
    return [dataclasses.replace(base)] + [spec_for_velocity(float(v), base) for v in targets]


def excitation_references(
    count: int, duration_s: float, rate_hz: float, *, seed: int = 0, **spec_options
) -> list[np.ndarray]:
    """``count`` random references (µm) cycling through :func:`excitation_specs`."""
    specs = excitation_specs(duration_s, rate_hz, **spec_options)
    return random_nurbs(specs, seed=seed, count=count)


def record(plant: Plant, references: list[np.ndarray], *, names: str = "excite") -> list[Trajectory]:
    """Play references on a plant (all at once); recordings named ``excite<i>``."""
    runs = plant.run_batch(np.stack(references))
    return [dataclasses.replace(run, name=f"{names}{i}") for i, run in enumerate(runs)]
