"""Open-LSTM: estimator manners, the open-loop excitation, and that it helps PID."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from piezotrack.baselines import METHODS, NotFittedError, UnsupportedPlantError
from piezotrack.baselines.open_lstm import OpenLSTM
from piezotrack.errors import DataError
from piezotrack.learn.features import FeatureSpec
from piezotrack.learn.model_file import load_model, save_model
from piezotrack.learn.training import TrainConfig
from piezotrack.trajectory import Trajectory
from piezotrack.twin import TwinPlant

DT = 1e-4


def _tiny(**changes) -> OpenLSTM:
    settings = dict(
        hidden=12,
        count=8,
        duration_s=1.5,
        features=FeatureSpec("pos+vel", 4, 4, 10),
        train=TrainConfig(epochs=8, seq_len=100, burn_in=10, batch_size=16, seed=0, threads=1),
        slew_V_s=800.0,
        seed=3,
    )
    settings.update(changes)
    return OpenLSTM(**settings)


@pytest.fixture(scope="module")
def fitted() -> OpenLSTM:
    return _tiny().fit(TwinPlant(), progress=False)


@pytest.fixture
def slow_sine() -> Trajectory:
    t = np.arange(15000) * DT
    return Trajectory(DT, {"desired": 30 + 15 * np.sin(2 * np.pi * 1.0 * t - np.pi / 2)}, name="slow sine")


def test_constructor_only_stores_and_fit_returns_self():
    method = _tiny()
    assert method.hidden == 12 and method.count == 8 and method.seed == 3
    assert not [name for name in vars(method) if name.endswith("_")]
    assert METHODS["open_lstm"] is OpenLSTM and OpenLSTM.name == "open_lstm"


def test_fit_sets_learned_state(fitted):
    assert fitted.model_.meta["method"] == "open_lstm" and fitted.model_.meta["output"] == "voltage_V"
    assert fitted.model_.meta["voltage_V"] == [-20.0, 150.0]  # the clamp of the feed-forward
    lo, hi = fitted.model_.meta["trained_voltage_V"]
    assert -20.0 <= lo < 30.0 and 100.0 < hi <= 150.0
    h = fitted.history_
    # the tracked best is the minimum, and training beat the untrained network on held-out data
    assert h["best_val_loss"] == min(h["val_loss"]) < h["initial_val_loss"]


def test_track_before_fit_is_refused(twin, short_desired):
    with pytest.raises(NotFittedError, match="fit"):
        _tiny().track(twin, short_desired)


def test_fit_refuses_a_wrong_source():
    with pytest.raises(UnsupportedPlantError, match="switch to open loop.*got ndarray"):
        _tiny().fit(np.zeros(10))


def test_fit_excites_any_plant_in_open_loop_with_its_drive_as_the_voltage(open_rig):
    method = _tiny(count=2, duration_s=0.5).fit(open_rig(), progress=False)
    (record,) = method.excitation(open_rig())[:1]
    np.testing.assert_array_equal(record["voltage"], record["feedforward"])
    assert method.model_.meta["method"] == "open_lstm"


def test_excitation_is_open_loop_and_in_range():
    method = _tiny(count=2, duration_s=0.5)
    recordings = method.excitation(TwinPlant())
    assert len(recordings) == 2
    for rec in recordings:
        assert {"voltage", "actual"} <= set(rec.signals)
        assert rec["voltage"].min() >= -20.0 - 1e-9 and rec["voltage"].max() <= 150.0 + 1e-9
        assert np.ptp(rec["voltage"]) > 10.0


def test_tiny_open_lstm_lowers_the_pid_error(fitted, slow_sine):
    plant = TwinPlant()
    plant.reset(seed=4)
    yd = slow_sine["desired"]
    skip = 2000

    def erms(run):
        return float(np.sqrt(np.mean((run["true"][skip:] - yd[skip:]) ** 2)))

    pid = erms(plant.run(yd))
    run = fitted.track(plant, slow_sine)
    assert run["feedforward"][0] == 0.0  # relative to its first sample beside the closed loop
    assert erms(run) < 0.6 * pid


def test_open_loop_twin_gets_the_absolute_voltage(fitted, slow_sine):
    plant = TwinPlant(TwinPlant().config.replace(controller={"kind": "open"}))
    run = fitted.track(plant, slow_sine)
    np.testing.assert_allclose(run["feedforward"], fitted.feedforward(slow_sine["desired"]))
    assert run["feedforward"][0] > 10.0


def test_saved_model_round_trip(fitted, slow_sine, tmp_path):
    save_model(tmp_path / "open.ptk", fitted.model_)
    loaded = OpenLSTM.from_model(load_model(tmp_path / "open.ptk"))
    yd = slow_sine["desired"]
    np.testing.assert_allclose(loaded.feedforward(yd), fitted.feedforward(yd), atol=1e-9)
    closed = dataclasses.replace(fitted.model_, meta={"method": "closed-lstm"})
    with pytest.raises(DataError, match="Open-LSTM"):
        OpenLSTM.from_model(closed)
