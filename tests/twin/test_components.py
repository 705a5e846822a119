"""The twin's compiled blocks, each against a closed-form case.

The blocks are numba functions; called from Python they run compiled, one
call at a time. The continuous ones are integrated here with a plain RK4 loop
and small steps, so each comparison is with the exact solution of the ODE the
block claims to implement.
"""

import math

import numpy as np
import pytest

from piezotrack.twin import PlantConfig, loop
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
)
from piezotrack.twin.plant import pack_params, virgin_hysteresis


def rk4(rate, y0, dt, n, t0=0.0):
    """Integrate ``dy/dt = rate(y, t)`` (y an ndarray) ``n`` steps; returns (times, states)."""
    y = np.array(y0, dtype=float)
    ys = [y.copy()]
    t = t0
    for _ in range(n):
        k1 = rate(y, t)
        k2 = rate(y + 0.5 * dt * k1, t + 0.5 * dt)
        k3 = rate(y + 0.5 * dt * k2, t + 0.5 * dt)
        k4 = rate(y + dt * k3, t + dt)
        y = y + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += dt
        ys.append(y.copy())
    return t0 + dt * np.arange(n + 1), np.array(ys)


@pytest.fixture(scope="module")
def cfg():
    return PlantConfig()


# --------------------------------------------------------------------------- amplifier


def test_amplifier_step_is_first_order_lag(cfg):
    omega = 2 * math.pi * cfg.amplifier.bandwidth_hz
    tau = 1 / omega
    t, y = rk4(lambda y, t: np.array([amplifier_rate(y[0], 100.0, omega)]), [0.0], tau / 50, 250)
    expected = 100.0 * (1 - np.exp(-t / tau))
    np.testing.assert_allclose(y[:, 0], expected, rtol=0, atol=1e-7)
    assert y[50, 0] == pytest.approx(100 * (1 - math.exp(-1)), abs=1e-7)  # one time constant


# --------------------------------------------------------------------------- Bouc-Wen


def test_bouc_wen_without_beta_gamma_is_linear(cfg):
    d_p, alpha = cfg.hysteresis.d_p, cfg.hysteresis.alpha

    def u(t):
        return 50 * np.sin(t) + 20 * np.sin(3 * t)

    def u_rate(t):
        return 50 * np.cos(t) + 60 * np.cos(3 * t)

    t, h = rk4(lambda h, t: np.array([bouc_wen_rate(h[0], u_rate(t), d_p, alpha, 0.0, 0.0)]), [0.0], 1e-3, 6000)
    x_h = d_p * u(t) - h[:, 0]
    np.testing.assert_allclose(x_h, d_p * (1 - alpha) * u(t), rtol=0, atol=1e-9)


@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_bouc_wen_virgin_sweep_matches_closed_form(cfg, direction):
    hp = cfg.hysteresis
    # du/dt = direction V/s, so u = direction * t
    t, h = rk4(
        lambda h, t: np.array([bouc_wen_rate(h[0], direction, hp.d_p, hp.alpha, hp.beta, hp.gamma)]), [0.0], 0.1, 1500
    )
    u = direction * t
    rate = hp.beta + hp.gamma
    closed = np.sign(u) * hp.alpha * hp.d_p / rate * (1 - np.exp(-rate * np.abs(u)))
    np.testing.assert_allclose(h[:, 0], closed, rtol=0, atol=1e-9)
    np.testing.assert_allclose(virgin_hysteresis(u, cfg), closed, rtol=0, atol=1e-12)
    # far from linear (alpha*d_p*u = 21.5 µm at 150 V): the saturation is really tested
    assert abs(h[-1, 0]) < 0.5 * hp.alpha * hp.d_p * 150


def test_bouc_wen_loop_is_point_symmetric_for_a_symmetric_sine(cfg):
    hp = cfg.hysteresis
    amp, n = 75.0, 2000  # V, steps per period of sin(t)
    dt = 2 * math.pi / n
    t, h = rk4(
        lambda h, t: np.array([bouc_wen_rate(h[0], amp * math.cos(t), hp.d_p, hp.alpha, hp.beta, hp.gamma)]),
        [0.0],
        dt,
        6 * n,
    )
    x_h = hp.d_p * amp * np.sin(t) - h[:, 0]
    last = x_h[5 * n : 6 * n]
    half = n // 2
    # point symmetry about the origin: x_h(t + T/2) = -x_h(t)
    np.testing.assert_allclose(last[half:], -last[:half], rtol=0, atol=1e-4)
    # and it is a real loop: the two branches differ by several µm at u = 0
    up, down = x_h[5 * n], x_h[5 * n + half]  # sin(t) = 0 rising, then falling
    assert abs(down - up) > 5.0


# --------------------------------------------------------------------------- creep


def test_creep_step_response(cfg):
    c = cfg.creep
    x_h = 7.0

    def rate(q, t):
        return np.array([creep_rate(x_h, q[0], c.tau1_s), creep_rate(x_h, q[1], c.tau2_s)])

    t, q = rk4(rate, [0.0, 0.0], 2e-3, 5000)  # 10 s
    out = np.array([creep_output(x_h, q1, q2, c.a1, c.a2) for q1, q2 in q])
    expected = x_h * (1 - c.a1 * np.exp(-t / c.tau1_s) - c.a2 * np.exp(-t / c.tau2_s))
    np.testing.assert_allclose(out, expected, rtol=0, atol=1e-9)
    assert out[0] == pytest.approx(x_h * (1 - c.a1 - c.a2))  # g_inf jumps at once
    assert creep_output(x_h, x_h, x_h, c.a1, c.a2) == pytest.approx(x_h)  # DC gain 1


# --------------------------------------------------------------------------- mechanics


def test_mechanical_mode_step_is_a_damped_oscillator(cfg):
    m = cfg.mechanics
    k, c, mass = m.stiffness_N_per_um, m.damping_Ns_per_m, m.mass_kg
    x_c = 1.0  # µm, a step at t = 0

    def rate(s, t):
        return np.array([s[1], mode_acceleration(s[0], s[1], x_c, 0.0, k, c, mass)])

    t, s = rk4(rate, [0.0, 0.0], 1e-6, 3000)
    wn, zeta = 2 * math.pi * m.resonance_hz, m.damping_ratio
    wd = wn * math.sqrt(1 - zeta**2)
    ratio = zeta / math.sqrt(1 - zeta**2)
    expected = x_c * (1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + ratio * np.sin(wd * t)))
    np.testing.assert_allclose(s[:, 0], expected, rtol=0, atol=1e-8)
    assert s[:, 0].max() == pytest.approx(
        1 + math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2)), abs=1e-4
    )  # the overshoot of a 5 % damped mode


def test_mode_force_pushes_back(cfg):
    m = cfg.mechanics
    # at rest at x = x_c, a force F gives an acceleration -F/m (µm/s^2)
    a = mode_acceleration(1.0, 0.0, 1.0, 2.0, m.stiffness_N_per_um, m.damping_Ns_per_m, m.mass_kg)
    assert a == pytest.approx(-2.0 / m.mass_kg * 1e6)


# --------------------------------------------------------------------------- LuGre


def test_stribeck_curve(cfg):
    f = cfg.friction
    assert lugre_g(0.0, f.fc_N, f.fs_N, f.vs_um_per_s) == pytest.approx(f.fs_N)
    assert lugre_g(f.vs_um_per_s, f.fc_N, f.fs_N, f.vs_um_per_s) == pytest.approx(f.fc_N + (f.fs_N - f.fc_N) / math.e)
    assert lugre_g(-10 * f.vs_um_per_s, f.fc_N, f.fs_N, f.vs_um_per_s) == pytest.approx(f.fc_N)


@pytest.mark.parametrize("v", [150.0, -40.0, 3000.0])
def test_lugre_exact_step_equals_the_ode_solution(cfg, v):
    f = cfg.friction
    g = lugre_g(v, f.fc_N, f.fs_N, f.vs_um_per_s)
    s0 = f.sigma0_N_per_um
    z0 = 0.05
    a = s0 * abs(v) / g
    z_inf = g / s0 * math.copysign(1.0, v)
    for dt in (1e-6, 1e-5, 1e-3):
        closed = z_inf + (z0 - z_inf) * math.exp(-a * dt)
        assert lugre_z_step(z0, v, dt, s0, g) == pytest.approx(closed, rel=1e-12, abs=1e-15)
    # independently: integrate dz/dt with small RK4 steps over 1e-5 s
    n = 2000
    _, z = rk4(lambda z, t: np.array([lugre_z_rate(z[0], v, s0, g)]), [z0], 1e-5 / n, n)
    assert lugre_z_step(z0, v, 1e-5, s0, g) == pytest.approx(z[-1, 0], rel=1e-9, abs=1e-12)
    # steady state: z_inf = g(v)/sigma0 * sign(v), where dz/dt vanishes
    assert lugre_z_step(z0, v, 10.0, s0, g) == pytest.approx(z_inf, rel=1e-12)
    assert lugre_z_rate(z_inf, v, s0, g) == pytest.approx(0.0, abs=1e-9 * abs(v))


def test_lugre_step_at_rest_and_without_bristles(cfg):
    f = cfg.friction
    assert lugre_z_step(0.07, 0.0, 1e-5, f.sigma0_N_per_um, f.fs_N) == 0.07
    # sigma0 = 0 (friction off) is allowed by the config: dz/dt = v exactly
    assert lugre_z_step(0.07, 200.0, 1e-5, 0.0, f.fs_N) == pytest.approx(0.07 + 200.0 * 1e-5)


def test_lugre_force_adds_its_terms():
    assert lugre_force(0.1, 2.0, 300.0, 20.0, 2e-3, 2e-4) == pytest.approx(20.0 * 0.1 + 2e-3 * 2.0 + 2e-4 * 300.0)


# --------------------------------------------------------------------------- sensor filter


def test_lowpass_zoh_step_samples_the_continuous_response(cfg):
    ts = cfg.dt
    wc = 2 * math.pi * cfg.sensor.filter_corner_hz
    decay = pack_params(cfg)[loop.P_DECAY]
    assert decay == pytest.approx(math.exp(-wc * ts))
    gain = 1.3
    y_f, out = 0.0, []
    for _ in range(40):
        y_f = lowpass_step(y_f, 2.0, decay, gain)
        out.append(y_f)
    k = np.arange(1, 41)
    np.testing.assert_allclose(out, gain * 2.0 * (1 - np.exp(-wc * k * ts)), rtol=1e-12)


# --------------------------------------------------------------------------- PI


def test_pi_with_constant_error_ramps(cfg):
    kp = cfg.controller.kp_V_per_um
    ki_ts = kp / cfg.controller.ti_s * cfg.dt
    e, integral = 0.2, 0.0
    for k in range(1, 51):
        u, integral = pi_step(e, integral, kp, ki_ts, -1e9, 1e9)
        assert u == pytest.approx(kp * e + ki_ts * e * k, rel=1e-12)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_pi_anti_windup_holds_the_integral_at_the_limit(sign):
    kp, ki_ts, u_min, u_max = 0.5, 0.1, -10.0, 10.0
    e, integral = 4.0 * sign, 0.0
    integrals = []
    for _ in range(200):
        u, integral = pi_step(e, integral, kp, ki_ts, u_min, u_max)
        integrals.append(integral)
    limit = u_max if sign > 0 else u_min
    assert u == limit
    # the integral stopped growing once the output saturated
    assert integrals[-1] == integrals[-100]
    assert abs(kp * e + integrals[-1]) <= abs(limit) + abs(ki_ts * e)
    # no windup: the output leaves the limit on the first sample of reversed error
    u, _ = pi_step(-0.5 * sign, integral, kp, ki_ts, u_min, u_max)
    assert abs(u) < abs(limit)


def test_clamp():
    assert clamp(5.0, -1.0, 2.0) == 2.0
    assert clamp(-5.0, -1.0, 2.0) == -1.0
    assert clamp(0.5, -1.0, 2.0) == 0.5
