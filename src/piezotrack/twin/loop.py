"""The compiled closed loop: controller, amplifier, piezo and sensor composed.

:func:`run_loop` advances a batch of independent runs sample by sample at the
controller rate; between samples the continuous plant is integrated with RK4
substeps while the LuGre bristle state takes an exact exponential step.
Rows of the batch are independent (numba ``prange``), so a batch gives the
same result as the same runs one by one.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from piezotrack.twin.components import (
    amplifier_rate,
    bouc_wen_rate,
    clamp,
    creep_output,
    creep_rate,
    lowpass_step,
    lugre_force,
    lugre_g,
    lugre_z_rate,
    lugre_z_step,
    mode_acceleration,
    pi_step,
    rate_alpha,
    slew_limited,
)

# Indices into the parameter vector built by piezotrack.twin.plant.pack_params.
(
    P_TS,
    P_SUB,
    P_WA,
    P_VMIN,
    P_VMAX,
    P_DP,
    P_ALPHA,
    P_BETA,
    P_GAMMA,
    P_A1,
    P_TAU1,
    P_A2,
    P_TAU2,
    P_K,
    P_C,
    P_M,
    P_S0,
    P_S1,
    P_S2,
    P_FC,
    P_FS,
    P_VS,
    P_DECAY,
    P_G0,
    P_CTRL,
    P_KP,
    P_KITS,
    P_UMIN,
    P_UMAX,
    P_LAM,
    P_KSW,
    P_PHI,
    P_XLO,
    P_XHI,
    P_SLEW,
    P_ARATE,
    P_ACAP,
    P_DELAY,
) = range(38)
N_PARAMS = 38

# Indices into the state vector of one run.
S_UA, S_H, S_Q1, S_Q2, S_X, S_V, S_Z, S_YF, S_I, S_SI = range(10)
N_STATE = 10

CTRL_PI, CTRL_OPEN, CTRL_PISMC = 0, 1, 2


@njit(cache=True, inline="always")
def _rates(ua, h, q1, q2, x, v, u_cmd, z, g, f_dist, p):
    ua_r = slew_limited(amplifier_rate(ua, u_cmd, p[P_WA]), p[P_SLEW])
    alpha = rate_alpha(p[P_ALPHA], ua_r, p[P_ARATE], p[P_ACAP])
    h_r = bouc_wen_rate(h, ua_r, p[P_DP], alpha, p[P_BETA], p[P_GAMMA])
    x_h = p[P_DP] * ua - h
    q1_r = creep_rate(x_h, q1, p[P_TAU1])
    q2_r = creep_rate(x_h, q2, p[P_TAU2])
    x_c = creep_output(x_h, q1, q2, p[P_A1], p[P_A2])
    force = lugre_force(z, lugre_z_rate(z, v, p[P_S0], g), v, p[P_S0], p[P_S1], p[P_S2])
    a = mode_acceleration(x, v, x_c, force + f_dist, p[P_K], p[P_C], p[P_M])
    return ua_r, h_r, q1_r, q2_r, v, a


@njit(cache=True, inline="always")
def _rates_at(ua, h, q1, q2, x, v, k, d, u_cmd, z, g, f_dist, p):
    """:func:`_rates` at the state moved ``d`` along the slopes ``k`` (an RK4 stage)."""
    return _rates(
        ua + d * k[0], h + d * k[1], q1 + d * k[2], q2 + d * k[3], x + d * k[4], v + d * k[5], u_cmd, z, g, f_dist, p
    )


# "arcp" lets LLVM turn the divisions by constant parameters (time constants,
# mass) into multiplications by reciprocals hoisted out of the substep loop;
# "contract" allows fused multiply-adds. Both change results only in the last bits.
@njit(cache=True, fastmath={"arcp", "contract"})
def _advance(s, u_cmd, f_dist, p):
    """Integrate the plant state ``s`` over one controller period in place."""
    n_sub = int(p[P_SUB])
    dt = p[P_TS] / n_sub
    ua, h, q1, q2, x, v, z = s[S_UA], s[S_H], s[S_Q1], s[S_Q2], s[S_X], s[S_V], s[S_Z]
    for _ in range(n_sub):
        g = lugre_g(v, p[P_FC], p[P_FS], p[P_VS])
        k1 = _rates(ua, h, q1, q2, x, v, u_cmd, z, g, f_dist, p)
        d = 0.5 * dt
        k2 = _rates_at(ua, h, q1, q2, x, v, k1, d, u_cmd, z, g, f_dist, p)
        k3 = _rates_at(ua, h, q1, q2, x, v, k2, d, u_cmd, z, g, f_dist, p)
        k4 = _rates_at(ua, h, q1, q2, x, v, k3, dt, u_cmd, z, g, f_dist, p)
        w = dt / 6.0
        z = lugre_z_step(z, v, dt, p[P_S0], g)
        ua += w * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
        h += w * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
        q1 += w * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2])
        q2 += w * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3])
        x += w * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4])
        v += w * (k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5])
    s[S_UA], s[S_H], s[S_Q1], s[S_Q2], s[S_X], s[S_V], s[S_Z] = ua, h, q1, q2, x, v, z


@njit(cache=True)
def _control(s, r, p):
    """The feedback law on the filtered measurement; updates integrator state."""
    kind = int(p[P_CTRL])
    if kind == CTRL_OPEN:
        return 0.0
    e = r - s[S_YF]
    if kind == CTRL_PI:
        u, s[S_I] = pi_step(e, s[S_I], p[P_KP], p[P_KITS], p[P_UMIN], p[P_UMAX])
        return u
    # PI sliding mode: s = e + lambda*int(e); u = PI(e) + K*sat(s/phi)
    u_pi, s[S_I] = pi_step(e, s[S_I], p[P_KP], p[P_KITS], p[P_UMIN], p[P_UMAX])
    s[S_SI] += e * p[P_TS]
    sigma = e + p[P_LAM] * s[S_SI]
    return clamp(u_pi + p[P_KSW] * clamp(sigma / p[P_PHI], -1.0, 1.0), p[P_UMIN], p[P_UMAX])


@njit(cache=True, parallel=True)
def run_loop(state, reference, feedforward, dist_v, dist_f, noise, p, actual, true, voltage, diverged):
    """Run ``b`` independent closed loops for ``n`` controller samples.

    Parameters
    ----------
    state : ndarray (b, N_STATE)
        Initial state per run, updated in place to the final state.
    reference, feedforward, dist_v, dist_f, noise : ndarray (b, n)
        Reference (µm), feed-forward voltage (V), voltage disturbance (V),
        force disturbance (N) and measurement noise (µm) per sample.
    p : ndarray (N_PARAMS,)
        Packed parameters.
    actual, true, voltage : ndarray (b, n)
        Outputs: measured position (µm), true position (µm) and the
        commanded amplifier voltage (V) at each sample.
    diverged : ndarray (b,) of int64
        Output: -1, or the first sample at which the true position left
        [P_XLO, P_XHI] or stopped being finite; that run stops there (its
        later outputs are left unset) so a diverging loop costs no more time.

    Notes
    -----
    The sensor reads the true position ``P_DELAY`` whole samples late
    (sensor and ADC delay; before the run it reads the initial position).
    """
    b, n = reference.shape
    delay = int(p[P_DELAY])
    for i in prange(b):
        s = state[i]
        diverged[i] = -1
        past = np.full(delay + 1, s[S_X])  # ring buffer of the last delay+1 positions
        for k in range(n):
            if not (p[P_XLO] <= s[S_X] <= p[P_XHI]):  # also catches NaN
                diverged[i] = k
                true[i, k] = s[S_X]
                break
            past[k % (delay + 1)] = s[S_X]
            y = past[(k + 1) % (delay + 1)] + noise[i, k]
            s[S_YF] = lowpass_step(s[S_YF], y, p[P_DECAY], p[P_G0])
            u = _control(s, reference[i, k], p)
            u_cmd = clamp(u + feedforward[i, k] + dist_v[i, k], p[P_VMIN], p[P_VMAX])
            actual[i, k] = y
            true[i, k] = s[S_X]
            voltage[i, k] = u_cmd
            _advance(s, u_cmd, dist_f[i, k], p)
