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
  ``K*sat(s/phi)`` is bounded by ``smc_gain_V``: it cannot make the loop
  diverge, so the linearisation checks its PI part; but inside the boundary
  layer it adds the gain ``K/phi`` (far beyond the PI's at a large
  ``smc_gain_V``) and can make the loop chatter in a limit cycle as wide as
  the stage's voltage reach. :func:`switching_chatter_um` measures that by
  two short simulated probes (a small step held at mid-stroke, a sine), and
  :func:`diagnose_switching` finds the gain below which it stays small.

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


#: Probe of the switching law: seconds held after a step of this fraction of the stroke's span, and
#: a sine over this fraction of the span (each side of mid-stroke) at this frequency for this long.
HOLD_S, HOLD_STEP = 0.3, 0.02
SINE_S, SINE_AMPLITUDE, SINE_HZ = 0.2, 0.3, 5.0
#: Largest chatter accepted from the switching law, as a fraction of the stroke's span.
CHATTER_SHARE = 0.05


def _probe_run(c: Any, ref: np.ndarray, mid: float) -> np.ndarray | None:
    """The true position of one run of the loop (None if it diverged)."""
    from piezotrack.twin import loop
    from piezotrack.twin.state import pack_params, rest_state

    ref = ref[None, :]
    zeros = np.zeros_like(ref)
    state = rest_state(c, position_um=mid / c.sensor.filter_gain)[None, :].copy()
    actual, true, voltage = np.empty_like(ref), np.empty_like(ref), np.empty_like(ref)
    diverged = np.full(1, -1, dtype=np.int64)
    loop.run_loop(state, ref, zeros, zeros, zeros, zeros, pack_params(c), actual, true, voltage, diverged)
    if diverged[0] >= 0 or not np.isfinite(true).all():
        return None
    return true[0]


def switching_chatter_um(c: Any) -> float:
    """How far the PI-SMC switching law makes the twin swing (µm); 0.0 for other laws.

    Two short probes of the loop: holding mid-stroke after a step of
    :data:`HOLD_STEP` of the span (the peak-to-peak true position over the
    hold's last third), and a :data:`SINE_HZ` Hz sine over
    :data:`SINE_AMPLITUDE` of the span each side (how much the largest error
    after its first quarter exceeds that of the PI part alone). A loop that
    settles shows well under a micrometre; one that limit-cycles, tens
    (``inf`` if it diverges).
    """
    if c.controller.kind != "pismc":
        return 0.0
    rate = c.sampling.rate_hz
    lo, hi = c.limits.stroke_min_um, c.limits.stroke_max_um
    mid, span = 0.5 * (lo + hi), hi - lo
    n = max(int(round(HOLD_S * rate)), 30)
    hold = np.full(n, mid + HOLD_STEP * span)
    hold[: n // 30] = mid
    true = _probe_run(c, hold, mid)
    if true is None:
        return math.inf
    swing = float(np.ptp(true[-(n // 3) :]))  # a transient has died out by then; a limit cycle has not
    n = max(int(round(SINE_S * rate)), 20)
    sine = mid + SINE_AMPLITUDE * span * np.sin(2 * np.pi * SINE_HZ * np.arange(n) / rate)
    with_switch = _probe_run(c, sine, mid)
    pi_only = _probe_run(_with(c, "controller", "smc_gain_V", 0.0), sine, mid)
    if with_switch is None:
        return math.inf
    if pi_only is None:  # pragma: no cover - the PI part is checked stable first
        return swing
    k = n // 4
    excess = float(np.abs(with_switch[k:] - sine[k:]).max() - np.abs(pi_only[k:] - sine[k:]).max())
    return max(swing, excess)


def chatter_limit_um(c: Any) -> float:
    """The chatter :func:`switching_chatter_um` may show: :data:`CHATTER_SHARE` of the stroke's span, µm."""
    return CHATTER_SHARE * (c.limits.stroke_max_um - c.limits.stroke_min_um)


def diagnose_switching(c: Any) -> str:
    """Below which ``controller.smc_gain_V`` the probe's chatter stays small (the other keys as given)."""
    given = c.controller.smc_gain_V
    limit = chatter_limit_um(c)
    lo, hi = 0.0, given  # lo: the PI part alone (checked stable); hi: chatters
    for _ in range(24):
        mid = 0.5 * (lo + hi)
        if switching_chatter_um(_with(c, "controller", "smc_gain_V", mid)) <= limit:
            lo = mid
        else:
            hi = mid
    phi = c.controller.smc_boundary_um
    return (
        f"with the other values as given it stays within {limit:.3g} µm for controller.smc_gain_V "
        f"below about {lo:.3g} V (or widen controller.smc_boundary_um = {phi:g} µm, which lowers "
        f"the gain K/phi inside the boundary layer)"
    )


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
