"""The input filter in the real-time path: streaming == offline, C == streaming, old models refused."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from piezotrack.deploy.c_export import CCompensator, generate_c
from piezotrack.deploy.onnx_export import metadata
from piezotrack.deploy.streaming import StreamingCompensator, preview_samples
from piezotrack.errors import ConfigError
from piezotrack.learn.prefilter import design

TAPS = design(250.0, 1e4)  # the 1 kHz-model default corner at 10 kHz: H = 62


def filtered_model(make_model, kind="lstm", features="pos+vel", target="correction", **kw):
    return make_model(
        kind, features, target, decimation=10, future=4, past=4, interpolation="cubic", input_filter=TAPS, **kw
    )


def quantised(desired, n, step=0.2, seed=0):
    return np.round(desired(n, seed=seed) / step) * step


def test_the_preview_grows_by_the_filters_half_length(make_model):
    model = filtered_model(make_model)
    plain = dataclasses.replace(model.spec, input_filter=())
    assert preview_samples(model.spec) == preview_samples(plain) + (len(TAPS) - 1) // 2
    assert StreamingCompensator(model).latency_s == pytest.approx(preview_samples(model.spec) * 1e-4)


@pytest.mark.parametrize(
    ("kind", "features", "target"),
    [("lstm", "pos+vel", "correction"), ("gru", "pos+vel+acc", "reference"), ("narx", "pos", "correction")],
)
def test_streaming_equals_offline_with_the_filter(make_model, desired, kind, features, target):
    model = filtered_model(make_model, kind, features, target, seed=3)
    yd = quantised(desired, 3000, seed=1)
    offline = model.compensate(yd, allow_extrapolation=True)
    streamed = StreamingCompensator(model).run(yd)
    tol = 1e-5 if target == "correction" else 1e-5 + 8 * np.finfo(np.float32).eps * 60
    assert np.abs(streamed - offline).max() <= tol


def test_the_filter_smooths_a_quantised_desired(make_model, desired):
    model = filtered_model(make_model, seed=4)
    yd = quantised(desired, 3000, step=0.5, seed=2)
    plain = dataclasses.replace(model, spec=dataclasses.replace(model.spec, input_filter=()))
    rough = np.diff(plain.compensate(yd, allow_extrapolation=True), 2)
    smooth = np.diff(model.compensate(yd, allow_extrapolation=True), 2)
    assert np.sqrt(np.mean(smooth**2)) < 0.2 * np.sqrt(np.mean(rough**2))


@pytest.mark.cc
@pytest.mark.parametrize(("kind", "dtype"), [("lstm", "float64"), ("gru", "float32"), ("narx", "float64")])
def test_c_equals_streaming_with_the_filter(cc, make_model, desired, tmp_path, kind, dtype):
    model = filtered_model(make_model, kind, seed=5)
    yd = quantised(desired, 4001, seed=3)
    ref = StreamingCompensator(model, dtype=torch.float64 if dtype == "float64" else torch.float32).run(yd)
    got = CCompensator(model, dtype=dtype, workdir=tmp_path).run(yd)
    if dtype == "float64":
        assert np.abs(got - ref).max() / np.abs(ref).max() <= 1e-9
    else:
        assert np.abs(got - ref).max() / np.std(ref) <= 1e-4


@pytest.mark.cc
def test_c_refuses_faults_ahead_of_the_filter(cc, make_model, desired, tmp_path):
    model = filtered_model(make_model, "gru", seed=6)
    yd = desired(2000, seed=4)
    bad = yd.copy()
    bad[[100, 700, 701]] = [np.nan, np.inf, 1e30]
    comp = StreamingCompensator(model, dtype=torch.float64)
    comp.reset(bad[0])
    py = np.array([comp.step(v) for v in bad])
    c = CCompensator(model, dtype="float64", workdir=tmp_path).stream(bad[0], bad)
    assert comp.faults == c.faults == 3
    assert np.abs(c.output - py).max() <= 1e-9 * np.abs(py).max()


def old_butterworth_model(make_model):
    model = make_model("lstm", "pos+vel", "correction", seed=7)
    return dataclasses.replace(model, meta={"input_filter_hz": 250.0})


def test_an_old_butterworth_model_is_refused_for_streaming_and_c(make_model):
    model = old_butterworth_model(make_model)
    for build in (lambda: StreamingCompensator(model), lambda: generate_c(model)):
        with pytest.raises(ConfigError, match=r"zero-phase Butterworth input filter \(250 Hz.*retrain"):
            build()


def test_an_old_butterworth_model_filters_the_desired_offline(make_model, desired):
    model = old_butterworth_model(make_model)
    assert model.legacy_filter_hz == 250.0
    yd = quantised(desired, 3000, step=0.5, seed=5)
    plain = dataclasses.replace(model, meta={})
    out = model.compensate(yd, allow_extrapolation=True)
    assert np.std(np.diff(out, 2)) < 0.2 * np.std(np.diff(plain.compensate(yd, allow_extrapolation=True), 2))


def test_onnx_metadata_carries_the_taps(make_model):
    meta = metadata(filtered_model(make_model))
    assert list(meta["features"]["input_filter"]) == list(TAPS)
    assert meta["preview_samples"] == preview_samples(filtered_model(make_model).spec)
