"""Issue 9, cause 1: the envelope is checked on every loop sample, with loop-rate derivatives.

Each desired trajectory below passed the old check (every 10th sample, derivatives over
model steps) and came out tens of µm off; each must now be refused, and the message must
say which quantity, at which sample, and by how much.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from piezotrack.errors import DataError, EnvelopeError
from piezotrack.learn.features import FeatureSpec
from piezotrack.learn.model import ENVELOPE_TOLERANCE, Envelope, InverseModel
from piezotrack.learn.networks import build_network

DT = 1e-4  # 10 kHz loop
#: What the default excitation covers (position range, |v|, |a|), µm, µm/s, µm/s².
ENVELOPE = Envelope((-2.0, 62.0), 2400.0, 2.9e5)


@pytest.fixture(scope="module")
def model() -> InverseModel:
    torch.manual_seed(0)
    spec = FeatureSpec().validate()
    net = build_network("lstm", spec.n_inputs, hidden=8, layers=1, dropout=0.0, skip=True, seed=0).eval()
    return InverseModel(net, spec, DT, (-5.0, 65.0), 5000.0, ENVELOPE)


def _t(seconds: float) -> np.ndarray:
    return np.arange(int(round(seconds / DT))) * DT


def _bad_trajectories() -> dict[str, tuple[np.ndarray, str]]:
    t = _t(0.05)
    spike = np.full(t.size, 30.0)
    spike[255] = 50.0  # between model samples 250 and 260
    ramp = np.clip((t - 0.01) / 0.002, 0, 1) * 60.0  # 0 -> 60 µm in 2 ms
    jump = np.where(t < 0.02, 5.0, 60.0)
    return {
        "1 kHz sine, 20 um": (30.0 + 20.0 * np.sin(2 * np.pi * 1000.0 * t), "|velocity|"),
        "spike between model samples": (spike, "|velocity|"),
        "2 ms ramp 0 -> 60 um": (ramp, "|velocity|"),
        "jump 5 -> 60 um": (jump, "|velocity|"),
    }


@pytest.mark.parametrize("name", list(_bad_trajectories()))
def test_fast_or_sharp_desired_is_refused(model, name):
    yd, quantity = _bad_trajectories()[name]
    with pytest.raises(EnvelopeError) as info:
        model.compensate(yd, dt=DT)
    assert quantity in str(info.value)
    assert "at sample" in str(info.value)
    err = info.value
    assert err.problems, "the findings travel as an attribute"
    assert err.problems == tuple(str(f) for f in err.findings)
    assert quantity.strip("|") in [f.quantity for f in err.findings]
    assert err.value > err.limit  # the first finding's worst sample is above its bound


def test_spike_is_located_at_its_sample(model):
    yd, _ = _bad_trajectories()["spike between model samples"]
    findings = ENVELOPE.findings(yd, DT, tolerance=ENVELOPE_TOLERANCE)
    speed = [f for f in findings if f.quantity == "velocity"]
    assert len(speed) == 1 and speed[0].sample in (254, 255, 256)
    assert speed[0].value == pytest.approx(20.0 / DT)  # 20 um up and down: one sample's step
    assert speed[0].limit == pytest.approx(2400.0 * (1 + ENVELOPE_TOLERANCE))
    with pytest.raises(EnvelopeError) as info:
        model.compensate(yd, dt=DT)
    assert info.value.sample in (254, 255, 256) and info.value.quantity == "velocity"


def test_smooth_desired_inside_the_envelope_passes(model):
    t = _t(0.2)
    yd = 30.0 + 30.0 * np.sin(50.0 * t)  # the paper's fastest sine: 1500 um/s, 7.5e4 um/s^2
    assert ENVELOPE.findings(yd, DT, tolerance=ENVELOPE_TOLERANCE) == ()
    reference = model.compensate(yd, dt=DT)
    assert reference.shape == yd.shape and np.isfinite(reference).all()


@pytest.mark.parametrize("huge", [3e38, 1e300, 1e307, -1e307])
def test_huge_finite_sample_is_refused_even_when_extrapolating(model, huge):
    yd = np.full(int(0.05 / DT), 30.0)
    yd[123] = huge
    with pytest.raises(DataError, match="desired sample 123"):
        model.compensate(yd, dt=DT, allow_extrapolation=True)


def test_extrapolation_output_is_finite_inside_stroke_and_slew_limited(model):
    t = _t(0.05)
    yd = np.clip(30.0 + 100.0 * np.sin(2 * np.pi * 200.0 * t), -60.0, 120.0)  # far outside, within one span
    reference = model.compensate(yd, dt=DT, allow_extrapolation=True)
    lo, hi = model.stroke_um
    assert np.isfinite(reference).all()
    assert reference.min() >= lo and reference.max() <= hi
    assert np.max(np.abs(np.diff(reference))) <= model.rate_limit_um_s * DT * (1 + 1e-9)
