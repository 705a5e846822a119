"""The paper's test trajectories mapped to a plant's stroke, and what a report may compare.

The seed paper's tests (``30 + 30 sin(w t)`` µm, random NURBS in 0–60 µm, the
excitation up to 1600 µm/s) are set for its 60 µm rig. :func:`stroke_scale`
maps them onto any twin through the presets' own helpers
(:func:`piezotrack.twin.presets.scale_to_stroke` for positions,
:func:`piezotrack.trajectories.excitation.training_range` and
:func:`~piezotrack.trajectories.excitation.default_velocity` for the excitation), and
says whether the paper's figures are a like-for-like target
(:attr:`StrokeScale.comparable`: only on the ``reference`` and ``paper``
presets). :func:`rate_dependent_options` lists the twin options that make
its behaviour depend on the rate of the input, read from the configuration.

On a plant whose working range is the paper's 0–60 µm, every position is
returned unchanged (bit for bit), so the reference twin's figures stay as
they were.

Examples
--------
>>> from piezotrack.twin import presets
>>> s = stroke_scale(presets.load("short_stroke"))
>>> s.sine_centre_um, s.sine_amplitude_um, s.factor
(7.5, 7.5, 0.25)
>>> stroke_scale(presets.load("reference")).comparable
True
>>> rate_dependent_options(presets.load("reference"))
[]
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from piezotrack.trajectories.excitation import DEFAULT_VELOCITY_UM_S, default_velocity, training_range
from piezotrack.twin import PlantConfig, presets

__all__ = [
    "COMPARABLE_PRESETS",
    "PISMC_GAINS",
    "StrokeScale",
    "excitation_options",
    "on_paper_range",
    "preset_name",
    "rate_dependent_options",
    "scale_position",
    "stroke_scale",
    "tuned_pismc_gains",
]

#: The presets on which the paper's numbers are a like-for-like target (its 60 µm rig).
COMPARABLE_PRESETS: tuple[str, ...] = ("reference", "paper")


def on_paper_range(config: PlantConfig) -> bool:
    """True when ``config``'s working range is the paper's 0–60 µm (tests are left unchanged)."""
    return presets.working_range(config) == tuple(presets.PAPER_RANGE_UM)


def scale_position(position_um: np.ndarray | float, config: PlantConfig) -> np.ndarray:
    """Positions on the paper's 0–60 µm mapped to ``config``'s working range, µm
    (:func:`~piezotrack.twin.presets.scale_to_stroke`; unchanged, bit for bit, on 0–60 µm)."""
    if on_paper_range(config):
        return np.asarray(position_um, dtype=float)
    return presets.scale_to_stroke(position_um, config)


def preset_name(config: PlantConfig) -> str | None:
    """The name of the preset ``config`` equals, or None (a custom plant)."""
    for name in presets.names():
        if presets.load(name) == config:
            return name
    return None


@dataclasses.dataclass(frozen=True)
class StrokeScale:
    """How the paper's 0–60 µm tests map onto one plant.

    Attributes
    ----------
    working_range_um : (float, float)
        The span the scaled tests cover, µm (:func:`~piezotrack.twin.presets.working_range`).
    training_range_um : (float, float)
        The span of the training excitation, µm (:func:`~piezotrack.trajectories.excitation.training_range`).
    declared_stroke_um : (float, float)
        The plant's declared stroke limits, µm.
    factor : float
        Working span over the paper's 60 µm; speeds scale by it.
    speed_factor : float
        The excitation's speed scale, :func:`~piezotrack.trajectories.excitation.default_velocity` over its
        reference value (equal to ``factor`` for the shipped presets).
    preset : str or None
        The preset the plant equals, None for a custom plant.
    comparable : bool
        The paper's figures are a like-for-like target (the paper's rig or the reference twin).
    """

    working_range_um: tuple[float, float]
    training_range_um: tuple[float, float]
    declared_stroke_um: tuple[float, float]
    factor: float
    speed_factor: float
    preset: str | None
    comparable: bool

    @property
    def identity(self) -> bool:
        """True when the working range is the paper's 0–60 µm (positions are left unchanged)."""
        return self.working_range_um == tuple(presets.PAPER_RANGE_UM)

    def position(self, position_um: np.ndarray | float, config: PlantConfig) -> np.ndarray:
        """Positions on the paper's 0–60 µm mapped to this plant's working range, µm (:func:`scale_position`)."""
        return scale_position(position_um, config)

    @property
    def sine_centre_um(self) -> float:
        """``c`` of the scaled sine ``c + a sin(w t)``, µm."""
        lo, hi = self.working_range_um
        return round(0.5 * (lo + hi), 9)

    @property
    def sine_amplitude_um(self) -> float:
        """``a`` of the scaled sine ``c + a sin(w t)``, µm."""
        lo, hi = self.working_range_um
        return round(0.5 * (hi - lo), 9)

    def sine_text(self) -> str:
        """The scaled sine in words, e.g. ``7.5 + 7.5 sin(w t) µm``."""
        return f"{self.sine_centre_um:g} + {self.sine_amplitude_um:g} sin(w t) µm"

    def describe(self, what: str = "plant") -> str:
        """One sentence: the stroke, the scaled sine, and whether the paper's figures compare."""
        lo, hi = self.working_range_um
        dlo, dhi = self.declared_stroke_um
        name = f"preset `{self.preset}`" if self.preset else f"custom {what}"
        text = f"Plant: {name}, declared stroke {dlo:g}..{dhi:g} µm, working range {lo:g}–{hi:g} µm. "
        if self.identity:
            text += (
                "The test sines are the paper's own 30 + 30 sin(w t) µm; the NURBS tests and the "
                "excitation are the paper's too."
            )
        else:
            text += (
                f"The test sines are {self.sine_text()}, the paper's 30 + 30 sin(w t) µm scaled to the "
                f"plant's stroke (x{self.factor:g}); the "
                f"NURBS tests, the feasibility checks and the excitation (positions {self.training_range_um[0]:g}"
                f"..{self.training_range_um[1]:g} µm, speeds x{self.speed_factor:g}) are scaled the same way."
            )
        if self.comparable:
            text += " The paper's figures are shown beside the measured ones for comparison."
        else:
            text += (
                " **The paper's figures are those of its own rig (60 µm), shown for orientation only: this "
                "plant is not that rig, so they are not a like-for-like target.**"
            )
        return text

    def paper_label(self) -> str:
        """The heading prefix of the paper's columns."""
        return "paper" if self.comparable else "paper's rig (60 µm), for orientation:"


def stroke_scale(config: PlantConfig) -> StrokeScale:
    """The :class:`StrokeScale` of ``config`` (see the module notes)."""
    lo, hi = presets.working_range(config)
    if (lo, hi) != tuple(presets.PAPER_RANGE_UM):
        lo, hi = round(lo, 9), round(hi, 9)
    declared = (float(config.limits.stroke_min_um), float(config.limits.stroke_max_um))
    p_lo, p_hi = presets.PAPER_RANGE_UM
    name = preset_name(config)
    return StrokeScale(
        working_range_um=(lo, hi),
        training_range_um=training_range(declared),
        declared_stroke_um=declared,
        factor=round((hi - lo) / (p_hi - p_lo), 12),
        speed_factor=round(default_velocity(declared) / DEFAULT_VELOCITY_UM_S, 12),
        preset=name,
        comparable=name in COMPARABLE_PRESETS,
    )


def excitation_options(config: PlantConfig) -> dict[str, Any]:
    """Keyword arguments of :func:`~piezotrack.trajectories.excitation.record_excitation` that put the
    excitation on ``config``'s stroke (:func:`~piezotrack.trajectories.excitation.training_range`, the plant's
    acceleration limit); none on a working range of 0–60 µm, whose excitation is the default's."""
    if on_paper_range(config):
        return {}
    stroke = (float(config.limits.stroke_min_um), float(config.limits.stroke_max_um))
    return {"stroke_um": training_range(stroke), "max_acceleration_um_s2": config.limits.acceleration_um_s2}


#: PI-PISMC's sliding-mode gains, as a plant's ``[controller]`` table may store them tuned.
PISMC_GAINS: tuple[str, ...] = ("smc_lambda_per_s", "smc_gain_V", "smc_boundary_um")


def tuned_pismc_gains(config: PlantConfig) -> dict[str, float]:
    """The sliding-mode gains ``config``'s controller table sets (e.g. the ``paper`` preset's tuned
    ones), or ``{}`` where it keeps the twin's defaults (PI-PISMC then uses its own defaults).

    >>> tuned_pismc_gains(presets.load("reference"))
    {}
    >>> sorted(tuned_pismc_gains(presets.load("paper")))
    ['smc_boundary_um', 'smc_gain_V', 'smc_lambda_per_s']
    """
    default = PlantConfig().controller
    if all(getattr(config.controller, g) == getattr(default, g) for g in PISMC_GAINS):
        return {}
    return {g: float(getattr(config.controller, g)) for g in PISMC_GAINS}


def rate_dependent_options(
    config: PlantConfig, *, fastest_V_s: float | None = None, fastest_rad_s: float | None = None
) -> list[str]:
    """The twin options that are on and make the plant depend on the input's rate, in words.

    Read from the configuration: rate-dependent hysteresis
    (``hysteresis.alpha_rate_s_per_V``), the amplifier's current limit into
    the stack's capacitance (``amplifier.current_max_mA``, a slew limit
    I/C) and the sensor's delay (``sensor.delay_samples``).

    Parameters
    ----------
    config : PlantConfig
    fastest_V_s : float, optional
        The drive's voltage rate at the fastest test, V/s: each option then says what it does there
        (how much the loop widens, whether the slew limit is reached).
    fastest_rad_s : float, optional
        The fastest test frequency, rad/s: the delay's phase lag there.
    """
    out = []
    h, a, s = config.hysteresis, config.amplifier, config.sensor
    if h.alpha_rate_s_per_V:
        text = f"rate-dependent hysteresis (hysteresis.alpha_rate_s_per_V = {h.alpha_rate_s_per_V:g} s/V"
        if fastest_V_s:
            text += (
                f"; at the fastest test's about {fastest_V_s:,.0f} V/s (its peak speed over hysteresis.d_p) "
                "the loop's alpha grows by "
                f"{100 * h.alpha_rate_s_per_V * fastest_V_s:.0f} %"
            )
        out.append(text + ")")
    if a.current_max_mA:
        slew = a.current_max_mA * 1e-3 / (a.capacitance_uF * 1e-6) if a.capacitance_uF else float("inf")
        text = (
            f"an amplifier current limit (amplifier.current_max_mA = {a.current_max_mA:g} mA into "
            f"{a.capacitance_uF:g} µF: at most {slew:,.0f} V/s"
        )
        if fastest_V_s:
            reached = (
                "above it, so the limit acts"
                if fastest_V_s >= slew
                else (f"{slew / fastest_V_s:.0f}x below it, so the limit is not reached on these tests")
            )
            text += (
                f"; the fastest test needs about {fastest_V_s:,.0f} V/s (its peak speed over hysteresis.d_p), {reached}"
            )
        out.append(text + ")")
    if s.delay_samples:
        delay_s = s.delay_samples / config.sampling.rate_hz
        text = f"a sensor delay (sensor.delay_samples = {s.delay_samples}, {delay_s * 1e3:g} ms"
        if fastest_rad_s:
            text += f"; a phase lag of {fastest_rad_s * delay_s * 180 / np.pi:.1f} degrees at {fastest_rad_s:g} rad/s"
        out.append(text + ")")
    return out
