"""The twin's rate-dependent options: off by default, each with the effect it claims."""

from __future__ import annotations

import numpy as np
import pytest

from piezotrack.errors import ConfigError
from piezotrack.twin import PlantConfig, TwinPlant
from piezotrack.twin.config import from_dict
from piezotrack.twin.plant import slew_limit_V_per_s

T = np.arange(4000) * 1e-4


def _open_loop(config: PlantConfig, drive: np.ndarray):
    plant = TwinPlant(config.replace(controller={"kind": "open"}, sensor={"noise_rms_um": 0.0}))
    plant.reset(seed=0)
    return plant.run(np.zeros_like(drive), feedforward_V=drive)


def _loop_width(config: PlantConfig, omega: float) -> float:
    """Widest gap between the rising and falling branches of x against u, µm (last period)."""
    period = 2 * np.pi / omega
    dt = config.dt
    n = int(round(3 * period / dt))
    t = np.arange(n) * dt
    drive = 75 - 75 * np.cos(omega * t)
    run = _open_loop(config, drive)
    last = slice(n - int(round(period / dt)), n)
    u, x = drive[last], run["true"][last]
    rising = np.gradient(u) > 0
    grid = np.linspace(20, 130, 23)
    up = np.interp(grid, u[rising][np.argsort(u[rising])], x[rising][np.argsort(u[rising])])
    down = np.interp(grid, u[~rising][np.argsort(u[~rising])], x[~rising][np.argsort(u[~rising])])
    return float(np.max(np.abs(up - down)))


def test_options_are_off_by_default():
    c = PlantConfig()
    assert c.hysteresis.alpha_rate_s_per_V == 0.0
    assert c.amplifier.current_max_mA == 0.0
    assert c.sensor.delay_samples == 0
    assert slew_limit_V_per_s(c) == np.inf


def test_explicit_zero_options_give_identical_runs():
    ref = 30 + 20 * np.sin(50 * T)
    a = TwinPlant()
    b = TwinPlant(PlantConfig().replace(hysteresis={"alpha_rate_s_per_V": 0.0},
                                        amplifier={"current_max_mA": 0.0, "capacitance_uF": 5.0},
                                        sensor={"delay_samples": 0}))
    a.reset(seed=1)
    b.reset(seed=1)
    ra, rb = a.run(ref), b.run(ref)
    for key in ("actual", "true", "voltage"):
        np.testing.assert_array_equal(ra[key], rb[key])


def test_rate_dependent_hysteresis_widens_the_loop_with_rate():
    rated = PlantConfig().replace(hysteresis={"alpha_rate_s_per_V": 2e-4})
    slow, fast = _loop_width(rated, 5.0), _loop_width(rated, 50.0)
    assert fast > 1.2 * slow
    # the reference twin's loop does not widen (rate-independent Bouc-Wen)
    plain_slow, plain_fast = _loop_width(PlantConfig(), 5.0), _loop_width(PlantConfig(), 50.0)
    assert plain_fast == pytest.approx(plain_slow, rel=0.05)
    assert slow == pytest.approx(plain_slow, rel=0.1)  # at a low rate it is nearly the plain loop


def test_the_current_limit_bounds_the_amplifier_slew_rate():
    config = PlantConfig().replace(amplifier={"current_max_mA": 30.0, "capacitance_uF": 6.0})
    assert slew_limit_V_per_s(config) == pytest.approx(5000.0)
    drive = np.where(T > 0.01, 100.0, 0.0)  # a 100 V step
    free, limited = _open_loop(PlantConfig(), drive), _open_loop(config, drive)
    # 100 V at 5000 V/s takes 20 ms; the free amplifier (3 kHz corner) takes well under 1 ms
    k = int(round(0.02 / 1e-4))  # 10 ms after the step
    assert limited["true"][k] < 0.6 * free["true"][k]
    assert limited["true"][k] > 0.3 * free["true"][k]
    np.testing.assert_allclose(limited["true"][-1], free["true"][-1], rtol=0.02)


@pytest.mark.parametrize("delay", [1, 3])
def test_the_sensor_delay_shifts_the_measurement_by_whole_samples(delay):
    config = PlantConfig().replace(sensor={"noise_rms_um": 0.0})
    drive = 75 - 75 * np.cos(30 * T)
    base = _open_loop(config, drive)
    late = _open_loop(config.replace(sensor={"delay_samples": delay}), drive)
    np.testing.assert_array_equal(late["true"], base["true"])
    np.testing.assert_array_equal(late["actual"][delay:], base["actual"][:-delay])
    assert np.all(late["actual"][:delay] == base["actual"][0])


def test_a_delay_can_make_the_loop_unstable_and_is_refused_naming_the_key():
    # kp = 0.5 is stable without a delay and with 10 samples, not with 40 (4 ms of lag)
    from_dict({"sensor": {"delay_samples": 10}, "controller": {"kp_V_per_um": 0.5}})
    with pytest.raises(ConfigError, match="unstable"):
        from_dict({"sensor": {"delay_samples": 40}, "controller": {"kp_V_per_um": 0.5}})


def test_a_current_limit_without_a_capacitance_is_refused():
    with pytest.raises(ConfigError, match="amplifier.capacitance_uF"):
        from_dict({"amplifier": {"current_max_mA": 50.0}})


#: sha256 of the runs in :func:`_reference_digest`, computed with the twin before the
#: rate-dependent options existed (main at aa93700, numpy/numba of the shared venv).
REFERENCE_DIGEST = "0c005b9a03aaf4244ce087bcaa3cd761e31f68c74d006a0bcc305e8c7f5a3399"


def _reference_digest() -> str:
    import hashlib

    p = TwinPlant()
    p.reset(seed=3)
    t = np.arange(6000) * 1e-4
    refs = np.stack([30 + 30 * np.sin(w * t) for w in (5, 30, 50)])
    h = hashlib.sha256()
    runs = list(p.run_batch(refs))
    q = p.with_feedback("pismc", smc_gain_V=5.0, smc_boundary_um=20.0)
    q.reset(seed=4)
    runs.append(q.run(refs[2], feedforward_V=np.sin(50 * t)))
    o = p.with_feedback("open")
    o.reset(seed=5)
    runs.append(o.run(np.zeros(6000), feedforward_V=75 + 75 * np.sin(30 * t)))
    for run in runs:
        for k in ("actual", "true", "voltage"):
            h.update(np.ascontiguousarray(run[k]).tobytes())
    return h.hexdigest()


def test_the_reference_twin_is_bit_identical_to_before_the_options():
    assert _reference_digest() == REFERENCE_DIGEST, (
        "the reference twin's PI, PISMC and open-loop runs changed bit for bit; the options must be "
        "exact no-ops when off (a different numpy/numba or CPU can also change the last bits)"
    )
