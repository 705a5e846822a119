"""Issue 9: the twin, the command-line arguments and training refuse the absurd.

Each test here failed before the fix: absurd twin parameters ran, an
unstable loop wrote garbage training data, bad numbers gave tracebacks and a
diverging training saved a model.
"""

import dataclasses
import re
import sys
import types

import numpy as np
import pytest

from piezotrack import cli
from piezotrack.errors import ConfigError, DataError, RangeError, TrainingError
from piezotrack.learn.closed_lstm import ClosedLSTM
from piezotrack.learn.training import TrainConfig
from piezotrack.twin import PlantConfig, TwinPlant, stability
from piezotrack.twin import plant as twin_plant
from piezotrack.twin.config import from_dict, show

# --------------------------------------------------------------------------- the twin's ranges


@pytest.mark.parametrize(
    ("overrides", "key", "allowed"),
    [
        ({"hysteresis": {"d_p": 1e30}}, "hysteresis.d_p", "(0, 10]"),
        ({"sampling": {"substeps": 100_000_000}}, "sampling.substeps", "[1, 1000]"),
        ({"sampling": {"rate_hz": 1e9}}, "sampling.rate_hz", "[100, 1e+06]"),
        ({"controller": {"kp_V_per_um": 1e4}}, "controller.kp_V_per_um", "[0, 100]"),
        ({"amplifier": {"v_max": 1e6}}, "amplifier.v_max", "[-1000, 1000]"),
        ({"mechanics": {"resonance_hz": 1e9}}, "mechanics.resonance_hz", "[1, 100000]"),
        ({"sensor": {"noise_rms_um": 1e3}}, "sensor.noise_rms_um", "[0, 10]"),
        ({"limits": {"stroke_max_um": 1e9}}, "limits.stroke_max_um", "[-10000, 10000]"),
    ],
)
def test_values_outside_the_physical_range_name_key_and_range(overrides, key, allowed):
    with pytest.raises(ConfigError) as err:
        from_dict(overrides)
    message = str(err.value)
    assert message.startswith(key)
    assert allowed in message


def test_the_ranges_are_documented_in_the_parameter_table():
    text = show(PlantConfig())
    assert re.search(r"^d_p = .*range \(0, 10\]", text, re.M)
    assert re.search(r"^substeps = .*range \[1, 1000\]", text, re.M)


def test_a_directly_built_config_is_validated_by_the_twin():
    bad = dataclasses.replace(PlantConfig(), hysteresis=dataclasses.replace(PlantConfig().hysteresis, d_p=1e30))
    with pytest.raises(ConfigError, match=r"hysteresis\.d_p"):
        TwinPlant(bad)


# --------------------------------------------------------------------------- the linearised loop


def test_the_default_loop_is_stable_and_has_margin():
    radius = stability.spectral_radius(PlantConfig())
    assert radius < 1.0
    # the slow creep pole exp(-Ts/tau2) is the largest: the loop itself is well damped
    assert radius == pytest.approx(np.exp(-1e-4 / 3.0), abs=1e-6)


@pytest.mark.parametrize(
    ("overrides", "key", "boundary"),
    [
        ({"controller": {"kp_V_per_um": 50.0}}, "controller.kp_V_per_um", "below about 0.8"),
        ({"controller": {"ti_s": 1e-5}}, "controller.ti_s", "above about 2.19"),
        ({"hysteresis": {"d_p": 3.0}}, "hysteresis.d_p", "below about 1.6"),
    ],
)
def test_an_unstable_loop_is_refused_naming_the_key_and_its_stable_range(overrides, key, boundary):
    with pytest.raises(ConfigError) as err:
        from_dict(overrides)
    message = str(err.value)
    assert message.startswith(key)
    assert "unstable" in message and "must be < 1" in message
    assert boundary in message


def test_an_open_loop_twin_has_no_loop_to_check():
    assert stability.spectral_radius(PlantConfig().replace(controller={"kind": "open", "kp_V_per_um": 50.0})) == 0.0


def test_the_stable_range_is_stable_and_just_beyond_is_not():
    base = PlantConfig()
    ok = dataclasses.replace(base, controller=dataclasses.replace(base.controller, kp_V_per_um=0.75))
    bad = dataclasses.replace(base, controller=dataclasses.replace(base.controller, kp_V_per_um=0.9))
    assert stability.is_stable(ok)
    assert not stability.is_stable(bad)


def _frictionless():
    return PlantConfig().replace(
        friction={"sigma0_N_per_um": 0.0, "sigma1_Ns_per_um": 0.0, "sigma2_Ns_per_um": 0.0},
        hysteresis={"alpha": 0.0},
        creep={"a1": 0.0, "a2": 0.0},
        sensor={"noise_rms_um": 0.0},
    )


@pytest.mark.parametrize(("kp", "stable"), [(0.4, True), (0.55, False)])
def test_the_linearisation_agrees_with_a_frictionless_twin(kp, stable, monkeypatch):
    # Without friction, hysteresis and creep the twin is linear (until the voltage
    # clamps): a small step must ring down where the linearised loop is stable
    # (the limit is about 0.47 V/um here) and grow where it is not.
    base = _frictionless()
    config = dataclasses.replace(base, controller=dataclasses.replace(base.controller, kp_V_per_um=kp))
    assert stability.is_stable(config) is stable
    monkeypatch.setattr(twin_plant, "validate", lambda c: None)  # run the unstable one too
    ref = np.full(3000, 30.0)
    ref[100:] = 30.2
    true = TwinPlant(config).run(ref, check_speed=False)["true"]
    early, late = np.abs(true[500:1000] - 30.2).max(), np.abs(true[2500:] - 30.2).max()
    if stable:
        assert late < early and late < 0.01
    else:  # the 0.2 um step grows into an oscillation held only by the voltage clamp
        assert late > 10.0


# --------------------------------------------------------------------------- at run time


def test_a_diverging_run_is_an_error_with_its_time_not_nan_data():
    plant = TwinPlant()
    n = 2000
    force = np.zeros((1, n))
    force[0, 500:] = 1e7  # a force no stage survives: 1e7 N / 35 N/um = 3e5 um
    with pytest.raises(DataError, match=r"diverged in run 0 at t = 0\.05\d* s \(sample 5\d\d\)"):
        plant.run_batch(np.full((1, n), 30.0), disturbance_N=force)


def test_a_reference_faster_than_the_declared_limit_is_refused_with_its_sample():
    plant = TwinPlant()
    ref = np.full(1000, 30.0)
    ref[400:] = 32.0  # 2 um in one 0.1 ms sample: 2e4 um/s sample to sample > 5000 um/s
    with pytest.raises(RangeError, match=r"2e\+04 µm/s at sample 399 .*limits\.velocity_um_s") as caught:
        plant.run(ref)
    err = caught.value
    assert isinstance(err, DataError)
    assert (err.quantity, err.sample, err.unit) == ("velocity", 399, "µm/s")
    assert err.value == pytest.approx(2e4) and err.limit == pytest.approx(5000.0)
    assert err.findings[0].count == 2  # samples 399 and 400 both touch the jump
    with pytest.raises(RangeError, match=r"reference 1 leaves the range of motion: \|velocity\|"):
        plant.run_batch(np.stack([np.full(1000, 30.0), ref]))
    plant.run(ref, check_speed=False)  # a deliberate step response


def test_the_speed_limit_is_measured_as_every_range_check_measures_it():
    """0.5 µm in one sample is 5e3 µm/s sample to sample (2.5e3 by central
    differences): exactly at the limit, so accepted, as the envelope would see it."""
    plant = TwinPlant()
    ref = np.full(1000, 30.0)
    ref[400:] = 30.5
    plant.run(ref)
    ref[400:] = 30.501  # just over, though central differences read half of it
    with pytest.raises(RangeError):
        plant.run(ref)


def test_a_run_that_would_take_too_long_is_refused_up_front(monkeypatch):
    monkeypatch.setattr(twin_plant, "MAX_WORK_SUBSTEPS", 10_000)
    with pytest.raises(DataError, match=r"integration steps.*fewer or shorter"):
        TwinPlant().run(np.full(2000, 30.0))


# --------------------------------------------------------------------------- train --stroke


@pytest.mark.parametrize("stroke", ["60,0", "nan,nan", "0,inf", "5,5", "1,2,3", "a,b"])
def test_train_stroke_must_be_lo_below_hi_at_parse_time(stroke, capsys, tmp_path):
    with pytest.raises(SystemExit) as err:
        cli.main(["train", "--data", str(tmp_path / "x.csv"), "--out", str(tmp_path / "m.ptk"), "--stroke", stroke])
    assert err.value.code == 2
    assert "--stroke" in capsys.readouterr().err


@pytest.mark.parametrize("stroke", [(60, 0), (float("nan"), float("nan")), (0.0, 0.0), "0,60"])
def test_closed_lstm_refuses_a_bad_stroke_at_fit_not_in_the_constructor(stroke):
    est = ClosedLSTM(stroke_um=stroke)  # sklearn manners: the constructor only stores
    with pytest.raises(ConfigError, match=r"ClosedLSTM\.stroke_um"):
        est.fit([])


def test_closed_lstm_refuses_a_bad_rate_limit_at_fit():
    with pytest.raises(ConfigError, match=r"ClosedLSTM\.rate_limit_um_s"):
        ClosedLSTM(rate_limit_um_s=-1.0).fit([])


# --------------------------------------------------------------------------- numbers at parse time


def _usage_error(argv, capsys, flag):
    with pytest.raises(SystemExit) as err:
        cli.main(argv)
    assert err.value.code == 2
    message = capsys.readouterr().err
    assert flag in message
    assert "Traceback" not in message


@pytest.mark.parametrize(
    ("flag", "value"),
    [
        ("--epochs", "0"),
        ("--epochs", "-3"),
        ("--seq-len", "0"),
        ("--lr", "nan"),
        ("--lr", "-1"),
        ("--lr", "0"),
        ("--threads", "0"),
        ("--decimation", "0"),
        ("--seed", "-1"),
        ("--input-filter", "-5"),
        ("--input-filter", "inf"),
        ("--window", "8"),
        ("--window", "-1,4"),
    ],
)
def test_train_numbers_are_checked_at_parse_time(flag, value, capsys, tmp_path):
    _usage_error(
        ["train", "--data", str(tmp_path / "x.csv"), "--out", str(tmp_path / "m.ptk"), f"{flag}={value}"], capsys, flag
    )


@pytest.mark.parametrize(("flag", "value"), [("--epochs", "0"), ("--epochs", "-3"), ("--seed", "-2")])
def test_demo_numbers_are_refused_before_any_excitation(flag, value, capsys, tmp_path, monkeypatch):
    import piezotrack.experiments.demo as demo_lib

    def no_run(*a, **k):  # pragma: no cover - reached only if parsing let it through
        raise AssertionError("the demo ran")

    monkeypatch.setattr(demo_lib, "run_demo", no_run)
    _usage_error(["demo", "--out", str(tmp_path / "d"), f"{flag}={value}"], capsys, flag)


@pytest.mark.parametrize(
    "argv",
    [
        ["excite", "--out", "x.csv", "--count", "0"],
        ["excite", "--out", "x.csv", "--duration", "nan"],
        ["excite", "--out", "x.csv", "--velocity", "-1"],
        ["excite", "--out", "x.csv", "--seed", "-1"],
        ["simulate", "--reference", "r.csv", "--out", "x.csv", "--repeat", "0"],
        ["feasibility", "--out", "d", "--repeats", "1"],
    ],
)
def test_other_commands_check_their_numbers_at_parse_time(argv, capsys):
    _usage_error(argv, capsys, argv[-2])


def test_train_config_validates_itself_naming_the_field():
    for kwargs, field in [
        ({"epochs": 0}, "epochs"),
        ({"seq_len": 0}, "seq_len"),
        ({"lr": float("nan")}, "lr"),
        ({"lr": -1.0}, "lr"),
        ({"threads": 0}, "threads"),
        ({"batch_size": 0}, "batch_size"),
        ({"val_fraction": 1.5}, "val_fraction"),
        ({"patience": 0}, "patience"),
        ({"device": "tpu"}, "device"),
    ]:
        with pytest.raises(ConfigError, match=rf"TrainConfig\.{field}\b"):
            TrainConfig(**kwargs).validate()
    assert TrainConfig().validate() == TrainConfig()


# --------------------------------------------------------------------------- diverging training


@pytest.fixture(scope="module")
def recordings_csv(tmp_path_factory):
    from piezotrack.io import write_trajectories
    from piezotrack.trajectories.excitation import excitation_references, record

    plant = TwinPlant()
    plant.reset(seed=1)
    refs = excitation_references(3, 1.0, 1e4, seed=2, velocity_um_s=600.0)
    runs = [dataclasses.replace(r, name=f"t{i}") for i, r in enumerate(record(plant, refs))]
    path = tmp_path_factory.mktemp("rec") / "rec.csv"
    write_trajectories(path, runs)
    return path


def test_a_diverging_training_stops_with_advice_and_writes_no_model(recordings_csv, tmp_path, capsys):
    out = tmp_path / "model.ptk"
    code = cli.main(
        [
            "train",
            "--data",
            str(recordings_csv),
            "--out",
            str(out),
            "--epochs",
            "3",
            "--seq-len",
            "50",
            "--lr",
            "1e6",
            "--threads",
            "1",
            "--no-progress",
        ]
    )
    message = capsys.readouterr().err
    assert code == 2
    assert "training diverged in epoch 1" in message
    assert "--lr" in message and "lr = 1e+06" in message
    assert not out.exists()
    assert not list(tmp_path.iterdir())


def test_train_network_raises_training_error_with_the_epoch():
    from piezotrack.learn.networks import build_network
    from piezotrack.learn.training import train_network

    rng = np.random.default_rng(0)
    pairs = [
        (rng.standard_normal((120, 4)).astype(np.float32), rng.standard_normal(120).astype(np.float32))
        for _ in range(3)
    ]
    net = build_network("lstm", 4, seed=0, hidden=8, layers=1, dropout=0.0, skip=False)
    with pytest.raises(TrainingError) as err:
        train_network(net, pairs, TrainConfig(epochs=3, seq_len=40, burn_in=5, lr=1e6, threads=1), progress=False)
    assert err.value.epoch == 1
    assert not np.isfinite(err.value.loss) or err.value.loss > 1e3


# --------------------------------------------------------------------------- cli/__init__


def test_a_command_module_that_fails_to_import_is_an_error(monkeypatch):
    broken = types.ModuleType("piezotrack_broken_cmd")
    broken.__spec__ = None
    monkeypatch.setattr(cli, "COMMAND_MODULES", [*cli.COMMAND_MODULES, "piezotrack_broken_cmd"])

    class Finder:
        @staticmethod
        def find_spec(name, path=None, target=None):
            if name != "piezotrack_broken_cmd":
                return None
            import importlib.machinery

            class Loader:
                def create_module(self, spec):
                    return None

                def exec_module(self, module):
                    # what a command whose own import is broken looks like to the old check
                    raise ModuleNotFoundError("No module named 'piezotrack_broken_cmd'", name="piezotrack_broken_cmd")

            return importlib.machinery.ModuleSpec(name, Loader())

    monkeypatch.setattr(sys, "meta_path", [Finder, *sys.meta_path])
    with pytest.raises(ModuleNotFoundError):
        cli.build_parser()


def test_a_command_module_absent_from_the_package_is_not_listed(monkeypatch, capsys):
    monkeypatch.setattr(cli, "COMMAND_MODULES", [*cli.COMMAND_MODULES, "piezotrack.cli.not_built_cmd"])
    assert "piezotrack.cli.not_built_cmd" not in cli.available_commands()
    cli.build_parser()


@pytest.mark.parametrize(
    "exc",
    [
        PermissionError(13, "Permission denied", "/data/x.csv"),
        IsADirectoryError(21, "Is a directory", "/data"),
        NotADirectoryError(20, "Not a directory", "/data/file/x.csv"),
    ],
)
def test_os_errors_are_one_line_and_exit_2(exc, monkeypatch, capsys):
    import piezotrack.cli.plant_cmd as plant_cmd

    def boom(args):
        raise exc

    monkeypatch.setattr(plant_cmd, "run_show", boom)
    assert cli.main(["plant", "show"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert exc.filename in err and exc.strerror in err


def test_excite_refuses_a_request_that_would_run_for_hours(tmp_path, capsys):
    # 6000 x 4 s at 10 kHz x 10 substeps = 2.4e9 substeps, many minutes of integration:
    # refused before anything runs (checked before the machine-dependent memory estimate)
    code = cli.main(["excite", "--out", str(tmp_path / "x.npz"), "--count", "6000", "--duration", "4"])
    err = capsys.readouterr().err
    assert code == 2 and "integration steps" in err and "--count" in err
    assert not list(tmp_path.iterdir())
