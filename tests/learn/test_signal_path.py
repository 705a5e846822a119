"""One signal path (issue 23): the input filter in training and compensation, chatter, defaults 100 Hz-20 kHz."""

from __future__ import annotations

import dataclasses
import logging

import numpy as np
import pytest

from piezotrack.deploy.streaming import StreamingCompensator
from piezotrack.errors import ConfigError, DataError
from piezotrack.learn.closed_lstm import ClosedLSTM
from piezotrack.learn.features import FeatureSpec, Timing
from piezotrack.learn.model import ReferenceChatterError, find_chatter
from piezotrack.learn.model_file import describe, load_model, save_model, write_model_file
from piezotrack.learn.prefilter import apply_fir, design
from piezotrack.learn.training import TrainConfig, low_pass
from piezotrack.trajectories.excitation import excitation_references, record
from piezotrack.trajectory import Trajectory
from piezotrack.twin import TwinPlant
from piezotrack.twin.config import PlantConfig

QUANTUM_UM = 0.5  # coarse against the 0.05 um sensor noise and the 48 um span
TINY = TrainConfig(epochs=20, seq_len=100, burn_in=10, batch_size=16, seed=0, threads=1)


def d2_rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.diff(x, 2) ** 2)))


@pytest.fixture(scope="module")
def servo_log_100hz():
    """A twin-like 100 Hz servo log: slow 10 kHz twin runs decimated 100x, positions quantised."""
    plant = TwinPlant()
    plant.reset(seed=3)
    runs = record(plant, excitation_references(8, 12.0, 1e4, seed=7, velocity_um_s=60.0))
    return [
        Trajectory(
            1e-2,
            {"reference": r["reference"][::100], "actual": np.round(r["actual"][::100] / QUANTUM_UM) * QUANTUM_UM},
            name=r.name,
        )
        for r in runs
    ]


@pytest.fixture(scope="module")
def model_100hz(servo_log_100hz):
    return ClosedLSTM(hidden=16, train=TINY).fit(servo_log_100hz, progress=False)


def test_defaults_train_at_100_hz_without_a_flag(model_100hz):
    spec = model_100hz.features_
    assert (spec.decimation, spec.past, spec.future) == (1, 2, 2)
    assert model_100hz.input_filter_hz_ == pytest.approx(25.0)
    assert spec.input_filter == design(25.0, 100.0) and len(spec.input_filter) == 15


def test_a_quantised_desired_gives_a_smooth_reference_at_100_hz(model_100hz, servo_log_100hz):
    model = model_100hz.model_
    t = np.arange(1500) * 1e-2
    desired = np.round((30 + 12 * np.sin(2 * np.pi * 0.3 * t)) / QUANTUM_UM) * QUANTUM_UM
    smooth = d2_rms(30 + 12 * np.sin(2 * np.pi * 0.3 * t))
    reference = model.compensate(desired, allow_extrapolation=True)  # the staircase's steps leave the envelope
    # measured: 4.7x the smooth sine's own (the 25 Hz corner passes the quantisation noise below it)
    assert d2_rms(reference) <= 6 * smooth
    # without the filter (what compensate did before) the same model's reference is far rougher (measured 11x)
    unfiltered = dataclasses.replace(model, spec=dataclasses.replace(model.spec, input_filter=()), meta={})
    assert d2_rms(unfiltered.compensate(desired, allow_extrapolation=True)) > 2 * d2_rms(reference)
    # and the stream gives the same reference
    assert np.abs(StreamingCompensator(model).run(desired) - reference).max() <= 1e-4


def test_defaults_train_at_20_khz(twin_recordings):
    config = PlantConfig().replace(sampling={"rate_hz": 20_000.0, "substeps": 5})
    plant = TwinPlant(config)
    plant.reset(seed=1)
    recs = record(plant, excitation_references(3, 0.6, 2e4, seed=2, velocity_um_s=600.0))
    est = ClosedLSTM(hidden=8, train=dataclasses.replace(TINY, epochs=1)).fit(recs, progress=False)
    spec = est.features_
    assert (spec.decimation, spec.past, spec.future, est.input_filter_hz_) == (40, 4, 4, 125.0)
    assert len(spec.input_filter) == len(design(125.0, 2e4))


@pytest.mark.parametrize("loop_hz", [100.0, 1000.0, 2000.0, 5000.0, 10_000.0, 20_000.0])
def test_default_timing_needs_no_flag_at_any_loop_rate(loop_hz):
    spec, filter_hz = Timing().resolve(loop_hz)
    model_rate = loop_hz / spec.decimation
    assert min(spec.past, spec.future) >= 2
    assert 0 < filter_hz < model_rate / 2
    assert Timing().describe(loop_hz).startswith(f"at {loop_hz:g} Hz: model {model_rate:g} Hz, window ")


def test_the_twins_default_timing_is_unchanged():
    spec, filter_hz = Timing().resolve(10_000.0)
    assert spec == FeatureSpec("pos+vel", 4, 4, 20, "correction", "cubic") and filter_hz == 125.0
    assert Timing().describe(10_000.0) == "at 10000 Hz: model 500 Hz, window 8,8 ms = 4,4 steps, input filter 125 Hz"
    assert Timing().describe(100.0) == "at 100 Hz: model 100 Hz, window 20,20 ms = 2,2 steps, input filter 25 Hz"


def test_explicit_values_that_cannot_work_suggest_ones_that_do():
    with pytest.raises(ConfigError, match=r"8 ms holds 1 model step.*at least 20 ms") as caught:
        Timing(past_ms=8.0, future_ms=8.0).resolve(100.0)
    assert caught.value.suggest == {"window": "20,20"}  # the CLI shows: --window 20,20
    with pytest.raises(ConfigError) as caught:
        Timing(model_rate_hz=100.0, past_ms=8.0, future_ms=8.0).resolve(10_000.0)
    assert caught.value.suggest == {"window": "20,20", "model_rate": "250"}
    with pytest.raises(ConfigError) as caught:
        Timing(model_rate_hz=300.0).resolve(100.0)
    assert caught.value.suggest == {"model_rate": "100"}


def test_the_cli_names_the_flags(capsys, tmp_path):
    from piezotrack.cli import main

    log = [Trajectory(1e-2, {"reference": np.sin(np.arange(400) / 20), "actual": np.sin(np.arange(400) / 20)})]
    path = tmp_path / "log.csv"
    from piezotrack.io import write_trajectories

    write_trajectories(path, log)
    code = main(["train", "--data", str(path), "--out", str(tmp_path / "m.ptk"), "--window", "8,8", "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and "--window 20,20" in err


def test_the_training_filter_is_the_old_butterworth_within_a_fraction_of_a_percent(twin_recordings):
    y = twin_recordings[0]["actual"]
    fir = apply_fir(y, design(125.0, 1e4))
    iir = low_pass(y, 1e-4, 125.0)
    inner = slice(200, -200)  # the ends are padded differently (edge, odd extension)
    assert np.abs(fir - iir)[inner].max() < 2e-3 * np.std(np.diff(y)) * 100


def test_a_chattering_reference_is_an_error_naming_the_samples(tiny_model, slow_sine):
    model = tiny_model.model_
    step = model.rate_limit_um_s * model.loop_dt
    chatter = slow_sine.copy()
    chatter[5000:6000] = np.where(np.arange(1000) % 2 == 0, 65.0, 65.0 - step)  # the clamp, then a slew step
    with pytest.raises(ReferenceChatterError, match=r"the first at sample (4999|500[01])") as caught:
        model.check_reference(chatter)
    err = caught.value
    assert isinstance(err, DataError) and err.kind == "flips"
    assert err.first in (4999, 5000, 5001) and 990 <= err.count <= 1001
    assert err.share == pytest.approx(err.count / 12000)
    assert "smooth the desired trajectory" in str(err) and "units" in str(err) and "stroke" in str(err)


def test_normal_references_do_not_chatter(tiny_model, slow_sine, twin_recordings):
    model = tiny_model.model_
    model.check_reference(model.compensate(slow_sine))  # no error
    for rec in twin_recordings[:4]:
        assert find_chatter(rec["reference"], model.stroke_um, model.rate_limit_um_s * model.loop_dt) is None


def test_saturation_warns_but_is_not_chatter(tiny_model, caplog):
    model = tiny_model.model_
    pinned = np.r_[np.linspace(30, 65, 400), np.full(2000, 65.0)]
    with caplog.at_level(logging.WARNING):
        model.check_reference(pinned)
    assert "sits at the stroke clamp" in caplog.text


def old_file(model, path):
    """``model`` saved as a file made before the FIR input filter: no taps, a Butterworth corner in meta."""
    spec = dataclasses.replace(model.spec, input_filter=())
    old = dataclasses.replace(model, spec=spec, meta={**model.meta, "input_filter_hz": 250.0})
    desc = describe(old)
    desc["features"].pop("input_filter")
    write_model_file(path, desc, {k: v.detach().numpy() for k, v in old.network.state_dict().items()})


def test_old_model_files_load_filter_offline_and_refuse_streaming(tiny_model, slow_sine, tmp_path):
    old_file(tiny_model.model_, tmp_path / "old.ptk")
    model = load_model(tmp_path / "old.ptk")
    assert model.spec.input_filter == () and model.legacy_filter_hz == 250.0
    reference = model.compensate(slow_sine)
    assert np.isfinite(reference).all()
    with pytest.raises(ConfigError, match="zero-phase Butterworth.*retrain"):
        StreamingCompensator(model)


def test_new_files_keep_the_taps(tiny_model, tmp_path):
    save_model(tmp_path / "new.ptk", tiny_model.model_)
    loaded = load_model(tmp_path / "new.ptk")
    assert loaded.spec == tiny_model.model_.spec and loaded.legacy_filter_hz is None
    assert len(loaded.spec.input_filter) == len(design(250.0, 1e4))
