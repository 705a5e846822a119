"""Every model scored in µm against the simple inverses; the linear inverse; coverage-aware validation."""

import numpy as np
import pytest

from piezotrack.learn.closed_lstm import ClosedLSTM
from piezotrack.learn.features import FeatureSpec
from piezotrack.learn.model_file import load_model, save_model
from piezotrack.learn.networks import is_linear, network_label
from piezotrack.learn.simple_inverses import ValidationTable, fit_fir_inverse, fit_gain_offset, score_inverses
from piezotrack.learn.training import TrainConfig, recording_kind, split_for_validation
from piezotrack.learn.validation import score_model
from piezotrack.trajectory import Trajectory

TINY = TrainConfig(epochs=3, seq_len=100, burn_in=10, batch_size=16, seed=0, threads=1)


def _estimator(network="lstm", **kw):
    return ClosedLSTM(
        network=network, hidden=8, features=FeatureSpec("pos+vel", 4, 4, 10), train=TINY, stroke_um=(-5.0, 65.0), **kw
    )


def test_fir_inverse_recovers_a_known_filter_with_preview():
    rng = np.random.default_rng(1)
    u = np.cumsum(rng.normal(size=3000))
    y = 2.0 * np.r_[u[2:], u[-1], u[-1]] - 0.5 * np.r_[u[0], u[:-1]] + 3.0  # preview of 2, history of 1
    fir = fit_fir_inverse([u], [y], past=1, future=2)
    assert np.allclose(fir.coef, [-0.5, 0.0, 0.0, 2.0], atol=1e-9)
    assert fir.offset == pytest.approx(3.0, abs=1e-9)
    masked = fit_fir_inverse(
        [u], [np.where(np.arange(3000) < 100, 1e6, y)], past=1, future=2, masks=[np.arange(3000) >= 100]
    )
    assert np.allclose(masked.coef, fir.coef, atol=1e-9)  # the masked samples do not count


def test_gain_offset_and_table_round_trip():
    go = fit_gain_offset([np.linspace(0, 10, 50)], [3 * np.linspace(0, 10, 50) - 1])
    assert (go.gain, go.offset) == pytest.approx((3.0, -1.0))
    target = np.sin(np.linspace(0, 10, 500))
    table = score_inverses(
        {"model": [target + 0.01], "trivial": [target * 0.5], "FIR 4+4": [target + 0.1]},
        [target],
        unit="V",
        held_out="block 2",
    )
    assert table.learned.rms_error == pytest.approx(0.01)
    assert table.best_simple().name == "FIR 4+4"
    assert table.learned_beats_simple()
    assert "beats" in table.verdict() and "NOT" not in table.verdict()
    again = ValidationTable.from_dict(table.to_dict())
    assert again == table
    assert "% of rms" in table.format() and "V" in table.format()
    worse = score_inverses({"model": [target + 0.2], "trivial": [target + 0.1]}, [target], unit="um")
    assert not worse.learned_beats_simple() and "NOT" in worse.verdict()


def test_recording_kind_tells_steps_from_smooth_motion():
    t = np.arange(3000) / 100.0
    square = 10.0 * (np.sin(2 * np.pi * 0.5 * t) > 0)
    sweep = 10.0 * np.sin(2 * np.pi * (0.2 + 0.1 * t) * t)
    assert recording_kind(square) == "steps"
    assert recording_kind(sweep) == "smooth"


def test_validation_never_holds_out_the_only_recording_of_its_kind():
    rng = np.random.default_rng(0)
    pairs = [
        (rng.normal(size=(1000, 3)).astype(np.float32), rng.normal(size=1000).astype(np.float32)) for _ in range(4)
    ]
    kinds = ["steps", "steps", "steps", "smooth"]
    train, val, split = split_for_validation(pairs, 0.2, 100, np.random.default_rng(0), kinds)
    assert split["by"] == "time blocks of each recording"
    assert 3 in split["val_trajectories"] and 3 in split["train_trajectories"]  # the sweep: in both
    assert {seg[0] for seg in split["val_segments"]} == {0, 1, 2, 3}
    # one kind only: whole recordings are held out, as before
    _, _, split = split_for_validation(pairs, 0.2, 100, np.random.default_rng(0), ["smooth"] * 4)
    assert split["by"] == "trajectory"
    assert all(seg[1] == 0 and seg[2] == 1000 for seg in split["val_segments"])


def test_fit_scores_the_network_against_the_simple_inverses(twin_recordings, tmp_path):
    est = _estimator().fit(twin_recordings, progress=False)
    table = est.validation_
    names = [r.name for r in table.rows]
    assert names == ["lstm", "linear", "trivial"]
    assert table.unit == "um" and table.samples > 0
    assert all(np.isfinite(r.rms_error) and r.rms_error > 0 for r in table.rows)
    assert est.selected_ == "lstm"  # the library keeps the network it was asked for
    # the trivial inverse is what it says: its error is the rms of reference - actual on the held-out data
    held = [twin_recordings[i] for i in est.history_["val_trajectories"]]
    trivial = np.sqrt(np.mean(np.concatenate([r["reference"] - r["actual"] for r in held]) ** 2))
    assert table.row("trivial").rms_error == pytest.approx(trivial, rel=1e-9)
    save_model(tmp_path / "m.ptk", est.model_)
    stored = load_model(tmp_path / "m.ptk").meta["validation"]
    assert ValidationTable.from_dict(stored) == table


def test_prefer_simple_keeps_the_better_simple_inverse(twin_recordings):
    est = _estimator(prefer_simple=True).fit(twin_recordings, progress=False)
    table = est.validation_
    if table.learned_beats_simple():
        assert est.selected_ == "lstm" and not is_linear(est.model_.network)
    else:
        assert est.selected_ == table.best_simple().name
        assert is_linear(est.model_.network)
        assert est.model_.meta["selected"] == est.selected_
    # whichever it kept, that inverse's own score on the held-out data is the table's row for it
    again = score_model(est.model_, [twin_recordings[i] for i in est.history_["val_trajectories"]])
    assert again.learned.rms_error == pytest.approx(table.row(est.selected_).rms_error, rel=1e-6)


def test_linear_method_is_a_model_like_the_others(twin_recordings, tmp_path, slow_sine):
    est = _estimator(network="linear").fit(twin_recordings, progress=False)
    assert est.history_["fit"] == "least squares"
    assert network_label(est.model_.network) == "linear"
    assert est.validation_.rows[0].name == "linear"
    assert est.validation_.learned.rms_error < est.validation_.row("trivial").rms_error
    save_model(tmp_path / "lin.ptk", est.model_)
    loaded = load_model(tmp_path / "lin.ptk")
    assert is_linear(loaded.network)
    assert np.allclose(loaded.compensate(slow_sine, dt=1e-4), est.model_.compensate(slow_sine, dt=1e-4))
    # the trivial inverse as a network gives the desired trajectory back (through the input filter, whose
    # edge padding moves the first few ms)
    from piezotrack.learn.networks import trivial_network

    trivial = est.model_.__class__(
        **{**est.model_.__dict__, "network": trivial_network(est.model_.network, est.model_.spec)}
    )
    assert np.allclose(trivial.compensate(slow_sine, dt=1e-4)[500:-500], slow_sine[500:-500], atol=1e-3)


def test_score_model_refuses_nothing_silently_on_a_new_recording(tiny_model, twin_recordings):
    rec = twin_recordings[0]
    table = score_model(tiny_model.model_, [rec], name="tiny")
    assert [r.name.split()[0] for r in table.rows] == ["tiny", "trivial", "FIR"]
    assert table.samples == rec.n
    shifted = Trajectory(rec.dt, {"reference": rec["reference"], "actual": rec["actual"]}, name="x")
    assert score_model(tiny_model.model_, [shifted]).samples == rec.n


def test_the_linear_method_falls_back_to_the_trivial_inverse_without_a_crash(twin_recordings):
    # an ideal loop: the reference is the actual position, so reference = actual is exact and nothing beats it
    ideal = [Trajectory(r.dt, {"reference": r["actual"], "actual": r["actual"]}, name=r.name) for r in twin_recordings]
    est = _estimator(network="linear", prefer_simple=True).fit(ideal, progress=False)
    assert est.selected_ == "trivial"
    assert is_linear(est.model_.network) and est.model_.meta["selected"] == "trivial"
