"""Issue 24, defect 1: every speed and acceleration guard bounds the sample-to-sample step.

Central differences read a signal that alternates every sample as standing
still. The references here are ramps and slow sines with such an alternating
component of varying amplitude; each guard is given a bound a fraction below
or above the reference's largest loop-rate step (``|Δx|/dt`` for speed,
``|Δ²x|/dt²`` for acceleration, computed here with ``np.diff``, independent of
the library), and must refuse the first and accept the second.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from piezotrack.deploy.rig import RigPlant
from piezotrack.errors import EnvelopeError, RangeError
from piezotrack.learn.features import FeatureSpec
from piezotrack.learn.model import ENVELOPE_TOLERANCE, Envelope, InverseModel
from piezotrack.learn.networks import build_network
from piezotrack.motion import MotionRange, derivatives, step_rates
from piezotrack.plant import PlantLimits
from piezotrack.twin import PlantConfig, TwinPlant

DT = 1e-4  # the reference twin's 10 kHz loop
WIDE = (-1000.0, 1000.0)  # a stroke no reference here leaves


@st.composite
def chattering(draw) -> np.ndarray:
    """30 µm + a ramp + a slow sine + a component alternating every sample, inside 5..55 µm."""
    n = draw(st.integers(50, 400))
    t = np.arange(n) * DT
    slope = draw(st.floats(-500.0, 500.0))  # um/s: at most 20 um over 0.04 s
    amp = draw(st.floats(0.0, 10.0))
    hz = draw(st.floats(1.0, 50.0))
    chatter = draw(st.floats(0.0, 5.0))
    x = 30.0 + slope * (t - t[-1] / 2) + amp * np.sin(2 * np.pi * hz * t)
    return x + chatter * (-1.0) ** np.arange(n)


def _max_step(x: np.ndarray) -> float:
    return float(np.max(np.abs(np.diff(x)))) / DT


def _max_second(x: np.ndarray) -> float:
    return float(np.max(np.abs(np.diff(x, 2)))) / DT**2


#: The bound as a fraction of the reference's largest step: below 1 must be refused, above 1 accepted.
factors = st.one_of(st.floats(0.3, 0.995), st.floats(1.005, 3.0))
quick = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


class EchoRig(RigPlant):
    """A rig whose stage follows exactly: what a real driver's play() would be."""

    def play(self, reference: np.ndarray) -> np.ndarray:
        return reference


@pytest.fixture(scope="module")
def model() -> InverseModel:
    spec = FeatureSpec().validate()
    net = build_network("lstm", spec.n_inputs, hidden=4, layers=1, dropout=0.0, skip=True, seed=0).eval()
    return InverseModel(net, spec, DT, WIDE, 1e9, Envelope(WIDE, 1e6, 1e12))


def test_central_differences_alone_miss_nyquist_chatter():
    x = 30.0 + 5.0 * (-1.0) ** np.arange(200)  # 1e5 um/s sample to sample
    v, _ = derivatives(x, DT)
    assert np.abs(v[1:-1]).max() == 0.0  # what the old guards saw
    speed, acc = step_rates(x, DT)
    assert speed.min() == pytest.approx(1e5) and acc.max() == pytest.approx(2e9)
    with pytest.raises(RangeError, match=r"\|velocity\| reaches 1e\+05 µm/s"):
        MotionRange(WIDE, 1941.0, math.inf).require(x, DT)


@quick
@given(x=chattering())
def test_a_range_measured_on_a_signal_holds_it(x):
    """The envelope is computed with the measure the check uses: training data are never outside their own."""
    assert MotionRange.of(x, DT).findings(x, DT) == ()
    speed, acc = step_rates(x, DT)
    assert speed.max() == pytest.approx(_max_step(x), rel=1e-12)
    assert acc.max() == pytest.approx(_max_second(x), rel=1e-12)


@quick
@given(x=chattering(), factor=factors)
def test_motion_range_bounds_the_step_and_the_second_difference(x, factor):
    step, second = _max_step(x), _max_second(x)
    assume(step > 1.0 and second > 1.0)
    speed = MotionRange(WIDE, factor * step, math.inf).findings(x, DT)
    assert bool(speed) == (factor < 1)
    acc = MotionRange(WIDE, math.inf, factor * second).findings(x, DT)
    assert bool(acc) == (factor < 1)


@quick
@given(x=chattering(), factor=factors)
def test_the_twin_refuses_a_reference_whose_steps_pass_its_declared_speed(x, factor):
    step = _max_step(x)
    assume(10.0 < factor * step < 1e7)  # inside limits.velocity_um_s's accepted range
    plant = TwinPlant(PlantConfig().replace(limits={"velocity_um_s": factor * step}))
    if factor < 1:
        with pytest.raises(RangeError, match=r"limits\.velocity_um_s"):
            plant.run(x)
    else:
        run = plant.run(x)
        assert np.isfinite(run["true"]).all()


@quick
@given(x=chattering(), factor=factors)
def test_the_rig_refuses_a_reference_whose_steps_pass_its_declared_speed(x, factor):
    step = _max_step(x)
    assume(step > 1.0)
    rig = EchoRig(DT, PlantLimits(stroke_um=(0.0, 60.0), velocity_um_s=factor * step))
    if factor < 1:
        with pytest.raises(RangeError, match=r"limits\.velocity_um_s"):
            rig.run(x)
        assert rig.runs == 0  # nothing was played
    else:
        np.testing.assert_array_equal(rig.run(x)["actual"], x)


@quick
@given(x=chattering(), factor=factors)
def test_the_model_envelope_refuses_steps_beyond_its_training_speed(model, x, factor):
    step, second = _max_step(x), _max_second(x)
    assume(step > 1.0 and second > 1.0)
    widened = 1 + ENVELOPE_TOLERANCE
    for envelope in (Envelope(WIDE, factor * step / widened, 1e15), Envelope(WIDE, 1e9, factor * second / widened)):
        guarded = InverseModel(model.network, model.spec, DT, WIDE, 1e9, envelope)
        if factor < 1:
            with pytest.raises(EnvelopeError, match="training envelope"):
                guarded.check_desired(x, dt=DT)
        else:
            np.testing.assert_array_equal(guarded.check_desired(x, dt=DT), x)


def test_the_issue_cases_are_refused(model):
    """The three reports: compensate, simulate and a rig, each with per-sample chatter."""
    n = 2000
    desired = 30.0 + 5.0 * (-1.0) ** np.arange(n)  # 1e5 um/s against a 1941 um/s envelope
    trained = InverseModel(model.network, model.spec, DT, (-2.0, 62.0), 5000.0, Envelope((-2.0, 62.0), 1941.0, 3e5))
    with pytest.raises(EnvelopeError, match=r"\|velocity\|"):
        trained.check_desired(desired, dt=DT)
    swings = 30.0 + 20.0 * (-1.0) ** np.arange(n)  # 40 um per sample against 5000 um/s
    with pytest.raises(RangeError, match=r"4e\+05 µm/s"):
        TwinPlant().run(swings)
    with pytest.raises(RangeError):
        EchoRig(DT, PlantLimits(velocity_um_s=5000.0)).run(desired)
