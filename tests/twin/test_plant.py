"""The twin as a plant: seeding, batches, noise, input checks, disturbances, open loop."""

import math

import numpy as np
import pytest

from piezotrack.errors import DataError
from piezotrack.plant import Plant
from piezotrack.trajectory import Trajectory
from piezotrack.twin import PlantConfig, TwinPlant
from piezotrack.twin.plant import equilibrium_voltage, rest_state, virgin_hysteresis

FRICTION_OFF = {"sigma0_N_per_um": 0.0, "sigma1_Ns_per_um": 0.0, "sigma2_Ns_per_um": 0.0}


@pytest.fixture
def plant():
    p = TwinPlant()
    p.reset(seed=7)
    return p


@pytest.fixture
def refs():
    t = np.arange(3000) * 1e-4
    return np.stack([30 + 10 * np.sin(2 * np.pi * f * t) for f in (2.0, 5.0, 11.0)])


def test_twin_is_a_plant(plant):
    assert isinstance(plant, Plant)
    assert plant.dt == pytest.approx(1e-4)
    assert plant.limits.stroke_um == (-5.0, 65.0)
    assert plant.limits.voltage_V == (-30.0, 150.0)


# --------------------------------------------------------------------------- seeding


def test_batch_equals_sequential(refs):
    batch_plant, seq_plant = TwinPlant(), TwinPlant()
    batch_plant.reset(seed=3)
    seq_plant.reset(seed=3)
    batch = batch_plant.run_batch(refs)
    one_by_one = [seq_plant.run(r) for r in refs]
    for a, b in zip(batch, one_by_one, strict=True):
        for signal in ("reference", "actual", "true", "voltage"):
            np.testing.assert_array_equal(a[signal], b[signal])


def test_same_seed_same_result_other_seed_other_noise(refs):
    p = TwinPlant()
    p.reset(seed=11)
    first = p.run(refs[0])
    second = p.run(refs[0])  # the next run of the sequence: new noise
    p.reset(seed=11)
    again = p.run(refs[0])
    p.reset(seed=12)
    other = p.run(refs[0])
    np.testing.assert_array_equal(first["actual"], again["actual"])
    np.testing.assert_array_equal(first["true"], again["true"])
    noise = [r["actual"] - r["true"] for r in (first, second, other)]
    assert not np.allclose(noise[0], noise[1])
    assert not np.allclose(noise[0], noise[2])
    assert abs(np.corrcoef(noise[0], noise[2])[0, 1]) < 0.1


def test_noise_rms_is_the_configured_one():
    p = TwinPlant()
    p.reset(seed=0)
    run = p.run(np.full(40_000, 30.0))
    noise = run["actual"] - run["true"]
    assert np.sqrt(np.mean(noise**2)) == pytest.approx(0.05, rel=0.03)
    assert abs(noise.mean()) < 0.002
    quiet = TwinPlant(PlantConfig().replace(sensor={"noise_rms_um": 0.0}))
    quiet.reset(seed=0)
    q = quiet.run(np.full(1000, 30.0))
    np.testing.assert_array_equal(q["actual"], q["true"])


# --------------------------------------------------------------------------- input checks


def test_nan_reference_is_a_data_error(plant):
    ref = np.full(100, 30.0)
    ref[17] = np.nan
    with pytest.raises(DataError, match="sample 17"):
        plant.run(ref)
    with pytest.raises(DataError, match="sample 17"):
        plant.run_batch(np.stack([np.full(100, 30.0), ref]))


def test_out_of_stroke_reference_is_a_data_error(plant):
    ref = np.full(100, 30.0)
    ref[50] = 80.0
    with pytest.raises(DataError, match=r"outside the stroke \[-5, 65\] µm"):
        plant.run(ref)


def test_bad_shapes_and_inputs_are_data_errors(plant):
    with pytest.raises(DataError, match="shape"):
        plant.run_batch(np.full(100, 30.0))
    with pytest.raises(DataError, match="disturbance_V must have the shape"):
        plant.run_batch(np.full((2, 100), 30.0), disturbance_V=np.zeros((1, 100)))
    bad = np.zeros((1, 100))
    bad[0, 3] = np.inf
    with pytest.raises(DataError, match="feedforward_V contains NaN or inf"):
        plant.run_batch(np.full((1, 100), 30.0), feedforward_V=bad)


def test_wrong_rate_trajectory_is_a_data_error(plant):
    tr = Trajectory(1e-3, {"reference": np.full(100, 30.0)})
    with pytest.raises(DataError, match="1000 Hz"):
        plant.run(tr)


# --------------------------------------------------------------------------- behaviour


def test_holds_a_constant_reference_from_rest(plant):
    run = plant.run(np.full(5000, 25.0))
    assert np.abs(run["true"] - 25.0).max() < 0.05  # only the fed-back noise moves it
    # without noise it starts, and stays, exactly at rest at the equilibrium voltage
    quiet = TwinPlant(PlantConfig().replace(sensor={"noise_rms_um": 0.0}))
    quiet.reset(seed=0)
    run = quiet.run(np.full(5000, 25.0))
    np.testing.assert_allclose(run["true"], 25.0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(run["voltage"], equilibrium_voltage(25.0, quiet.config), atol=1e-9)


def test_disturbances_change_the_output():
    n = 3000
    ref = np.full(n, 30.0)
    step = np.where(np.arange(n) >= 1000, 1.0, 0.0)

    def run(**inputs):
        p = TwinPlant()
        p.reset(seed=5)
        return p.run(ref, **inputs)

    base = run()
    volt = run(disturbance_V=1.5 * step)
    force = run(disturbance_N=20.0 * step)
    window = slice(1000, 1100)
    dv = volt["true"][window] - base["true"][window]
    df = force["true"][window] - base["true"][window]
    assert dv.max() > 0.3  # more voltage: the actuator extends
    assert df.min() < -0.3  # a compressive force: it is pushed back
    np.testing.assert_array_equal(base["true"][:1000], volt["true"][:1000])
    # the PI loop rejects both: back on the reference after 0.1 s
    late = slice(-500, None)
    assert abs(volt["true"][late].mean() - base["true"][late].mean()) < 0.005
    assert abs(force["true"][late].mean() - base["true"][late].mean()) < 0.005
    # the voltage disturbance appears in the commanded voltage
    assert volt["voltage"][1000] - base["voltage"][1000] == pytest.approx(1.5, abs=1e-9)


def test_open_loop_follows_the_feedforward_voltage():
    cfg = PlantConfig().replace(controller={"kind": "open"})
    n = 2000
    ff = np.full(n, 100.0)
    outs = []
    for ref in (np.zeros(n), np.full(n, 500.0)):  # the reference is ignored (not even checked)
        p = TwinPlant(cfg)
        p.reset(seed=1)
        outs.append(p.run(ref, feedforward_V=ff))
    np.testing.assert_array_equal(outs[0]["true"], outs[1]["true"])
    np.testing.assert_array_equal(outs[0]["voltage"], ff)
    x_rest = cfg.hysteresis.d_p * 100.0 - float(virgin_hysteresis(100.0, cfg))
    np.testing.assert_allclose(outs[0]["true"], x_rest, atol=1e-9)  # at rest, and stays there
    # the amplifier limits clamp the commanded voltage
    p = TwinPlant(cfg)
    p.reset(seed=1)
    clipped = p.run(np.zeros(n), feedforward_V=np.full(n, 400.0))
    assert clipped["voltage"].max() == cfg.amplifier.v_max


def test_open_loop_creep_step_matches_closed_form():
    # friction off, so the only slow dynamics is the creep of x_h
    cfg = PlantConfig().replace(controller={"kind": "open"}, friction=FRICTION_OFF)
    c = cfg.creep
    n = 20_000  # 2 s
    ff = np.full(n, 100.0)
    ff[0] = 0.0  # at rest at 0 V, then a voltage step
    p = TwinPlant(cfg)
    p.reset(seed=0)
    true = p.run(np.zeros(n), feedforward_V=ff)["true"]
    x_h = cfg.hysteresis.d_p * 100.0 - float(virgin_hysteresis(100.0, cfg))
    t = (np.arange(n) - 1) * p.dt  # the step acts from the end of sample 0
    late = t >= 0.02  # after the amplifier lag and the mechanical ringing
    expected = x_h * (1 - c.a1 * np.exp(-t / c.tau1_s) - c.a2 * np.exp(-t / c.tau2_s))
    np.testing.assert_allclose(true[late], expected[late], rtol=0, atol=2e-3)
    assert true[-1] - true[200] > 0.3  # and the creep is really there


def test_open_loop_hysteresis_loop_is_point_symmetric():
    cfg = PlantConfig().replace(controller={"kind": "open"}, creep={"a1": 0.0, "a2": 0.0})
    per = 2000  # samples per period: 5 Hz
    t = np.arange(6 * per) * cfg.dt
    u = 75.0 - 75.0 * np.cos(2 * math.pi * 5.0 * t)
    p = TwinPlant(cfg)
    p.reset(seed=0)
    x = p.run(np.zeros(t.size), feedforward_V=u)["true"][-per:]
    centre = 0.5 * (x.max() + x.min())
    half = per // 2
    np.testing.assert_allclose(x[half:] - centre, -(x[:half] - centre), rtol=0, atol=2e-3)
    assert np.abs(x[half:] - x[:half][::-1]).max() > 5.0  # a wide loop, not a line


def test_rest_state_is_at_rest():
    cfg = PlantConfig()
    s = rest_state(cfg, position_um=42.0)
    u = equilibrium_voltage(42.0, cfg)
    assert cfg.hysteresis.d_p * u - float(virgin_hysteresis(u, cfg)) == pytest.approx(42.0)
    assert s[4] == pytest.approx(42.0)  # S_X
