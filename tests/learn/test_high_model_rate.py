"""Model rates up to the loop rate, end to end: train, compensate, stream, C, model file."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from piezotrack.deploy.c_export import CCompensator
from piezotrack.deploy.streaming import StreamingCompensator, preview_samples
from piezotrack.learn.closed_lstm import ClosedLSTM
from piezotrack.learn.features import FeatureSpec, Timing
from piezotrack.learn.model_file import load_model, save_model
from piezotrack.learn.training import TrainConfig


@pytest.mark.parametrize(
    ("rate", "interpolation", "decimation", "steps"),
    [
        (5000.0, "quintic", 2, 10),  # 2 ms windows: 10 model steps each
        (10000.0, "cubic", 1, 20),  # the loop rate itself
    ],
)
def test_train_compensate_stream_and_save_at_a_high_model_rate(
    twin_recordings, tmp_path, rate, interpolation, decimation, steps
):
    est = ClosedLSTM(
        network="lstm",
        hidden=8,
        features=FeatureSpec("pos+vel", interpolation=interpolation),
        timing=Timing(model_rate_hz=rate, past_ms=2.0, future_ms=2.0),
        train=TrainConfig(epochs=1, seq_len=100, burn_in=10, batch_size=16, seed=0, threads=1),
        stroke_um=(-5.0, 65.0),
    ).fit(twin_recordings[:3], progress=False)
    model = est.model_
    spec = model.spec
    assert (spec.decimation, spec.past, spec.future, spec.interpolation) == (decimation, steps, steps, interpolation)
    assert preview_samples(spec) == decimation * (steps + 1 + 1 + spec.lookahead_steps) + spec.filter_half
    yd = 30 + 5 * np.sin(2 * np.pi * 3.0 * np.arange(3001) * 1e-4)
    offline = model.compensate(yd, allow_extrapolation=True)
    streamed = StreamingCompensator(model).run(yd)
    # float32 step-by-step against whole-sequence evaluation, over up to 3000 network steps
    assert np.abs(streamed - offline).max() <= 2e-4
    assert np.ptp(offline - yd) > 0.01  # a real correction
    path = tmp_path / "fast.ptk"
    save_model(path, model)
    again = load_model(path)
    assert again.spec == spec
    np.testing.assert_allclose(again.compensate(yd, allow_extrapolation=True), offline, atol=1e-9)


@pytest.mark.cc
def test_c_at_the_loop_rate_matches_streaming(cc, twin_recordings, tmp_path):
    model = (
        ClosedLSTM(
            network="lstm",
            hidden=8,
            features=FeatureSpec("pos+vel", interpolation="quintic"),
            timing=Timing(model_rate_hz=5000.0, past_ms=2.0, future_ms=2.0),
            train=TrainConfig(epochs=1, seq_len=100, burn_in=10, batch_size=16, seed=0, threads=1),
            stroke_um=(-5.0, 65.0),
        )
        .fit(twin_recordings[:2], progress=False)
        .model_
    )
    yd = 30 + 5 * np.sin(2 * np.pi * 40.0 * np.arange(4001) * 1e-4)
    ref = StreamingCompensator(model, dtype=torch.float64).run(yd)
    got = CCompensator(model, dtype="float64", workdir=tmp_path).run(yd)
    assert np.abs(got - ref).max() <= 1e-9 * np.abs(ref).max()
