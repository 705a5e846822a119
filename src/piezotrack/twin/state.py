"""What the twin's loop reads of a :class:`~piezotrack.twin.config.PlantConfig`: the parameter
vector, the rest state and the bounds a run is checked against.

Pure functions of a config, with no import of :mod:`piezotrack.twin.config`
at run time, so that its validation (:mod:`piezotrack.twin.stability`'s
probes of the loop) can use them without an import cycle.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from piezotrack.twin import loop

if TYPE_CHECKING:
    from piezotrack.twin.config import PlantConfig

__all__ = [
    "ALPHA_CAP",
    "DIVERGENCE_FACTOR",
    "divergence_bounds",
    "equilibrium_voltage",
    "pack_params",
    "rest_state",
    "slew_limit_V_per_s",
    "virgin_hysteresis",
]

_CONTROLLER_CODES = {"pi": loop.CTRL_PI, "open": loop.CTRL_OPEN, "pismc": loop.CTRL_PISMC}


def pack_params(c: PlantConfig) -> np.ndarray:
    """The parameter vector :func:`piezotrack.twin.loop.run_loop` reads."""
    p = np.zeros(loop.N_PARAMS)
    ts = 1.0 / c.sampling.rate_hz
    p[loop.P_TS] = ts
    p[loop.P_SUB] = c.sampling.substeps
    p[loop.P_WA] = 2 * math.pi * c.amplifier.bandwidth_hz
    p[loop.P_VMIN], p[loop.P_VMAX] = c.amplifier.v_min, c.amplifier.v_max
    h = c.hysteresis
    p[loop.P_DP], p[loop.P_ALPHA], p[loop.P_BETA], p[loop.P_GAMMA] = h.d_p, h.alpha, h.beta, h.gamma
    p[loop.P_A1], p[loop.P_TAU1] = c.creep.a1, c.creep.tau1_s
    p[loop.P_A2], p[loop.P_TAU2] = c.creep.a2, c.creep.tau2_s
    m = c.mechanics
    p[loop.P_K], p[loop.P_C], p[loop.P_M] = m.stiffness_N_per_um, m.damping_Ns_per_m, m.mass_kg
    f = c.friction
    p[loop.P_S0], p[loop.P_S1], p[loop.P_S2] = f.sigma0_N_per_um, f.sigma1_Ns_per_um, f.sigma2_Ns_per_um
    p[loop.P_FC], p[loop.P_FS], p[loop.P_VS] = f.fc_N, f.fs_N, f.vs_um_per_s
    p[loop.P_DECAY] = math.exp(-2 * math.pi * c.sensor.filter_corner_hz * ts)
    p[loop.P_G0] = c.sensor.filter_gain
    k = c.controller
    p[loop.P_CTRL] = _CONTROLLER_CODES[k.kind]
    p[loop.P_KP] = k.kp_V_per_um
    p[loop.P_KITS] = k.kp_V_per_um / k.ti_s * ts
    p[loop.P_UMIN], p[loop.P_UMAX] = k.u_min, k.u_max
    p[loop.P_LAM], p[loop.P_KSW], p[loop.P_PHI] = k.smc_lambda_per_s, k.smc_gain_V, k.smc_boundary_um
    p[loop.P_XLO], p[loop.P_XHI] = divergence_bounds(c)
    p[loop.P_SLEW] = slew_limit_V_per_s(c)
    p[loop.P_ARATE] = h.alpha_rate_s_per_V
    p[loop.P_ACAP] = max(ALPHA_CAP, h.alpha)
    p[loop.P_DELAY] = c.sensor.delay_samples
    return p


#: Largest rate-dependent Bouc-Wen alpha (``hysteresis.alpha_rate_s_per_V``), below 1
#: so that the hysteretic gain d_p*(1 - alpha) never vanishes.
ALPHA_CAP = 0.95


def slew_limit_V_per_s(c: PlantConfig) -> float:
    """The amplifier's slew limit I_max / C, V/s (inf when no current limit is set).

    >>> from piezotrack.twin.config import PlantConfig
    >>> slew_limit_V_per_s(PlantConfig())
    inf
    >>> slew_limit_V_per_s(PlantConfig().replace(amplifier={"current_max_mA": 60.0, "capacitance_uF": 6.0}))
    10000.0
    """
    a = c.amplifier
    if a.current_max_mA <= 0.0:
        return math.inf
    return a.current_max_mA * 1e-3 / (a.capacitance_uF * 1e-6)


#: A run whose true position leaves this many times the plant's reach has diverged.
DIVERGENCE_FACTOR = 10.0


def divergence_bounds(c: PlantConfig) -> tuple[float, float]:
    """The true positions beyond which a run counts as diverged, µm.

    ``DIVERGENCE_FACTOR`` times the largest of the stroke's ends, its span
    and the static reach ``d_p * max(|v_min|, |v_max|)``, either side of zero.
    """
    lim = c.limits
    reach = c.hysteresis.d_p * max(abs(c.amplifier.v_min), abs(c.amplifier.v_max))
    span = lim.stroke_max_um - lim.stroke_min_um
    bound = DIVERGENCE_FACTOR * max(abs(lim.stroke_min_um), abs(lim.stroke_max_um), span, reach)
    return -bound, bound


def virgin_hysteresis(u: float | np.ndarray, c: PlantConfig) -> np.ndarray:
    """Bouc-Wen state h after a monotonic sweep from 0 V to ``u`` (closed form), µm.

    h(u) = sign(u) * alpha*d_p/(beta+gamma) * (1 - exp(-(beta+gamma)*|u|)).
    """
    h = c.hysteresis
    u = np.asarray(u, dtype=float)
    rate = h.beta + h.gamma
    return np.sign(u) * h.alpha * h.d_p / rate * (1.0 - np.exp(-rate * np.abs(u)))


def equilibrium_voltage(position_um: float, c: PlantConfig) -> float:
    """The voltage holding the plant at rest at ``position_um`` from a virgin state."""
    d_p = c.hysteresis.d_p
    lo, hi = c.amplifier.v_min, c.amplifier.v_max
    target = position_um

    def x_h(u: float) -> float:
        return d_p * u - float(virgin_hysteresis(u, c))

    if target <= x_h(lo):
        return lo
    if target >= x_h(hi):
        return hi
    for _ in range(200):  # bisection: x_h is strictly increasing because alpha < 1
        mid = 0.5 * (lo + hi)
        if x_h(mid) < target:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-12:
            break
    return 0.5 * (lo + hi)


def rest_state(c: PlantConfig, *, position_um: float = 0.0, voltage_V: float | None = None) -> np.ndarray:
    """State vector of a plant at rest, either at a position or at a voltage."""
    u = equilibrium_voltage(position_um, c) if voltage_V is None else float(voltage_V)
    h = float(virgin_hysteresis(u, c))
    x = c.hysteresis.d_p * u - h
    s = np.zeros(loop.N_STATE)
    s[loop.S_UA], s[loop.S_H] = u, h
    s[loop.S_Q1] = s[loop.S_Q2] = s[loop.S_X] = x
    s[loop.S_YF] = c.sensor.filter_gain * x
    s[loop.S_I] = u if c.controller.kind != "open" else 0.0
    return s
