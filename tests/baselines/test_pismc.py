"""PI-PISMC on the twin: identification, feed-forward, plant handling, and that it beats PI."""

from __future__ import annotations

import numpy as np
import pytest

from piezotrack.analysis.metrics import tracking_errors
from piezotrack.baselines import PIPISMC, UnsupportedPlantError
from piezotrack.baselines.pismc import identification_voltage, pismc_config
from piezotrack.trajectory import Trajectory
from piezotrack.twin import PlantConfig, TwinPlant


@pytest.fixture
def fitted() -> PIPISMC:
    # a short identification (1.5 s of simulated time) keeps the test quick
    return PIPISMC(identification_hz=2.0, identification_cycles=3, skip_s=0.5, seed=3).fit(TwinPlant())


@pytest.fixture
def sine_30() -> Trajectory:
    t = np.arange(10000) * 1e-4  # 1 s of 30 + 30 sin(30 t)
    return Trajectory(1e-4, {"desired": 30 + 30 * np.sin(30 * t)}, name="sine30")


def test_identified_weights_look_like_the_twins_hysteresis(fitted):
    w = fitted.model_.weights_
    assert (w >= 0).all()
    assert 0.25 < w[0] < 0.36  # the slope right after a reversal
    assert w.sum() == pytest.approx(0.511, abs=0.03)  # d_p: the slope of the full loop
    assert fitted.model_.rms_residual_ < 0.4
    assert fitted.identification_["voltage"].max() == pytest.approx(150.0, abs=0.5)


def test_pismc_beats_plain_pi_on_a_sine(fitted, sine_30, twin):
    skip = 2 * np.pi / 30
    yd = sine_30["desired"]
    pi = tracking_errors(yd, twin.run(yd)["actual"], dt=1e-4, skip_s=skip)
    run = fitted.track(twin, sine_30)
    ours = tracking_errors(yd, run["actual"], dt=1e-4, skip_s=skip)
    assert pi.erms_um == pytest.approx(2.28, rel=0.05)  # the twin's documented PI figure
    assert ours.erms_um < 0.1 * pi.erms_um
    assert ours.emax_um < 0.25 * pi.emax_um
    np.testing.assert_array_equal(run["desired"], yd)


def test_feedforward_starts_at_zero_and_spans_the_voltage_range(fitted, sine_30):
    ff = fitted.feedforward(sine_30["desired"])
    v0 = fitted.model_.inverse(sine_30["desired"][:1])[0]
    assert ff[0] == 0.0
    # 0 um on a falling branch needs a negative voltage (the loop's remanence)
    assert -30.0 < ff.min() + v0 < -5.0
    assert 130.0 < ff.max() + v0 < 150.0


def test_a_twin_is_switched_to_the_pismc_law_with_the_methods_gains(fitted):
    loop = fitted.closed_loop(TwinPlant())
    c = loop.config.controller
    assert (c.kind, c.smc_lambda_per_s, c.smc_gain_V, c.smc_boundary_um) == (
        "pismc",
        fitted.smc_lambda_per_s,
        fitted.smc_gain_V,
        fitted.smc_boundary_um,
    )
    assert c.kp_V_per_um == PlantConfig().controller.kp_V_per_um  # None keeps the plant's


def test_a_pismc_twin_is_used_as_given(fitted, sine_30):
    config = pismc_config(PlantConfig(), smc_lambda_per_s=0.0, smc_gain_V=0.0, smc_boundary_um=1.0)
    a, b = TwinPlant(config), TwinPlant(config)
    a.reset(seed=5)
    b.reset(seed=5)
    yd = sine_30["desired"]
    expected = b.run(yd, feedforward_V=fitted.feedforward(yd))["actual"]
    np.testing.assert_array_equal(fitted.track(a, sine_30)["actual"], expected)


def test_a_plant_without_the_pismc_controller_is_refused(fitted, sine_30):
    class Replay:  # a minimal non-twin plant
        dt = 1e-4

        def run(self, reference, **inputs):
            raise AssertionError("must not be run")

    needs = "needs the input 'feedforward_V' and feedback 'pismc'; Replay declares inputs nothing"
    with pytest.raises(UnsupportedPlantError, match=needs):
        fitted.track(Replay(), sine_30)


def test_fit_on_an_open_loop_recording_matches_fit_on_the_twin():
    method = PIPISMC(identification_hz=2.0, identification_cycles=3, skip_s=0.5, seed=3)
    open_loop = TwinPlant(PlantConfig().replace(controller={"kind": "open"}))
    open_loop.reset(seed=3)
    drive = identification_voltage(1e-4, frequency_hz=2.0, cycles=3)
    record = open_loop.run(np.zeros_like(drive), feedforward_V=drive)
    from_record = method.fit(record).model_.weights_
    from_twin = (
        PIPISMC(identification_hz=2.0, identification_cycles=3, skip_s=0.5, seed=3).fit(TwinPlant()).model_.weights_
    )
    np.testing.assert_allclose(from_record, from_twin)


def test_fit_identifies_on_any_plant_in_open_loop_and_refuses_a_loop_that_cannot_open(open_rig):
    method = PIPISMC(identification_hz=2.0, identification_cycles=3, skip_s=0.5)
    weights = method.fit(open_rig()).model_.weights_
    assert 0.3 < weights.sum() < 0.5  # the rig's 0.4 µm/V gain, spread over the play operators
    with pytest.raises(UnsupportedPlantError, match="feedback is 'open', or one that can switch"):
        PIPISMC().fit(open_rig(feedback="pi"))
