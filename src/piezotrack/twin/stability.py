"""Is the twin's closed loop stable? Its linearisation, discrete-time at the loop rate.

The nonlinear twin is linearised around an operating point (holding or tracking):

* amplifier: first-order lag ``wa/(s + wa)``;
* hysteresis: the local slope of ``x_h(u)``, which lies between the virgin
  slope ``d_p*(1 - alpha)`` and ``d_p`` (a saturated Bouc-Wen state); both
  ends are checked, so the loop is stable wherever the hysteresis is;
* creep: its two first-order branches (DC gain 1);
* mechanics: the first mode with the viscous friction ``sigma2``. The LuGre
  bristles are left out on purpose: at steady sliding their perturbation
  decouples (only ``sigma2`` remains), and while stuck their damping
  ``sigma1`` hides the resonance only until an oscillation makes them slip;
  a loop that relies on it breaks into a voltage-limited oscillation (the
  reference twin at ``kp_V_per_um = 5``, though its stuck linearisation is
  stable up to about 6). ``loop_matrix(..., stuck=True)`` gives that
  linearisation for inspection;
* sensor: the zero-order-hold low-pass of the feedback, reading the position
  ``sensor.delay_samples`` samples late (a delay line of that many states);
* amplifier slew limit and rate-dependent hysteresis
  (``amplifier.current_max_mA``, ``hysteresis.alpha_rate_s_per_V``) are left
  out: the first only bounds the voltage's rate, the second only lowers the
  hysteresis slope (towards ``d_p*(1 - 0.95)``), neither adds loop gain;
* controller: the discrete PI. For ``pismc`` the switching term
  ``K*sat(s/phi)`` is bounded by ``smc_gain_V``: it can make the loop
  chatter, not diverge, so only its PI part is checked.

The continuous plant is discretised exactly under a zero-order hold at the
controller period, the controller and filter are appended in the loop's own
order of operations (:func:`piezotrack.twin.loop.run_loop`), and the loop is
stable when every eigenvalue lies inside the unit circle.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
from scipy.linalg import expm

#: Largest pole magnitude accepted as stable (a little margin below 1).
STABLE_RADIUS = 1.0 - 1e-9

#: Keys that set the loop gain or phase, in the order they are suspected.
SUSPECTS = (
    ("controller", "kp_V_per_um"),
    ("controller", "ti_s"),
    ("hysteresis", "d_p"),
    ("sensor", "filter_gain"),
    ("amplifier", "bandwidth_hz"),
    ("sensor", "filter_corner_hz"),
    ("mechanics", "resonance_hz"),
    ("mechanics", "damping_ratio"),
    ("mechanics", "stiffness_N_per_um"),
    ("sampling", "rate_hz"),
)


def _continuous(c: Any, slope: float, stuck: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, C) of the plant from amplifier command (V) to position (µm)."""
    wa = 2 * math.pi * c.amplifier.bandwidth_hz
    a1, a2 = c.creep.a1, c.creep.a2
    t1, t2 = c.creep.tau1_s, c.creep.tau2_s
    m = c.mechanics
    k, mass, damp = m.stiffness_N_per_um, m.mass_kg, m.damping_Ns_per_m
    f = c.friction
    stiff = f.sigma0_N_per_um if stuck else 0.0
    visc = (f.sigma1_Ns_per_um + f.sigma2_Ns_per_um) if stuck else f.sigma2_Ns_per_um
    g_inf = 1.0 - a1 - a2
    # states: ua, q1, q2, x, v; stuck, the bristle deflection follows x (z' = v,
    # so z - x is constant and z is measured from the rest point like x)
    n = 5
    A = np.zeros((n, n))
    B = np.zeros((n, 1))
    A[0, 0] = -wa
    B[0, 0] = wa
    A[1, 0], A[1, 1] = slope / t1, -1.0 / t1
    A[2, 0], A[2, 2] = slope / t2, -1.0 / t2
    # a = (k*(x_c - x) - c*1e-6*v - F)/m*1e6, x_c = g_inf*slope*ua + a1*q1 + a2*q2
    s = 1e6 / mass
    A[3, 4] = 1.0
    A[4, 0] = s * k * g_inf * slope
    A[4, 1] = s * k * a1
    A[4, 2] = s * k * a2
    A[4, 3] = -s * (k + stiff)
    A[4, 4] = -s * (damp * 1e-6 + visc)
    C = np.zeros((1, n))
    C[0, 3] = 1.0
    return A, B, C


def _zoh(A: np.ndarray, B: np.ndarray, ts: float) -> tuple[np.ndarray, np.ndarray]:
    n, m = B.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n] = A * ts
    block[:n, n:] = B * ts
    e = expm(block)
    return e[:n, :n], e[:n, n:]


def loop_matrix(c: Any, *, slope: float, stuck: bool = False) -> np.ndarray:
    """The discrete closed-loop state matrix of the PI loop at the controller rate (reference 0).

    ``slope`` is the local hysteresis gain dx_h/du (µm/V); ``stuck`` adds the
    LuGre bristles as a spring-damper (for inspection; not used by
    :func:`spectral_radius`).
    """
    ts = 1.0 / c.sampling.rate_hz
    A, B, C = _continuous(c, slope, stuck)
    Ad, Bd = _zoh(A, B, ts)
    n = Ad.shape[0]
    decay = math.exp(-2 * math.pi * c.sensor.filter_corner_hz * ts)
    g0 = c.sensor.filter_gain
    k = c.controller
    kp, ki_ts = k.kp_V_per_um, k.kp_V_per_um / k.ti_s * ts
    # X_k = [p_k (n), x_{k-1} .. x_{k-D} (D = sensor.delay_samples), yf_{k-1}, I_{k-1}]
    delay = int(getattr(c.sensor, "delay_samples", 0))
    size = n + delay + 2
    iyf, ii = n + delay, n + delay + 1
    # the position the sensor reads at sample k: x_k, or x_{k-D} with a delay
    seen = np.zeros(size)
    if delay:
        seen[n + delay - 1] = 1.0
    else:
        seen[:n] = C[0]
    # yf_k = decay*yf_{k-1} + (1-decay)*g0*seen_k  -> row vector over X_k
    yf = (1 - decay) * g0 * seen
    yf[iyf] = decay
    e = -yf  # e = r - yf with r = 0
    integ = np.zeros(size)
    integ[ii] = 1.0
    integ += ki_ts * e
    u = kp * e + integ
    M = np.zeros((size, size))
    M[:n, :n] = Ad
    M[:n, :] += np.outer(Bd[:, 0], u)
    if delay:  # x_{k} enters the delay line; older samples shift by one
        M[n, :n] = C[0]
        for j in range(1, delay):
            M[n + j, n + j - 1] = 1.0
    M[iyf] = yf
    M[ii] = integ
    return M


def spectral_radius(c: Any) -> float:
    """Largest pole magnitude of the linearised loop at both ends of the hysteresis slope.

    0.0 for an open-loop twin (``controller.kind = "open"``), whose plant
    alone is passive.
    """
    if c.controller.kind == "open":
        return 0.0
    h = c.hysteresis
    worst = 0.0
    for slope in (h.d_p * (1.0 - h.alpha), h.d_p):
        M = loop_matrix(c, slope=slope)
        worst = max(worst, float(np.max(np.abs(np.linalg.eigvals(M)))))
    if not math.isfinite(worst):
        return math.inf
    return worst


def is_stable(c: Any) -> bool:
    return spectral_radius(c) < STABLE_RADIUS


def _with(c: Any, section: str, key: str, value: float) -> Any:
    return dataclasses.replace(c, **{section: dataclasses.replace(getattr(c, section), **{key: value})})


def diagnose(c: Any, default: Any) -> tuple[str | None, str]:
    """Which key most likely made ``c`` unstable, and where it becomes stable.

    A suspect is a key whose default value, with everything else as given,
    restores stability; among those the one furthest from its default (in
    ratio) is named, and the boundary between the default and the given
    value is found by bisection. Returns (the key or None, a sentence).
    """
    found = []
    for section, key in SUSPECTS:
        given = getattr(getattr(c, section), key)
        base = getattr(getattr(default, section), key)
        if given == base or given <= 0 or base <= 0:
            continue
        try:
            if not is_stable(_with(c, section, key, base)):
                continue
        except (ValueError, ZeroDivisionError, np.linalg.LinAlgError):
            continue
        found.append((abs(math.log(given / base)), section, key, given, base))
    if not found:
        return None, "no single key restores stability; move the controller gains back towards the defaults"
    _, section, key, given, base = max(found)
    lo, hi = base, given  # stable at lo, unstable at hi (geometric bisection)
    for _ in range(40):
        mid = math.sqrt(lo * hi)
        if is_stable(_with(c, section, key, mid)):
            lo = mid
        else:
            hi = mid
    side = "below" if given > base else "above"
    return f"{section}.{key}", (
        f"most likely {section}.{key} = {given:g}; with the other values as given the loop is "
        f"stable for {section}.{key} {side} about {lo:.4g} (default {base:g})"
    )
