"""The tracking-bandwidth module on a tiny training: every method and test gets a row, a PNG,
and the in-process fast-tracking flow makes what ``excite`` and ``train`` make."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from piezotrack.baselines.open_lstm import OpenLSTM
from piezotrack.baselines.pismc import PIPISMC
from piezotrack.cli import main
from piezotrack.errors import ConfigError
from piezotrack.experiments import tracking_bandwidth as tb
from piezotrack.experiments.figures import save_figure
from piezotrack.io import read_trajectories
from piezotrack.learn.model_file import load_model
from piezotrack.learn.training import TrainConfig
from piezotrack.twin import TwinPlant

SEED = 3


@pytest.fixture(scope="module")
def fast():
    return tb.fast_plant_config()


@pytest.fixture(scope="module")
def response(fast):
    return tb.measure_loop(fast, SEED)


@pytest.fixture(scope="module")
def tiny_closed(fast, response):
    refs = tb.fast_references(fast, 3, 0.5, seed=SEED, response=response)
    est = tb.fast_estimator(tb.data_stroke(refs), epochs=1, seed=SEED, threads=1, hidden=4)
    est.train = dataclasses.replace(est.train, seq_len=40)
    return est.fit(tb.fast_recordings(fast, refs, seed=SEED), progress=False)


def test_the_plant_is_the_reference_fast_preset(fast):
    assert fast.limits.velocity_um_s == 50_000.0 and fast.limits.acceleration_um_s2 == 1e8


def test_every_method_and_test_gets_a_row_and_a_figure(fast, response, tiny_closed, tmp_path):
    plant = TwinPlant(fast)
    pismc = PIPISMC(identification_cycles=2, seed=SEED).fit(plant)
    open_lstm = OpenLSTM(
        hidden=4,
        train=TrainConfig(epochs=1, seq_len=40, batch_size=8, seed=SEED, threads=1),
        count=3,
        duration_s=0.5,
        seed=SEED,
    ).fit(TwinPlant(fast), progress=False)
    methods = {"PID": None, "PI-PISMC": pismc, "Open-LSTM": open_lstm, "Closed-LSTM": tiny_closed}
    result = tb.run_tests(fast, methods, closed=tiny_closed, seed=SEED, bandwidth_hz=response.bandwidth_hz)
    tests = tb.bandwidth_tests(1.0 / plant.dt)
    assert [(r.test, r.frequency_hz) for r in result.rows] == [(t.name, t.frequency_hz) for t in tests]
    assert {r.frequency_hz for r in result.rows if r.test.startswith("sine")} == {8, 20, 50, 75, 100, 150}
    assert {r.test for r in result.rows} == {
        "sine 10 µm",
        "sine 5 µm",
        "sine 2 µm",
        "paper sine 30 µm",
        "band-limited 5 µm",
    }
    for r in result.rows:
        assert set(r.erms_percent) == set(tb.COMPARED) == set(r.erms_um)
        assert all(np.isfinite(v) and v > 0 for v in r.erms_percent.values()), r
        assert r.per_bandwidth == pytest.approx(r.frequency_hz / response.bandwidth_hz)
    # the PI loop alone lags far behind at three times its bandwidth
    top = next(r for r in result.rows if r.test == "sine 5 µm" and r.frequency_hz == 150)
    assert top.erms_percent["PID"] > 50
    assert any(r.outside_envelope for r in result.rows)  # the paper's 30 um sines leave a 2-10 um envelope
    text, md = tb.table_text(result), tb.table_markdown(result)
    assert "*" in text and md.count("\n") == len(result.rows) + 1
    path = save_figure(tb.figure(result), tmp_path / "bw.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert result.as_dict()["rows"][0]["erms_percent"]["PID"] == result.rows[0].erms_percent["PID"]


def test_run_tests_needs_a_closed_lstm(fast, tiny_closed):
    with pytest.raises(ConfigError, match="Closed-LSTM"):
        tb.run_tests(fast, {"PID": None}, closed=tiny_closed, seed=0, bandwidth_hz=40.0)


def test_erms_percent_refuses_a_still_desired_trajectory():
    assert tb.erms_percent(np.array([0.0, 1, 0, -1]), np.zeros(4), 0) == pytest.approx(100.0)
    with pytest.raises(ConfigError, match="does not move"):
        tb.erms_percent(np.ones(10), np.zeros(10), 2)


def test_references_need_the_fast_limits():
    from piezotrack.twin import presets

    with pytest.raises(ConfigError, match="velocity_um_s|acceleration_um_s2"):
        tb.fast_references(presets.load("reference"), 2, 0.3, seed=0)


def test_in_process_flow_matches_excite_and_train(fast, tmp_path):
    """The same references, recordings and (one epoch, same seed) model as the command line."""
    data, model = tmp_path / "fast.npz", tmp_path / "fast.ptk"
    assert (
        main(
            [
                "excite",
                "--out",
                str(data),
                "--count",
                "2",
                "--duration",
                "0.3",
                "--bandwidth-hz",
                f"{tb.FAST_BANDWIDTH_HZ:g}",
                "--amplitude-um",
                "2:10",
                "--plant",
                "reference_fast",
                "--seed",
                str(SEED),
            ]
        )
        == 0
    )
    assert (
        main(
            [
                "train",
                "--data",
                str(data),
                "--out",
                str(model),
                "--model-rate",
                "2000",
                "--window",
                "6,6",
                "--interpolation",
                "cubic",
                "--epochs",
                "1",
                "--seed",
                str(SEED),
                "--threads",
                "1",
                "--no-progress",
                "--keep-learned",
            ]
        )
        == 0
    )  # one epoch does not beat reference = actual
    cli_runs = read_trajectories(data, required=("reference", "actual"))
    refs = tb.fast_references(fast, 2, 0.3, seed=SEED)
    runs = tb.fast_recordings(fast, refs, seed=SEED)
    for a, b in zip(cli_runs, runs, strict=True):
        np.testing.assert_allclose(b["reference"], a["reference"], rtol=0, atol=1e-9)
        np.testing.assert_allclose(b["actual"], a["actual"], rtol=0, atol=1e-9)
    cli_model = load_model(model)
    est = tb.fast_estimator(tb.data_stroke(refs), epochs=1, seed=SEED, threads=1).fit(runs, progress=False)
    assert est.model_.spec == cli_model.spec and est.model_.model_dt == cli_model.model_dt
    assert est.model_.stroke_um == pytest.approx(cli_model.stroke_um)
    for (name, w), w_cli in zip(
        est.model_.network.state_dict().items(), cli_model.network.state_dict().values(), strict=True
    ):
        torch.testing.assert_close(w, w_cli, rtol=1e-5, atol=1e-6, msg=name)
