"""What ``piezotrack excite`` reports as trainable is exactly what a model trained on it enforces.

Both come from :class:`piezotrack.motion.MotionRange` with
:func:`piezotrack.motion.derivatives`: the excite coverage file's range,
widened by :data:`~piezotrack.learn.model.ENVELOPE_TOLERANCE`, is the
boundary of what the trained model's envelope accepts, quantity by quantity.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from piezotrack.cli import main
from piezotrack.errors import EnvelopeError
from piezotrack.io import read_trajectories
from piezotrack.learn.closed_lstm import ClosedLSTM
from piezotrack.learn.features import FeatureSpec
from piezotrack.learn.model import ENVELOPE_TOLERANCE
from piezotrack.learn.training import TrainConfig
from piezotrack.motion import MotionRange
from piezotrack.trajectories.coverage import coverage

DT = 1e-4  # the twin's 10 kHz loop


@pytest.fixture(scope="module")
def excited(tmp_path_factory):
    """Four short excite recordings, the range the coverage file reports, and a tiny model."""
    out = tmp_path_factory.mktemp("excite") / "ex.npz"
    assert (
        main(["excite", "--out", str(out), "--count", "4", "--duration", "0.4", "--velocity", "800", "--seed", "3"])
        == 0
    )
    saved = json.loads(out.with_name(out.name + ".coverage.json").read_text())
    reported = MotionRange(
        (saved["position_min_um"], saved["position_max_um"]),
        saved["velocity_max_um_s"],
        saved["acceleration_max_um_s2"],
    )
    recordings = read_trajectories(out)
    est = ClosedLSTM(
        network="lstm",
        hidden=4,
        layers=1,
        dropout=0.0,
        features=FeatureSpec("pos+vel", 2, 2, 10),
        train=TrainConfig(epochs=1, seq_len=50, burn_in=5, batch_size=8, seed=0, threads=1),
        stroke_um=(-5.0, 65.0),
    ).fit(recordings, progress=False)
    return recordings, reported, est.model_


def test_the_model_stores_the_range_excite_reports(excited):
    recordings, reported, model = excited
    refs = [r["reference"] for r in recordings]
    assert model.envelope == coverage(refs, DT).motion == MotionRange.covering(refs, DT)
    # the coverage file holds the same numbers (JSON keeps every digit of a float)
    assert model.envelope.stroke_um == pytest.approx(reported.stroke_um, rel=1e-15)
    assert model.envelope.velocity_um_s == pytest.approx(reported.velocity_um_s, rel=1e-15)
    assert model.envelope.acceleration_um_s2 == pytest.approx(reported.acceleration_um_s2, rel=1e-15)


def _cruise(bound: MotionRange, speed: float) -> np.ndarray:
    """A move up the stroke that cruises at ``speed`` µm/s, speeding up and slowing
    down at half the acceleration bound (so speed is the only quantity near a bound)."""
    lo, hi = bound.stroke_um
    accel = 0.5 * bound.acceleration_um_s2
    n_acc = int(np.ceil(speed / accel / DT))
    room = 0.8 * (hi - lo) - speed * n_acc * DT  # what the two ramps leave for the cruise
    assert room > 0, "the test move must fit the stroke"
    n_cruise = int(0.5 * room / (speed * DT))
    ramp = np.linspace(0.0, speed, n_acc)
    v = np.concatenate([ramp, np.full(n_cruise, speed), ramp[::-1]])
    return lo + 0.1 * (hi - lo) + np.cumsum(v) * DT


def _ramp_to(top: float, start: float, n: int = 4000) -> np.ndarray:
    """A slow smooth rise from ``start`` to ``top`` µm (far inside the speed bounds)."""
    s = np.linspace(0.0, 1.0, n)
    return start + (top - start) * (3 * s**2 - 2 * s**3)


@pytest.mark.parametrize("quantity", ["position", "velocity"])
def test_just_inside_the_reported_range_is_accepted_and_just_outside_refused(excited, quantity):
    _, reported, model = excited
    bound = reported.widened(ENVELOPE_TOLERANCE)
    lo, hi = bound.stroke_um
    span = hi - lo
    if quantity == "velocity":
        inside = _cruise(bound, 0.99 * bound.velocity_um_s)
        outside = _cruise(bound, 1.01 * bound.velocity_um_s)
    else:
        mid = 0.5 * (lo + hi)
        inside, outside = _ramp_to(hi - 0.01 * span, mid), _ramp_to(hi + 0.01 * span, mid)
    model.check_desired(inside, dt=DT)
    assert np.isfinite(model.compensate(inside, dt=DT)).all()
    with pytest.raises(EnvelopeError) as caught:
        model.check_desired(outside, dt=DT)
    err = caught.value
    assert [f.quantity for f in err.findings] == [quantity]  # only the quantity pushed out
    assert err.quantity == quantity
    expected = bound.velocity_um_s if quantity == "velocity" else hi
    assert err.limit == pytest.approx(expected, rel=1e-12)
    assert err.value == pytest.approx(1.01 * expected if quantity == "velocity" else hi + 0.01 * span, rel=1e-3)
