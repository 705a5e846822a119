"""The physical blocks of the twin, one small compiled function each.

Each block is a pure function of its state and input so it can be tested on
its own against a closed-form case and composed by :mod:`piezotrack.twin.loop`.
Units: V, µm, N, s; velocities µm/s.
"""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True, inline="always")
def amplifier_rate(u_amp: float, u_cmd: float, omega: float) -> float:
    """First-order amplifier lag: du/dt = omega*(u_cmd - u), V/s."""
    return omega * (u_cmd - u_amp)


@njit(cache=True, inline="always")
def slew_limited(rate: float, slew_max: float) -> float:
    """An amplifier output rate limited to +-slew_max, V/s.

    A current-limited amplifier driving the stack's capacitance C cannot
    change its output faster than dV/dt = I_max / C; ``slew_max = inf``
    leaves ``rate`` unchanged (exactly).
    """
    return min(max(rate, -slew_max), slew_max)


@njit(cache=True, inline="always")
def rate_alpha(alpha: float, u_rate: float, alpha_rate: float, alpha_cap: float) -> float:
    """Bouc-Wen alpha growing with the input rate: alpha*(1 + alpha_rate*|du/dt|), capped.

    A rate-dependent Bouc-Wen hysteresis in the spirit of the rate-dependent
    Prandtl-Ishlinskii model of Ang, Khosla and Riviere (IEEE/ASME Trans.
    Mechatronics 12(2), 134-142, 2007), whose operator weights grow linearly
    with the input rate: here the hysteretic part of the loop (alpha) grows
    linearly with |du/dt| (V/s; ``alpha_rate`` in s/V), so the loop widens
    with the rate as measured on piezo stacks. ``alpha_rate = 0`` gives
    ``alpha`` exactly; the result never exceeds ``alpha_cap`` (< 1).
    """
    return min(alpha * (1.0 + alpha_rate * abs(u_rate)), alpha_cap)


@njit(cache=True, inline="always")
def bouc_wen_rate(h: float, u_rate: float, d_p: float, alpha: float, beta: float, gamma: float) -> float:
    """Bouc-Wen hysteresis state rate (n = 1), µm/s.

    dh/dt = alpha*d_p*du/dt - beta*|du/dt|*h - gamma*du/dt*|h|; the
    hysteretic position is x_h = d_p*u - h.
    """
    return alpha * d_p * u_rate - beta * abs(u_rate) * h - gamma * u_rate * abs(h)


@njit(cache=True, inline="always")
def creep_rate(x_h: float, q: float, tau: float) -> float:
    """One first-order creep branch a/(tau*s + 1) acting on x_h: dq/dt, µm/s."""
    return (x_h - q) / tau


@njit(cache=True, inline="always")
def creep_output(x_h: float, q1: float, q2: float, a1: float, a2: float) -> float:
    """Creep output g_inf*x_h + a1*q1 + a2*q2 with g_inf = 1 - a1 - a2 (DC gain 1), µm."""
    return (1.0 - a1 - a2) * x_h + a1 * q1 + a2 * q2


@njit(cache=True, inline="always")
def lugre_g(v: float, fc: float, fs: float, vs: float) -> float:
    """Stribeck curve g(v) = Fc + (Fs - Fc)*exp(-(v/vs)^2), N."""
    r = v / vs
    return fc + (fs - fc) * math.exp(-r * r)


@njit(cache=True, inline="always")
def lugre_z_rate(z: float, v: float, sigma0: float, g: float) -> float:
    """Bristle deflection rate dz/dt = v - sigma0*|v|*z/g(v), µm/s."""
    return v - sigma0 * abs(v) * z / g


@njit(cache=True, inline="always")
def lugre_z_step(z: float, v: float, dt: float, sigma0: float, g: float) -> float:
    """Exact step of the bristle state with v frozen over dt (stable when stiff).

    z <- z_inf + (z - z_inf)*exp(-a*dt), a = sigma0*|v|/g, z_inf = v/a.
    """
    if v == 0.0:
        return z
    if sigma0 == 0.0:  # no bristle stiffness (friction off): dz/dt = v exactly
        return z + v * dt
    a = sigma0 * abs(v) / g
    z_inf = v / a
    return z_inf + (z - z_inf) * math.exp(-a * dt)


@njit(cache=True, inline="always")
def lugre_force(z: float, z_rate: float, v: float, sigma0: float, sigma1: float, sigma2: float) -> float:
    """Friction force F = sigma0*z + sigma1*dz/dt + sigma2*v, N."""
    return sigma0 * z + sigma1 * z_rate + sigma2 * v


@njit(cache=True, inline="always")
def mode_acceleration(x: float, v: float, x_c: float, force: float, k: float, c: float, m: float) -> float:
    """First mechanical mode m*a + c*v + k*x = k*x_c - force, in µm/s^2.

    k in N/µm, c in N·s/m, m in kg, v in µm/s, force in N.
    """
    return (k * (x_c - x) - c * 1e-6 * v - force) / m * 1e6


@njit(cache=True, inline="always")
def lowpass_step(y_f: float, y: float, decay: float, gain: float) -> float:
    """Exact ZOH step of G0*wc/(s + wc): decay = exp(-wc*Ts)."""
    return decay * y_f + (1.0 - decay) * gain * y


@njit(cache=True, inline="always")
def pi_step(error: float, integral: float, kp: float, ki_ts: float, u_min: float, u_max: float) -> tuple[float, float]:
    """Discrete PI with output limits and conditional-integration anti-windup.

    Returns (u, new_integral). The integral is held whenever integrating would
    push a saturated output further into its limit.
    """
    new_integral = integral + ki_ts * error
    u = kp * error + new_integral
    if u > u_max:
        if error > 0.0:
            new_integral = integral
        u = u_max
    elif u < u_min:
        if error < 0.0:
            new_integral = integral
        u = u_min
    return u, new_integral


@njit(cache=True, inline="always")
def clamp(value: float, low: float, high: float) -> float:
    """``value`` limited to [low, high]."""
    return min(max(value, low), high)
