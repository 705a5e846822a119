"""Cubic and quintic interpolation in the streaming step and the generated C, against offline."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from piezotrack.deploy.c_export import CCompensator, generate_c
from piezotrack.deploy.streaming import StreamingCompensator, preview_samples

EPS32 = 2.0**-23


@pytest.mark.parametrize("interpolation", ["cubic", "quintic"])
@pytest.mark.parametrize(
    ("kind", "features", "target", "decimation"),
    [("lstm", "pos+vel", "correction", 10), ("gru", "pos", "reference", 5), ("narx", "pos+vel+acc", "correction", 2)],
)
def test_streaming_equals_offline(make_model, desired, interpolation, kind, features, target, decimation):
    model = make_model(
        kind, features, target, seed=3, decimation=decimation, future=4, past=4, interpolation=interpolation
    )
    yd = desired(2001)
    offline = model.compensate(yd, allow_extrapolation=True)
    streamed = StreamingCompensator(model).run(yd)
    tol = 1e-6 if target == "correction" else 1e-6 + 8 * EPS32 * 60.0
    assert np.abs(streamed - offline).max() <= tol
    assert np.ptp(offline) > 0.05
    # and the interpolation is really used: linear gives a different reference
    linear = make_model(kind, features, target, seed=3, decimation=decimation, future=4, past=4)
    assert np.abs(linear.compensate(yd, allow_extrapolation=True) - offline).max() > 1e-5


def test_the_preview_holds_the_look_ahead(make_model):
    model = make_model("lstm", interpolation="quintic")
    assert preview_samples(model.spec) == 120
    assert StreamingCompensator(model).preview == 120
    assert "#define PZCOMP_PREVIEW 120" in generate_c(model).header
    assert "#define PZCOMP_TAPS 6" in generate_c(model).header


@pytest.mark.cc
@pytest.mark.parametrize("interpolation", ["cubic", "quintic"])
@pytest.mark.parametrize(("kind", "decimation"), [("lstm", 10), ("gru", 2), ("lstm", 1), ("narx", 5)])
def test_c_float64_matches_streaming_within_1e_9_relative(
    cc, make_model, desired, tmp_path, interpolation, kind, decimation
):
    model = make_model(
        kind, "pos+vel", "correction", seed=7, decimation=decimation, future=4, interpolation=interpolation
    )
    yd = desired(4001, seed=1)
    ref = StreamingCompensator(model, dtype=torch.float64).run(yd)
    got = CCompensator(model, dtype="float64", workdir=tmp_path).run(yd)
    assert np.abs(got - ref).max() / np.abs(ref).max() <= 1e-9
    assert np.ptp(ref) > 1.0


@pytest.mark.cc
def test_c_float32_quintic_within_1e_4_of_the_output_std(cc, make_model, desired, tmp_path):
    model = make_model("lstm", "pos+vel+acc", "correction", seed=8, interpolation="quintic")
    yd = desired(6001, seed=2)
    ref = StreamingCompensator(model, dtype=torch.float32).run(yd)
    got = CCompensator(model, dtype="float32", workdir=tmp_path).run(yd)
    assert np.std(ref) > 1.0
    assert np.abs(got - ref).max() / np.std(ref) <= 1e-4


@pytest.mark.cc
def test_c_quintic_faults_clamp_and_slew_limit_match(cc, make_model, desired, tmp_path):
    model = make_model(
        "gru",
        "pos+vel",
        "correction",
        stroke=(22.0, 38.0),
        rate_limit=800.0,
        out_std=5.0,
        seed=1,
        interpolation="quintic",
    )
    yd = desired(6001, seed=4)
    yd[2000] = math.nan
    yd[4000] = -math.inf
    comp = StreamingCompensator(model, dtype=torch.float64)
    ref = comp.run(yd)
    assert comp.faults == 2
    got = CCompensator(model, dtype="float64", workdir=tmp_path).run(yd)
    assert np.isfinite(got).all()
    assert np.abs(got - ref).max() <= 1e-9 * np.abs(ref).max()
    assert ((ref >= 22.0) & (ref <= 38.0)).all()
    step = model.rate_limit_um_s * model.loop_dt
    assert (np.abs(np.diff(ref)) <= step * (1 + 1e-12)).all()
    assert np.isclose(np.abs(np.diff(ref)), step).sum() > 20
