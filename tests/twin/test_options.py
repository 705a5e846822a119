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
    b = TwinPlant(
        PlantConfig().replace(
            hysteresis={"alpha_rate_s_per_V": 0.0},
            amplifier={"current_max_mA": 0.0, "capacitance_uF": 5.0},
            sensor={"delay_samples": 0},
        )
    )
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


def _reference_runs() -> list:
    p = TwinPlant()
    p.reset(seed=3)
    t = np.arange(6000) * 1e-4
    refs = np.stack([30 + 30 * np.sin(w * t) for w in (5, 30, 50)])
    runs = list(p.run_batch(refs))
    q = p.with_feedback("pismc", smc_gain_V=5.0, smc_boundary_um=20.0)
    q.reset(seed=4)
    runs.append(q.run(refs[2], feedforward_V=np.sin(50 * t)))
    o = p.with_feedback("open")
    o.reset(seed=5)
    runs.append(o.run(np.zeros(6000), feedforward_V=75 + 75 * np.sin(30 * t)))
    return runs


def _summary(runs: list) -> np.ndarray:
    """Per run and signal: mean, rms and three samples (what any change in the physics moves)."""
    rows = []
    for run in runs:
        for k in ("actual", "true", "voltage"):
            x = np.asarray(run[k])
            rows.append([x.mean(), np.sqrt(np.mean(x**2)), x[1000], x[3000], x[-1]])
    return np.array(rows)


#: :func:`_summary` of the reference twin's runs, computed with the twin before the
#: rate-dependent options existed (main at aa93700). Compared to 1e-9 relative, not bit for
#: bit: another numpy/numba build may change the last bits, never the ninth digit.
REFERENCE_SUMMARY = np.array(
    [
        [49.92396741553146, 50.67788265102841, 43.93360983481831, 59.94121002880834, 34.71538457873444],
        [49.92400513397481, 50.67801916785297, 43.99384614825123, 59.90262066443355, 34.76423649564264],
        [108.91440262648452, 110.98903851353458, 101.33798414850503, 134.3252530198248, 61.088889959671405],
        [30.73639373550433, 37.52137713264708, 37.54697780605831, 45.49322300028904, 5.182026149528403],
        [30.73621489517455, 37.52073935879756, 37.48518756505507, 45.50338601105767, 5.155612762966662],
        [60.377804466788355, 80.9111458459884, 67.98305725612293, 88.68787924852866, 1.1331051220359716],
        [31.055908564408746, 37.56249012084471, 0.443551571544027, 53.54033669009733, 0.33708590928421484],
        [31.05629929027239, 37.562821790844026, 0.5134641555997659, 53.47595535364029, 0.4112968074140454],
        [61.24198504194091, 80.90244684869553, -14.961101122393348, 112.21758344962431, -15.763606920878626],
        [31.041211947848016, 37.55839191607414, 0.5417781330984768, 53.43813371408313, 0.3290084166472832],
        [31.040907859607046, 37.55770982711602, 0.5207591297387809, 53.43400658361301, 0.387917811335659],
        [61.18804135148635, 80.93313547654016, -14.880127449244759, 112.06719184764223, -15.790262377138129],
        [38.74287548779959, 44.313134152988475, 45.971839007061355, 54.03433597124975, 13.823677316071375],
        [38.74312919012865, 44.31332448287103, 45.94150662818783, 54.02279549585224, 13.74310370834841],
        [76.42003965776487, 93.42228894997119, 85.58400060449004, 105.90888639313175, 18.527638913631847],
    ]
)


def test_the_reference_twin_is_unchanged_by_the_options():
    np.testing.assert_allclose(
        _summary(_reference_runs()),
        REFERENCE_SUMMARY,
        rtol=1e-9,
        atol=1e-12,
        err_msg="the reference twin's PI, PISMC and open-loop runs changed; the options must be exact no-ops when off",
    )
