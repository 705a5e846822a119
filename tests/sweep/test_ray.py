"""Sweeps and tuning on a local Ray instance with 2 CPUs (one instance for the whole module).

Skipped when Ray is not installed, except with PIEZOTRACK_REQUIRE_EXTRAS=1
(CI), where a missing extra fails.
"""

from __future__ import annotations

import json
import os
import sys

import numpy as np
import pytest

if os.environ.get("PIEZOTRACK_REQUIRE_EXTRAS") == "1":
    import optuna  # noqa: F401  (the extra must be there: an ImportError fails the module)
    import ray
else:
    ray = pytest.importorskip("ray")
    pytest.importorskip("optuna")

from piezotrack.sweep import engine, store  # noqa: E402
from piezotrack.sweep.spec import parse_spec  # noqa: E402
from piezotrack.sweep.trial import COLUMNS  # noqa: E402

TINY_LSTM = {"hidden": 4, "layers": 1, "train.seq_len": 50}


@pytest.fixture(scope="module")
def local_ray():
    started = not ray.is_initialized()
    if started:
        ray.init(
            num_cpus=2, include_dashboard=False, log_to_driver=False, runtime_env={"env_vars": dict(engine.WORKER_ENV)}
        )
    yield ray
    if started:
        ray.shutdown()


def sweep_spec(**over):
    data = {
        "plants": ["reference"],
        "seeds": [0, 1],
        "excitation": {"count": 6, "duration_s": 1.0, "velocity_um_s": 1500.0},
        # train.epochs = 0 is refused by fit, in the worker: those trials fail, the others finish
        "methods": [
            {"name": "closed_lstm", "label": "Closed-LSTM", "params": TINY_LSTM, "grid": {"train.epochs": [0, 1]}},
            {"name": "pid", "label": "PID"},
        ],
        "trajectories": {
            "sines": [50.0],
            "periods": 2,
            "families": [
                {
                    "family": "triangle",
                    "name": "triangle 5 Hz",
                    "duration_s": 0.4,
                    "skip_s": 0.2,
                    "settings": {"period_s": 0.2},
                }
            ],
        },
    }
    data.update(over)
    return parse_spec(data, source="test.toml")


@pytest.fixture(scope="module")
def swept(local_ray, tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep")
    spec = sweep_spec()
    return spec, out, engine.run_sweep(spec, out, retries=0)


def _rows(path):
    import csv

    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_tiny_sweep_writes_the_table(swept):
    spec, out, result = swept
    trials = spec.trials()
    assert len(trials) == 6 and sorted(result.ran) == sorted(t.key for t in trials) and not result.cached
    rows = _rows(out / "results.csv")
    assert list(rows[0]) == list(COLUMNS)
    assert len(rows) == 6 * 2  # trial x trajectory
    ok = [r for r in rows if r["status"] == "ok"]
    lstm = [r for r in ok if r["method"] == "closed_lstm"]
    pid = [r for r in ok if r["method"] == "pid"]
    assert len(lstm) == 4 and len(pid) == 4
    for r in pid:
        assert float(r["erms_um"]) == pytest.approx(float(r["pid_erms_um"]))  # PID is its own baseline
    for r in lstm:  # even a 1-epoch 4-unit model beats plain PI on the fast sine
        if r["trajectory"] == "sine 50 rad/s":
            assert float(r["erms_um"]) < float(r["pid_erms_um"])
        assert float(r["true_erms_um"]) > 0 and float(r["noise_rms_um"]) == 0.05
    assert (out / "summary.md").read_text().count("| reference |") == 3 * 2
    assert all(p.read_bytes()[:4] == b"\x89PNG" for p in result.figures) and result.figures


def test_a_trial_that_raises_is_recorded_failed_and_the_others_finish(swept):
    spec, out, result = swept
    failed = [t for t in spec.trials() if t.params["params"].get("train.epochs") == 0]
    assert sorted(result.failed) == sorted(t.key for t in failed) and len(failed) == 2
    for t in failed:
        stored = json.loads(store.trial_path(out, t.key).read_text())
        assert stored["status"] == "failed" and "TrainConfig.epochs" in stored["error"]
    rows = [r for r in _rows(out / "results.csv") if r["status"] == "failed"]
    assert len(rows) == 4 and all("TrainConfig.epochs" in r["error"] and r["erms_um"] == "" for r in rows)


def test_resume_runs_only_the_missing_trials(swept):
    spec, out, first = swept
    trials = {(t.params["method"], t.params["seed"], t.params["params"].get("train.epochs")): t for t in spec.trials()}
    deleted = trials["pid", 0, None]
    corrupt = trials["closed_lstm", 1, 1]
    store.trial_path(out, deleted.key).unlink()
    path = store.trial_path(out, corrupt.key)
    path.write_text(path.read_text()[:100])  # a half-written file (as if not written atomically)
    (path.parent / f".{path.name}.abcdefgh.tmp").write_text("{")  # a killed atomic write's leftover
    before = {
        t.key: store.trial_path(out, t.key).stat().st_mtime_ns
        for t in spec.trials()
        if store.trial_path(out, t.key).exists()
    }
    again = engine.run_sweep(spec, out, retries=0)
    expected = {deleted.key, corrupt.key, *first.failed}  # failed trials run again too
    assert sorted(again.ran) == sorted(expected)
    assert sorted(again.cached) == sorted(set(t.key for t in spec.trials()) - expected)
    for key in again.cached:  # cached results were not rewritten
        assert store.trial_path(out, key).stat().st_mtime_ns == before[key]
    assert len(_rows(out / "results.csv")) == 12
    third = engine.run_sweep(spec, out, retries=0)
    assert sorted(third.ran) == sorted(first.failed)


class Interrupted(Exception):
    pass


def test_an_interrupted_driver_keeps_what_finished_and_resume_runs_the_rest(local_ray, tmp_path):
    spec = sweep_spec(
        seeds=[0, 1, 2],
        methods=[{"name": "closed_lstm", "params": {**TINY_LSTM, "train.epochs": 1}}],
        trajectories={"sines": [50.0], "periods": 2},
    )

    def stop(result):
        raise Interrupted  # the driver dies after storing its first result

    with pytest.raises(Interrupted):
        engine.run_sweep(spec, tmp_path, on_result=stop)
    stored = sorted(p.stem for p in (tmp_path / "trials").glob("*.json"))
    assert len(stored) == 1
    again = engine.run_sweep(spec, tmp_path)
    assert sorted(again.ran) == sorted(t.key for t in spec.trials() if t.key not in stored)
    assert again.cached == tuple(stored) and not again.failed


def _crashing_task(params, key):
    if params["seed"] == 1:
        os._exit(3)  # the worker process dies mid-trial
    from piezotrack.sweep.trial import run_trial

    return run_trial(params, key)


def test_a_worker_that_dies_loses_only_its_trial(local_ray, tmp_path, monkeypatch):
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    monkeypatch.setattr(engine, "_task", _crashing_task)
    spec = sweep_spec(methods=[{"name": "pid"}], trajectories={"sines": [50.0], "periods": 2})
    result = engine.run_sweep(spec, tmp_path, retries=0)
    by_seed = {t.params["seed"]: t.key for t in spec.trials()}
    assert result.failed == (by_seed[1],)
    assert json.loads(store.trial_path(tmp_path, by_seed[0]).read_text())["status"] == "ok"
    dead = json.loads(store.trial_path(tmp_path, by_seed[1]).read_text())
    assert dead["status"] == "failed" and dead["error"]
    monkeypatch.undo()
    again = engine.run_sweep(spec, tmp_path, retries=0)
    assert again.ran == (by_seed[1],) and not again.failed


@pytest.fixture(scope="module")
def recordings():
    from piezotrack.trajectories.excitation import record_excitation
    from piezotrack.twin import TwinPlant

    plant = TwinPlant()
    plant.reset(seed=5)
    return record_excitation(plant, 5, 1.0, seed=5, velocity_um_s=1500.0)


def test_tiny_tune_keeps_a_model_at_least_as_good_as_the_defaults(local_ray, recordings, tmp_path):
    from piezotrack.learn.closed_lstm import ClosedLSTM
    from piezotrack.learn.feature_evaluation import modelling_on
    from piezotrack.learn.model_file import load_model
    from piezotrack.sweep.tune import TuneSpace, tune

    space = TuneSpace(
        past_ms=(4.0, 8.0),
        future_ms=(4.0, 8.0),
        model_rate_hz=(500.0, 3000.0),
        hidden=(4, 8),
        layers=(1,),
        epochs=(1, 2),
        lr_range=(1e-3, 1e-2),
    )
    defaults = {"hidden": 4, "layers": 1, "epochs": 1, "past_ms": 8.0, "future_ms": 8.0}
    out = tmp_path / "tuned.ptk"
    result = tune(recordings[:-1], recordings[-1:], out, trials=3, space=space, defaults=defaults, seed=1)
    assert len(result.rows) == 3
    first = result.rows[0]
    assert first["trial"] == 0 and {k: first[k] for k in defaults} == defaults and first["lr"] == 3e-3
    assert all(r["model_rate_hz"] == 500.0 for r in result.rows)  # 3 kHz does not divide 10 kHz: left out
    assert result.best_erms_um <= result.default_erms_um
    assert result.best_erms_um == min(r["val_erms_um"] for r in result.rows if r["state"] == "ok")
    est = ClosedLSTM.from_model(load_model(out))  # a normal model file
    errors, _ = modelling_on(est, recordings[-1:])
    assert errors.epsrms_um == pytest.approx(result.best_erms_um, rel=1e-6)
    table = _rows(result.table)
    assert len(table) == 3 and sum(r["best"] == "True" for r in table) == 1
    assert np.isfinite(float(table[0]["val_erms_um"]))
    assert result.default_model == tmp_path / "tuned.defaults.ptk"  # trial 0's model, to test against
    default_errors, _ = modelling_on(ClosedLSTM.from_model(load_model(result.default_model)), recordings[-1:])
    assert default_errors.epsrms_um == pytest.approx(result.default_erms_um, rel=1e-6)


def test_tune_on_a_plant_scores_by_tracking_the_validation_reference(local_ray, recordings, tmp_path):
    from piezotrack.learn.closed_lstm import ClosedLSTM
    from piezotrack.learn.model_file import load_model
    from piezotrack.sweep.tune import TuneSpace, tracking_score, tune
    from piezotrack.twin import presets

    space = TuneSpace(
        past_ms=(4.0, 8.0),
        future_ms=(4.0, 8.0),
        model_rate_hz=(500.0,),
        hidden=(4, 8),
        layers=(1,),
        epochs=(1, 2),
        lr_range=(1e-3, 1e-2),
    )
    defaults = {"hidden": 4, "layers": 1, "epochs": 1, "past_ms": 8.0, "future_ms": 8.0}
    config = presets.load("reference")
    result = tune(
        recordings[:-1],
        recordings[-1:],
        tmp_path / "tuned.ptk",
        trials=3,
        space=space,
        defaults=defaults,
        seed=1,
        plant=config,
    )
    assert result.scored_by == "tracking"
    ok = [r for r in result.rows if r["state"] == "ok"]
    assert ok and all(np.isfinite(r["track_erms_um"]) and r["score_um"] == r["track_erms_um"] for r in ok)
    assert result.best_erms_um == min(r["track_erms_um"] for r in ok) <= result.default_erms_um
    # the kept file is the model that scored it: tracking it again gives the same figure
    tuned = ClosedLSTM.from_model(load_model(result.model))
    assert tracking_score(tuned, config, recordings[-1:]) == pytest.approx(result.best_erms_um, rel=1e-9)
    default = ClosedLSTM.from_model(load_model(result.default_model))
    assert tracking_score(default, config, recordings[-1:]) == pytest.approx(result.default_erms_um, rel=1e-9)
    # a measured tracking error: it keeps the sensor's noise
    assert result.best_erms_um > config.sensor.noise_rms_um
    assert "track_erms_um" in _rows(result.table)[0]


def test_tune_refuses_a_plant_at_another_sample_rate(local_ray, recordings, tmp_path):
    from piezotrack.errors import DataError
    from piezotrack.sweep.tune import tune
    from piezotrack.twin import presets

    slow = presets.load("slow_creep")  # a 2 kHz loop; the recordings are 10 kHz
    with pytest.raises(DataError, match="10000 Hz and the plant's loop runs at 2000 Hz"):
        tune(recordings[:-1], recordings[-1:], tmp_path / "t.ptk", trials=1, plant=slow)
    assert not (tmp_path / "t.ptk").exists()


def test_tune_command_writes_the_model_and_the_table(local_ray, recordings, tmp_path, monkeypatch, capsys):
    from piezotrack.cli import main
    from piezotrack.io import write_trajectories
    from piezotrack.learn.model_file import load_model
    from piezotrack.sweep import tune as tune_module

    monkeypatch.setattr(
        tune_module,
        "SPACE",
        tune_module.TuneSpace(
            past_ms=(4.0,), future_ms=(4.0,), model_rate_hz=(1000.0,), hidden=(4, 6), layers=(1,), epochs=(1,)
        ),
    )
    monkeypatch.setattr(
        tune_module,
        "DEFAULTS",
        {
            **tune_module.DEFAULTS,
            "past_ms": 4.0,
            "future_ms": 4.0,
            "model_rate_hz": 1000.0,
            "hidden": 4,
            "layers": 1,
            "epochs": 1,
        },
    )
    data = tmp_path / "rec.csv"
    write_trajectories(data, recordings)
    out = tmp_path / "tuned.ptk"
    assert main(["tune", "--data", str(data), "--trials", "2", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "2 trials (2 ok)" in printed and "trial 0" in printed
    assert load_model(out).network is not None
    assert len(_rows(tmp_path / "tuned.ptk.trials.csv")) == 2
    # --plant: scored by tracking on it, and refused at another loop rate, naming both
    assert (
        main(["tune", "--data", str(data), "--trials", "1", "--out", str(tmp_path / "p.ptk"), "--plant", "slow_creep"])
        != 0
    )
    err = capsys.readouterr().err
    assert "10000 Hz" in err and "2000 Hz" in err and not (tmp_path / "p.ptk").exists()
