"""Settings in time: model rate, windows in ms and the input filter follow the loop rate."""

from __future__ import annotations

import numpy as np
import pytest

from piezotrack.errors import ConfigError, DataError
from piezotrack.learn.closed_lstm import ClosedLSTM
from piezotrack.learn.features import FeatureSpec, Timing
from piezotrack.learn.training import check_same_unit, split_for_validation
from piezotrack.trajectory import Trajectory


@pytest.mark.parametrize(
    ("loop_hz", "decimation", "steps", "filter_hz"),
    [
        (10_000.0, 20, 4, 125.0),
        (20_000.0, 40, 4, 125.0),
        (5_000.0, 10, 4, 125.0),
        (2_000.0, 4, 4, 125.0),
        (750.0, 2, 3, 93.75),  # the nearest whole decimation: a 375 Hz model
        (400.0, 1, 3, 100.0),  # a slow loop runs the model at its own rate
    ],
)
def test_default_timing_follows_the_loop_rate(loop_hz, decimation, steps, filter_hz):
    spec, f = Timing().resolve(loop_hz)
    assert spec.decimation == decimation
    assert spec.past == spec.future == steps
    assert f == pytest.approx(filter_hz)
    assert f < 0.5 * loop_hz / decimation  # below the model rate's Nyquist frequency


def test_explicit_model_rate_must_divide_the_loop_rate():
    with pytest.raises(ConfigError, match=r"does not divide .* use 1250 or 1000 Hz"):
        Timing(model_rate_hz=1100.0).resolve(5000.0)
    with pytest.raises(ConfigError, match="above the loop rate"):
        Timing(model_rate_hz=2000.0).resolve(1000.0)
    assert Timing(model_rate_hz=2500.0).resolve(5000.0)[0].decimation == 2


def test_a_window_too_short_for_the_model_rate_names_a_value_that_works():
    with pytest.raises(ConfigError, match=r"past_ms = 2 ms holds 1 model step.*at least 4 ms"):
        Timing(past_ms=2.0).resolve(10_000.0)
    with pytest.raises(ConfigError, match=r"past_ms = 1 ms holds 1 model step.*at least 2 ms"):
        Timing(past_ms=1.0, model_rate_hz=1000.0).resolve(10_000.0)


@pytest.mark.parametrize("fraction", [0.5, 0.9, -0.1, float("nan")])
def test_filter_at_or_above_nyquist_is_refused(fraction):
    with pytest.raises(ConfigError, match="Nyquist"):
        Timing(filter_fraction=fraction).resolve(10_000.0)


def test_explicit_filter_in_hz_is_checked_against_the_model_rate():
    # the old default at 5 kHz: decimation 10 gives a 500 Hz model, whose Nyquist is 250 Hz
    est = ClosedLSTM(features=FeatureSpec(decimation=10), input_filter_hz=250.0)
    with pytest.raises(ConfigError, match="Nyquist frequency 250 Hz"):
        est.resolve_features(5000.0)
    spec, f = ClosedLSTM(features=FeatureSpec(decimation=10)).resolve_features(5000.0)
    assert f == pytest.approx(125.0)  # "auto": a quarter of the model rate


def test_timing_keeps_the_feature_set_and_target_of_features():
    est = ClosedLSTM(features=FeatureSpec("pos", target="reference"), timing=Timing(past_ms=8, future_ms=12))
    spec, _ = est.resolve_features(2000.0)
    assert (spec.features, spec.target, spec.past, spec.future, spec.decimation) == ("pos", "reference", 4, 6, 4)


def _pair(steps: int):
    x = np.zeros((steps, 3), np.float32)
    x[:, 0] = np.arange(steps)
    return x, np.arange(steps, dtype=np.float32)


def test_one_long_recording_is_split_by_time_blocks():
    train, val, split = split_for_validation([_pair(2000)], 0.2, 200, np.random.default_rng(0))
    assert split["by"] == "time block" and split["blocks"] == 10 and len(split["val_blocks"]) == 2
    assert len(train) == 8 and len(val) == 2
    for part in train + val:  # each block is contiguous
        assert np.all(np.diff(part[1]) == 1)
    seen = np.sort(np.concatenate([p[1] for p in train + val]))
    assert np.array_equal(seen, np.arange(2000))  # nothing lost, nothing twice
    held = set(np.concatenate([p[1] for p in val]).tolist())
    assert held.isdisjoint(np.concatenate([p[1] for p in train]).tolist())


def test_too_short_single_recording_says_how_much_is_needed():
    with pytest.raises(DataError, match="at least 600 model steps"):
        split_for_validation([_pair(500)], 0.2, 200, np.random.default_rng(0))


def test_several_recordings_are_split_by_trajectory():
    train, val, split = split_for_validation([_pair(300)] * 5, 0.2, 200, np.random.default_rng(0))
    assert split["by"] == "trajectory" and len(val) == 1 and len(train) == 4


def _recording(ref_scale: float, act_scale: float) -> Trajectory:
    t = np.arange(2000) * 1e-4
    y = 30 + 20 * np.sin(2 * np.pi * 5 * t)
    return Trajectory(1e-4, {"reference": y * ref_scale, "actual": y * act_scale}, name="run7")


@pytest.mark.parametrize(
    ("ref", "act", "text"),
    [
        (1.0, 1000.0, "ratio 1e\\+03"),  # measurement in nm labelled um
        (1.0, 1e-3, "ratio 0.001"),  # measurement in mm labelled um
        (1e-6, 1e-6, "does not move"),  # everything in m
    ],
)
def test_reference_and_measurement_in_different_units_are_refused(ref, act, text):
    with pytest.raises(DataError, match=f"recording run7: .*{text}"):
        check_same_unit(_recording(ref, act))


def test_same_unit_passes():
    check_same_unit(_recording(1.0, 1.02))
