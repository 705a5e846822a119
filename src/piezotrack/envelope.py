"""One operating envelope of a stage, and the test scenarios scaled to it.

:class:`Envelope` holds where a stage may go and how fast, and the ranges the
project derives from that — made once, from a plant's declared limits
(:meth:`Envelope.from_limits`, :meth:`Envelope.from_plant`) or from recordings
(:meth:`Envelope.from_recordings`), and read by the excitation, the training
defaults, the sweeps, the presets and the scoring:

* ``stroke_um`` — the declared stroke (a model's reference clamp by default);
* ``working_um`` — the range test trajectories span: the stroke less
  :data:`WORKING_MARGIN` of its span each side (the reference twin's -5..65 µm
  gives the paper's 0..60 µm);
* ``training_um`` — the range the default excitation spans
  (:func:`~piezotrack.trajectories.excitation.training_range`);
* ``velocity_um_s``, ``acceleration_um_s2`` — the declared speed and acceleration.

:class:`Scenario` is one test: a desired trajectory, the start left out of its
score (a settle, the first period of a sine) and the tail past the scored part.
:meth:`Scenario.paper_sine` makes the paper's sine ``30 + 30 sin(w t)`` µm on any
envelope — unchanged, bit for bit, on a working range of 0..60 µm.

>>> env = Envelope.from_stroke((-5.0, 65.0))
>>> env.working_um, env.training_um, env.centre_um, env.half_span_um
((0.0, 60.0), (-2.0, 62.0), 30.0, 30.0)
>>> s = Scenario.paper_sine(env, 5.0, rate_hz=1000.0, periods=2)
>>> round(s.duration_s, 4), round(s.skip_s, 4), s.tail_s
(2.563, 1.2566, 0.05)
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from piezotrack.errors import ConfigError, DataError
from piezotrack.motion import step_rates
from piezotrack.trajectory import Trajectory

__all__ = ["PAPER_RANGE_UM", "TAIL_S", "WORKING_MARGIN", "Envelope", "Scenario"]

#: The seed paper's working range, µm: its test sines are 30 + 30 sin(w t).
PAPER_RANGE_UM = (0.0, 60.0)
#: Margin kept between a stage's working range and its declared stroke, as a fraction of the
#: stroke's span, each side: the reference twin declares -5..65 µm around its 0..60 µm (5/70 = 1/14).
WORKING_MARGIN = 1.0 / 14.0
#: Seconds after the scored part of a test trajectory (its tail), left out of the errors.
TAIL_S = 0.05


@dataclasses.dataclass(frozen=True)
class Envelope:
    """Where a stage may go and how fast, with the ranges tests and training use (see the module notes).

    Attributes
    ----------
    stroke_um : (float, float)
        Declared stroke, µm.
    velocity_um_s, acceleration_um_s2 : float
        Declared speed and acceleration limits (inf where none is declared).
    working_margin : float
        Share of the stroke's span left outside the working range on each side.
    """

    stroke_um: tuple[float, float]
    velocity_um_s: float = math.inf
    acceleration_um_s2: float = math.inf
    working_margin: float = WORKING_MARGIN

    def __post_init__(self) -> None:
        lo, hi = (float(v) for v in self.stroke_um)
        if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
            raise ConfigError(f"an envelope's stroke must be two finite positions, lowest first, got {self.stroke_um}")
        if not 0 <= self.working_margin < 0.5:
            raise ConfigError(f"working_margin must be in [0, 0.5), got {self.working_margin!r}")
        object.__setattr__(self, "stroke_um", (lo, hi))

    @classmethod
    def from_stroke(cls, stroke_um: tuple[float, float], **limits: float) -> Envelope:
        """An envelope from a declared stroke (and, optionally, the speed and acceleration limits)."""
        return cls(tuple(stroke_um), **limits)

    @classmethod
    def from_limits(cls, limits: object) -> Envelope:
        """From a plant's declared limits (a :class:`~piezotrack.motion.MotionRange`, e.g. ``PlantLimits``)."""
        return cls(tuple(limits.stroke_um), float(limits.velocity_um_s), float(limits.acceleration_um_s2))

    @classmethod
    def from_plant(cls, plant: object) -> Envelope:
        """From what a plant declares (``plant.limits``)."""
        return cls.from_limits(plant.limits)

    @classmethod
    def from_recordings(
        cls, recordings: Sequence[Trajectory], *, signal: str = "reference", within: tuple[float, float] | None = None
    ) -> Envelope:
        """From what recordings span: the range of their ``signal`` (or the declared ``within``) and its
        fastest speed and acceleration (:func:`~piezotrack.motion.step_rates`)."""
        if not recordings:
            raise DataError("no recordings to take an envelope from")
        values = [np.asarray(r[signal], dtype=float) for r in recordings]
        lo, hi = (min(float(np.nanmin(v)) for v in values), max(float(np.nanmax(v)) for v in values))
        if within is None and not hi > lo:
            raise DataError(f"the recordings' {signal} does not move (every sample is {lo:.6g} µm): no envelope")
        rates = [step_rates(v, r.dt) for v, r in zip(values, recordings, strict=True)]
        speed = max(float(np.nanmax(v)) for v, _ in rates)
        accel = max(float(np.nanmax(a)) for _, a in rates)
        return cls(tuple(within) if within is not None else (lo, hi), speed, accel)

    @property
    def working_um(self) -> tuple[float, float]:
        """The range test trajectories span, µm: the stroke less ``working_margin`` of its span each side."""
        lo, hi = self.stroke_um
        margin = (hi - lo) * self.working_margin
        return lo + margin, hi - margin

    @property
    def centre_um(self) -> float:
        """Centre of the working range, µm (rounded to 1e-9 µm)."""
        lo, hi = self.working_um
        return round((lo + hi) / 2, 9)

    @property
    def half_span_um(self) -> float:
        """Half the working range, µm (rounded to 1e-9 µm): the amplitude the paper's sines scale to."""
        lo, hi = self.working_um
        return round((hi - lo) / 2, 9)

    @property
    def training_um(self) -> tuple[float, float]:
        """The range the default excitation spans, µm (:func:`~piezotrack.trajectories.excitation.training_range`)."""
        from piezotrack.trajectories.excitation import training_range

        return training_range(self.stroke_um)

    @property
    def on_paper_range(self) -> bool:
        """Whether the working range is the paper's 0..60 µm (its tests are then left unchanged)."""
        return self.working_um == tuple(PAPER_RANGE_UM)

    def scale_paper(self, position_um: np.ndarray | float) -> np.ndarray:
        """Positions on the paper's 0..60 µm mapped to the same fractions of the working range, µm
        (unchanged, bit for bit, on a working range of 0..60 µm)."""
        x = np.asarray(position_um, dtype=float)
        if self.on_paper_range:
            return x
        lo, hi = self.working_um
        p_lo, p_hi = PAPER_RANGE_UM
        return lo + (x - p_lo) * (hi - lo) / (p_hi - p_lo)


@dataclasses.dataclass(frozen=True)
class Scenario:
    """One test: a desired trajectory, the start left out of its score and the tail after the scored part.

    Attributes
    ----------
    desired : Trajectory
        With a ``desired`` signal, µm.
    skip_s : float
        Start left out of the errors (a settle, the first period of a sine), s.
    tail_s : float
        End left out of the errors, s.
    """

    desired: Trajectory
    skip_s: float = 0.0
    tail_s: float = TAIL_S

    @property
    def name(self) -> str:
        return self.desired.name

    @property
    def duration_s(self) -> float:
        return self.desired.duration

    @classmethod
    def paper_sine(
        cls, envelope: Envelope, omega_rad_s: float, *, rate_hz: float, periods: int = 3, tail_s: float = TAIL_S
    ) -> Scenario:
        """The paper's sine 30 + 30 sin(w t) µm over ``periods`` periods and ``tail_s``, on ``envelope``'s
        working range; its first period is left out of the score."""
        from piezotrack.trajectories import families

        if not omega_rad_s > 0 or int(periods) != periods or periods < 1:
            raise ConfigError(
                f"a sine needs omega > 0 rad/s and a whole number of periods >= 1, got omega={omega_rad_s}, "
                f"periods={periods}"
            )
        duration = periods * 2 * np.pi / omega_rad_s + tail_s  # as every figure of the project computed it
        x = families.sine(duration, rate_hz, omega_rad_s=omega_rad_s)
        desired = Trajectory(1 / rate_hz, {"desired": envelope.scale_paper(x)}, name=f"sine {omega_rad_s:g} rad/s")
        return cls(desired, skip_s=2 * np.pi / omega_rad_s, tail_s=tail_s)
