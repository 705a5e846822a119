"""``piezotrack identify`` and ``piezotrack feedforward`` through files, and the model-kind checks."""

from __future__ import annotations

import numpy as np
import pytest

from piezotrack.baselines.pismc import identification_voltage
from piezotrack.cli import main
from piezotrack.io import read_trajectories, write_trajectories
from piezotrack.learn.features import FeatureSpec
from piezotrack.learn.model import Envelope, InverseModel
from piezotrack.learn.model_file import save_model
from piezotrack.learn.networks import build_network
from piezotrack.trajectory import Trajectory
from piezotrack.twin import TwinPlant

DT = 1e-4


def open_loop_run(voltage: np.ndarray, seed: int) -> Trajectory:
    twin = TwinPlant(TwinPlant().config.replace(controller={"kind": "open"}))
    twin.reset(seed=seed)
    return twin.run(np.zeros_like(voltage), feedforward_V=voltage)


def tiny_inverse(voltage: bool = False) -> InverseModel:
    spec = FeatureSpec("pos+vel", 2, 2, 10)
    net = build_network("lstm", spec.n_inputs, seed=0, hidden=4, layers=1, dropout=0.0, skip=False)
    meta = (
        {"method": "open-lstm", "output": "voltage_V", "voltage_V": [-20.0, 150.0]}
        if voltage
        else {"method": "closed-lstm"}
    )
    return InverseModel(net.eval(), spec, DT, (-5.0, 65.0), 5000.0, Envelope((0.0, 60.0), 2000.0, 1e6), meta)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("openloop")
    train = open_loop_run(identification_voltage(DT, frequency_hz=2.0, cycles=3, high_V=120.0), seed=1)
    write_trajectories(d / "open.csv", [train], signals=["voltage", "actual"])
    t = np.arange(8000) * DT
    held_out_v = 60.0 - 40.0 * np.cos(2 * np.pi * 1.5 * t)
    held_out = open_loop_run(held_out_v, seed=2)
    desired = Trajectory(DT, {"desired": held_out["actual"]})
    write_trajectories(d / "desired.csv", [desired])
    return d, held_out_v


@pytest.fixture(scope="module")
def pi_model(files):
    d, _ = files
    assert main(["identify", "--data", str(d / "open.csv"), "--method", "pi", "--out", str(d / "pi.ptk")]) == 0
    return d / "pi.ptk"


def test_identify_pi_then_feedforward_writes_finite_voltages(files, pi_model, capsys):
    d, held_out_v = files
    out = d / "volts.csv"
    assert main(["feedforward", "--model", str(pi_model), "--desired", str(d / "desired.csv"), "--out", str(out)]) == 0
    assert "feed-forward voltage" in capsys.readouterr().out
    header = out.read_text().splitlines()[0].split(",")
    assert header == ["time_s", "desired_um", "voltage_V"]
    (run,) = read_trajectories(out)
    v = run["voltage"]
    assert v.shape == held_out_v.shape and np.isfinite(v).all()
    # the PI inverse reproduces the voltage that made the held-out positions (the twin is near-PI)
    rms = float(np.sqrt(np.mean((v - held_out_v)[2000:] ** 2)))
    assert rms < 5.0, rms


def test_identify_refuses_a_file_without_voltage(files, tmp_path, capsys):
    d, _ = files
    assert main(["identify", "--data", str(d / "desired.csv"), "--method", "pi", "--out", str(tmp_path / "x.ptk")]) == 2
    err = capsys.readouterr().err
    assert "voltage" in err and not (tmp_path / "x.ptk").exists()


@pytest.mark.parametrize("voltage", [True, False], ids=["open-lstm-file", "pi-file"])
def test_compensate_refuses_a_feedforward_model_naming_feedforward(files, pi_model, tmp_path, capsys, voltage):
    d, _ = files
    model = tmp_path / "ff.ptk"
    if voltage:
        save_model(model, tiny_inverse(voltage=True))
    else:
        model = pi_model
    desired, out = str(d / "desired.csv"), str(tmp_path / "o.csv")
    code = main(["compensate", "--model", str(model), "--desired", desired, "--out", out])
    assert code == 2
    err = capsys.readouterr().err
    assert "position->voltage" in err and "piezotrack feedforward" in err and str(model) in err
    assert not (tmp_path / "o.csv").exists()


def test_feedforward_refuses_a_closed_loop_inverse_naming_compensate(files, tmp_path, capsys):
    d, _ = files
    model = tmp_path / "closed.ptk"
    save_model(model, tiny_inverse())
    desired, out = str(d / "desired.csv"), str(tmp_path / "o.csv")
    code = main(["feedforward", "--model", str(model), "--desired", desired, "--out", out])
    assert code == 2
    err = capsys.readouterr().err
    assert "position->reference" in err and "piezotrack compensate" in err and str(model) in err


def test_export_refuses_a_feedforward_model(pi_model, tmp_path, capsys):
    assert main(["export", "--model", str(pi_model), "--format", "onnx", "--out", str(tmp_path / "m.onnx")]) == 2
    assert "piezotrack feedforward" in capsys.readouterr().err


def test_feedforward_refuses_desired_outside_the_fitted_range(files, pi_model, tmp_path, capsys):
    d, _ = files
    far = tmp_path / "far.csv"
    write_trajectories(far, [Trajectory(DT, {"desired": np.linspace(0.0, 500.0, 1000)})])
    args = ["feedforward", "--model", str(pi_model), "--desired", str(far), "--out", str(tmp_path / "o.csv")]
    assert main(args) == 2
    assert "allow-extrapolation" in capsys.readouterr().err
    assert main([*args, "--allow-extrapolation"]) == 0
    (run,) = read_trajectories(tmp_path / "o.csv")
    assert run["voltage"].max() <= 120.0 + 1e-9  # clamped to the fitted voltages


def test_identify_open_lstm_then_feedforward(files, tmp_path):
    d, held_out_v = files
    model = tmp_path / "lstm.ptk"
    args = [
        "identify",
        "--data",
        str(d / "open.csv"),
        "--method",
        "open-lstm",
        "--out",
        str(model),
        "--epochs",
        "1",
        "--hidden",
        "4",
        "--window",
        "4,4",
        "--seq-len",
        "50",
        "--threads",
        "1",
        "--no-progress",
    ]
    assert main(args) == 0
    out = tmp_path / "v.csv"
    ff = [
        "feedforward",
        "--model",
        str(model),
        "--desired",
        str(d / "desired.csv"),
        "--out",
        str(out),
        "--allow-extrapolation",
    ]
    assert main(ff) == 0
    (run,) = read_trajectories(out)
    assert np.isfinite(run["voltage"]).all() and run["voltage"].shape == held_out_v.shape
    assert 0.0 <= run["voltage"].min() and run["voltage"].max() <= 120.0  # the training voltages' range
