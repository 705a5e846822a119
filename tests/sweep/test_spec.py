"""SPEC parsing, trial keys and the CLI without Ray (these tests never need Ray)."""

from __future__ import annotations

import sys

import pytest

from piezotrack.cli import main
from piezotrack.errors import ConfigError
from piezotrack.methods import make
from piezotrack.sweep.plants import plant_config, working_range
from piezotrack.sweep.spec import load_spec, parse_spec, trial_key


def tiny(**over):
    data = {
        "plants": ["reference"],
        "seeds": [0, 1],
        "excitation": {"count": 4, "duration_s": 0.5},
        "methods": [
            {"name": "closed_lstm", "params": {"hidden": 4, "train.epochs": 1}, "grid": {"timing.past_ms": [4.0, 8.0]}},
            {"name": "pid", "label": "PID"},
        ],
        "trajectories": {"sines": [15.0, 50.0], "periods": 2},
    }
    data.update(over)
    return data


def test_grid_is_the_product_and_keys_follow_the_parameters():
    spec = parse_spec(tiny())
    trials = spec.trials()
    assert len(trials) == 2 * (2 + 1)  # seeds x (2 settings + pid)
    assert len({t.key for t in trials}) == len(trials)
    again = parse_spec(tiny()).trials()
    assert [t.key for t in again] == [t.key for t in trials]
    changed = parse_spec(tiny(excitation={"count": 5, "duration_s": 0.5})).trials()
    assert not {t.key for t in changed} & {t.key for t in trials}
    first = trials[0].params
    assert first["params"] == {"hidden": 4, "train.epochs": 1, "timing.past_ms": 4.0}
    assert first["settings"] == {"timing.past_ms": 4.0}
    assert [t["name"] for t in first["trajectories"]] == ["sine 15 rad/s", "sine 50 rad/s"]


def test_trial_key_changes_with_any_value():
    assert trial_key({"a": 1}) != trial_key({"a": 2})
    assert trial_key({"a": {"b": [1, 2]}}) == trial_key({"a": {"b": [1, 2]}})


def test_plant_config_in_the_key(tmp_path):
    toml = tmp_path / "stage.toml"
    toml.write_text("[sensor]\nnoise_rms_um = 0.01\n")
    a = parse_spec(tiny(plants=["stage.toml"]), base=tmp_path).trials()
    toml.write_text("[sensor]\nnoise_rms_um = 0.02\n")
    b = parse_spec(tiny(plants=["stage.toml"]), base=tmp_path).trials()
    assert a[0].params["plant_config"]["sensor"]["noise_rms_um"] == 0.01
    assert a[0].key != b[0].key  # an edited plant file reruns its trials


@pytest.mark.parametrize(
    "over, words",
    [
        ({"methods": [{"name": "closed_lsmt"}]}, ["methods[0]", "unknown method 'closed_lsmt'", "closed_lstm"]),
        ({"method": []}, ["unknown key 'method'", "methods"]),
        ({"methods": [{"name": "pid", "lable": "x"}]}, ["methods[0]", "unknown key 'lable'", "label"]),
        ({"methods": [{"name": "closed_lstm", "params": {"hiden": 4}}]}, ["methods[0]", "'hiden'", "hidden"]),
        ({"methods": [{"name": "closed_lstm", "params": {"train.epoch": 4}}]}, ["'train.epoch'", "epochs"]),
        ({"methods": [{"name": "closed_lstm", "grid": {"hidden": []}}]}, ["grid 'hidden'", "non-empty"]),
        ({"methods": []}, ["no [[methods]]", "empty"]),
        ({"plants": []}, ["'plants'", "non-empty", "empty"]),
        ({"seeds": []}, ["'seeds'", "non-empty"]),
        ({"seeds": [-1]}, ["seeds", ">= 0"]),
        ({"trajectories": {}}, ["lists no trajectory", "sines"]),
        ({"trajectories": {"sines": [5.0], "period": 2}}, ["unknown key 'period'", "periods"]),
        (
            {"trajectories": {"families": [{"family": "sqare", "duration_s": 1.0}]}},
            ["unknown family 'sqare'", "triangle"],
        ),
        (
            {"trajectories": {"families": [{"family": "triangle", "duration_s": 1.0, "settings": {"freq": 2}}]}},
            ["families[0]", "'freq'", "period_s"],
        ),
        ({"plants": ["nowhere.toml"]}, ["plant 'nowhere.toml'", "reference"]),
        ({"excitation": {"cont": 3}}, ["[excitation]", "unknown key 'cont'", "count"]),
        ({"methods": [{"name": "pid"}, {"name": "pid"}]}, ["labels repeat"]),
    ],
)
def test_bad_specs_are_clear_errors(over, words):
    with pytest.raises(ConfigError) as err:
        parse_spec(tiny(**over), source="bad.toml")
    for word in words:
        assert word in str(err.value)


def test_load_spec_names_the_file(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text("plants = ['reference']\nseeds = [0]\nmistake = 1\n")
    with pytest.raises(ConfigError, match=r"s\.toml: unknown key 'mistake'"):
        load_spec(path)
    path.write_text("plants = [\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_spec(path)


def test_shipped_specs_parse():
    from pathlib import Path

    root = Path(__file__).resolve().parents[2] / "sweeps"
    specs = sorted(root.glob("*.toml"))
    assert {p.name for p in specs} >= {"tiny.toml", "presets_default_flow.toml"}
    for path in specs:
        assert load_spec(path).trials()


def test_make_resolves_nested_settings():
    m = make("closed_lstm", **{"train.epochs": 3, "train.lr": 1e-3, "timing.future_ms": 2.0})
    assert (m.train.epochs, m.train.lr, m.timing.future_ms) == (3, 1e-3, 2.0)
    with pytest.raises(ConfigError, match="both 'train' and train"):
        make("closed_lstm", **{"train": None, "train.epochs": 3})
    with pytest.raises(ConfigError, match="must start with one of timing, train, features"):
        make("closed_lstm", **{"net.hidden": 3})


def test_working_range_scales_with_the_stroke(tmp_path):
    toml = tmp_path / "short.toml"
    toml.write_text("[limits]\nstroke_min_um = -1.0\nstroke_max_um = 13.0\n")
    assert working_range(plant_config("reference")) == (30.0, 30.0)
    centre, half = working_range(plant_config(str(toml)))
    assert centre == 6.0 and half == pytest.approx(6.0)


def test_sweep_help_and_missing_ray_message(tmp_path, monkeypatch, capsys):
    with pytest.raises(SystemExit) as done:
        main(["sweep", "--help"])
    assert done.value.code == 0
    assert "--num-cpus" in capsys.readouterr().out
    spec = tmp_path / "s.toml"
    spec.write_text("plants = ['reference']\nseeds = [0]\n[[methods]]\nname = 'pid'\n[trajectories]\nsines = [5.0]\n")
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray now raises ImportError
    assert main(["sweep", str(spec), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pip install 'piezotrack[ray]'" in err[0] and err[0].startswith("piezotrack sweep")
    data = tmp_path / "d.csv"
    data.write_text("time_s,reference_um,actual_um\n0,0,0\n0.0001,1,1\n")
    assert main(["tune", "--data", str(data), "--trials", "2", "--out", str(tmp_path / "m.ptk")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pip install 'piezotrack[ray]'" in err[0] and err[0].startswith("piezotrack tune")


def test_bad_spec_fails_before_ray(tmp_path, monkeypatch, capsys):
    spec = tmp_path / "s.toml"
    spec.write_text("plants = ['reference']\nseeds = [0]\n[[methods]]\nname = 'nope'\n[trajectories]\nsines = [5.0]\n")
    monkeypatch.setitem(sys.modules, "ray", None)
    assert main(["sweep", str(spec), "--out", str(tmp_path / "out")]) == 2
    assert "unknown method 'nope'" in capsys.readouterr().err


def test_sweep_help_imports_neither_ray_nor_torch():
    import json
    import subprocess

    code = (
        "import json, sys\nfrom piezotrack.cli import main\ntry:\n    main(['sweep', '--help'])\n"
        "except SystemExit:\n    pass\n"
        "sys.stdout.write('\\n' + json.dumps([m for m in ('ray', 'optuna', 'torch') if m in sys.modules]))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert json.loads(out.splitlines()[-1]) == []


def test_tunes_trial_0_is_piezotrack_trains_defaults():
    """Trial 0 must be what `piezotrack train` does with no flags (it once said 1 kHz and 60 epochs
    after train's defaults had moved to 500 Hz and 80)."""
    from piezotrack.cli import build_parser
    from piezotrack.sweep.tune import DEFAULTS

    args = build_parser().parse_args(["train", "--data", "d.csv", "--out", "m.ptk"])
    from piezotrack.learn.features import Timing  # train's --model-rate default None: what Timing makes of it

    spec, _ = Timing(model_rate_hz=args.model_rate).resolve(1e4, None)
    assert DEFAULTS["model_rate_hz"] == 1e4 / spec.decimation
    assert DEFAULTS["epochs"] == args.epochs
    assert DEFAULTS["lr"] == args.lr
    assert (DEFAULTS["past_ms"], DEFAULTS["future_ms"]) == tuple(args.window)
    from piezotrack.learn.closed_lstm import ClosedLSTM  # train has no network-size flags: the estimator's

    assert (DEFAULTS["hidden"], DEFAULTS["layers"]) == (ClosedLSTM().hidden, ClosedLSTM().layers)


def test_the_presets_sweep_covers_every_preset():
    """Issue 13: one shipped SPEC produces the default-flow table on every preset."""
    from pathlib import Path

    from piezotrack.twin import presets

    spec = load_spec(Path(__file__).resolve().parents[2] / "sweeps" / "presets_default_flow.toml")
    assert {t.params["plant"] for t in spec.trials()} == set(presets.names())
