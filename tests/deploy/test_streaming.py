"""The streaming compensator against InverseModel.compensate, sample by sample."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from piezotrack.deploy.streaming import StreamingCompensator, preview_samples
from piezotrack.errors import DataError
from piezotrack.learn.features import FeatureSpec

#: float32 resolution of a network output near 30 µm is 1.9e-6 µm; step-by-step and
#: whole-sequence evaluation of the same float32 network may differ by an ulp or two.
EPS32 = 2.0**-23


def tolerance(model) -> float:
    if model.spec.target == "correction":
        return 1e-6
    return 1e-6 + 4 * EPS32 * 60.0


@pytest.mark.parametrize(
    ("spec", "expected"),
    [
        (FeatureSpec(), 100),  # pos+vel, future 8, D 10
        (FeatureSpec("pos", future=8), 90),
        (FeatureSpec("pos+vel+acc", future=3, decimation=5), 25),
        (FeatureSpec("pos", future=0, decimation=1), 1),
    ],
)
def test_preview_is_d_times_future_plus_one_plus_margin(spec, expected):
    assert preview_samples(spec) == expected


@pytest.mark.parametrize("kind", ["lstm", "gru", "narx", "linear"])
@pytest.mark.parametrize(
    ("features", "target"),
    [("pos", "reference"), ("pos+vel", "correction"), ("pos+vel+acc", "reference"), ("pos+vel+acc", "correction")],
)
def test_equals_offline_compensate(make_model, desired, kind, features, target):
    model = make_model(kind, features, target, seed=3)
    yd = desired(4001)  # n - 1 a multiple of D: the end is exact too
    offline = model.compensate(yd, allow_extrapolation=True)
    streamed = StreamingCompensator(model).run(yd)
    err = np.abs(streamed - offline)
    assert err.max() <= tolerance(model), f"max |stream - offline| = {err.max():.3g} um"
    assert np.ptp(offline) > 0.05  # the comparison is not of two constants


def test_equals_offline_when_clamp_and_slew_limit_bind(make_model, desired):
    model = make_model("lstm", "pos+vel", "correction", stroke=(22.0, 38.0), rate_limit=800.0, out_std=5.0, seed=1)
    yd = desired(3001)
    offline = model.compensate(yd, allow_extrapolation=True, check_chatter=False)  # it sits at the limits
    streamed = StreamingCompensator(model).run(yd)
    assert np.abs(streamed - offline).max() <= tolerance(model)
    step = model.rate_limit_um_s * model.loop_dt
    assert np.isclose(np.abs(np.diff(offline)), step).sum() > 50  # the slew limit binds
    assert (offline == 22.0).any() or (offline == 38.0).any()  # the stroke binds


def test_other_lengths_agree_to_the_end(make_model, desired):
    model = make_model("gru", "pos+vel", "correction")
    for n in (2995, 3003):  # n - 1 not a multiple of D: offline pads like the stream
        yd = desired(n)
        offline = model.compensate(yd, allow_extrapolation=True)
        streamed = StreamingCompensator(model).run(yd)
        assert np.abs(streamed - offline).max() <= tolerance(model)


def test_holds_the_initial_position_while_the_preview_fills(make_model):
    model = make_model("lstm", stroke=(0.0, 60.0))
    comp = StreamingCompensator(model)
    comp.reset(75.0)  # beyond the stroke: held clamped
    out = [comp.step(75.0) for _ in range(comp.preview)]
    assert out == [60.0] * comp.preview
    assert comp.latency_s == pytest.approx(comp.preview * 1e-4)


def test_runs_the_network_once_every_d_cycles(make_model, monkeypatch):
    model = make_model("narx")
    comp = StreamingCompensator(model)
    calls = []
    original = comp.network.step
    monkeypatch.setattr(comp.network, "step", lambda x, s: calls.append(1) or original(x, s))
    comp.reset(30.0)
    for _ in range(1000):
        comp.step(30.0)
    spec = model.spec
    assert len(calls) == 1000 // spec.decimation - (spec.future + 1)


def test_non_finite_desired_is_replaced_by_the_previous_sample(make_model, desired):
    model = make_model("gru")
    yd = desired(600)
    bad = yd.copy()
    bad[300] = math.nan
    fixed = yd.copy()
    fixed[300] = fixed[299]
    comp = StreamingCompensator(model)
    got = comp.run(bad)
    assert comp.state.faults == 1
    assert np.array_equal(got, StreamingCompensator(model).run(fixed))


def test_float64_mode_runs_a_double_copy(make_model, desired):
    model = make_model("lstm")
    yd = desired(1001)
    comp = StreamingCompensator(model, dtype=torch.float64)
    assert comp.network.in_mean.dtype == torch.float64
    assert model.network.in_mean.dtype == torch.float32  # the model is untouched
    assert np.abs(comp.run(yd) - model.compensate(yd, allow_extrapolation=True)).max() < 1e-4


def test_step_before_reset_and_bad_initial_value_are_errors(make_model):
    comp = StreamingCompensator(make_model("narx"))
    with pytest.raises(DataError, match="reset"):
        comp.step(1.0)
    with pytest.raises(DataError, match="finite"):
        comp.reset(float("nan"))


def test_the_package_exports_what_it_lists():
    import piezotrack.deploy as deploy

    assert all(hasattr(deploy, name) for name in deploy.__all__)
    assert deploy.preview_samples(FeatureSpec()) == 100


def test_finish_feeds_the_offline_continuation_and_a_dead_stop_differs(make_model, desired):
    model = make_model("lstm", "pos+vel", "correction", seed=5)
    yd = desired(2001)
    assert abs(yd[-1] - yd[-2]) > 1e-3  # it ends moving
    comp = StreamingCompensator(model)
    comp.reset(yd[0])
    head = [comp.step(v) for v in yd]
    tail = comp.finish()
    assert tail.shape == (comp.preview,)
    offline = model.compensate(yd, allow_extrapolation=True)
    got = np.r_[head, tail][comp.preview :]
    assert np.abs(got - offline).max() <= tolerance(model)
    comp.reset(yd[0])  # the old way: keep feeding the last sample
    dead = np.array([comp.step(v) for v in np.r_[yd, np.full(comp.preview, yd[-1])]])[comp.preview :]
    assert np.array_equal(dead[: -comp.preview - 20], got[: -comp.preview - 20])  # same until the end nears
    assert np.abs(dead[-comp.preview :] - got[-comp.preview :]).max() > 1e-4


def test_end_tail_before_reset_is_an_error(make_model):
    with pytest.raises(DataError, match="reset"):
        StreamingCompensator(make_model("narx")).end_tail()
