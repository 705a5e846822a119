"""The real-rig workflow through files only, with the twin standing in for the rig."""

import json

import numpy as np
import pytest

from piezotrack.cli import main
from piezotrack.io import read_trajectories, read_trajectory, write_trajectory
from piezotrack.trajectory import Trajectory


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    d = tmp_path_factory.mktemp("rig")
    refs, rec, model = d / "refs.csv", d / "recorded.csv", d / "model.ptk"
    assert (
        main(
            [
                "excite",
                "--out",
                str(refs),
                "--references-only",
                "--count",
                "6",
                "--duration",
                "1.5",
                "--velocity",
                "600",
                "--seed",
                "2",
            ]
        )
        == 0
    )
    # "the rig": play the references and record them (the twin, through files only)
    assert main(["simulate", "--reference", str(refs), "--out", str(rec), "--seed", "4"]) == 0
    assert (
        main(
            [
                "train",
                "--data",
                str(rec),
                "--out",
                str(model),
                "--epochs",
                "4",
                "--window",
                "4,4",
                "--threads",
                "1",
                "--no-progress",
            ]
        )
        == 0
    )
    return d, model


def test_files_only_workflow_compensates_and_lowers_the_error(trained, capsys):
    d, model = trained
    t = np.arange(15000) * 1e-4
    yd = 30 + 15 * np.sin(2 * np.pi * 1.0 * t)
    write_trajectory(d / "desired.csv", Trajectory(1e-4, {"desired": yd}))
    assert (
        main(
            [
                "compensate",
                "--model",
                str(model),
                "--desired",
                str(d / "desired.csv"),
                "--out",
                str(d / "compensated.csv"),
            ]
        )
        == 0
    )
    comp = read_trajectory(d / "compensated.csv")
    assert set(comp.signals) == {"desired", "reference"}
    np.testing.assert_allclose(comp["desired"], yd)
    # play both on the "rig" and evaluate through the CLI
    write_trajectory(d / "plain.csv", Trajectory(1e-4, {"reference": yd}))
    write_trajectory(d / "ref.csv", Trajectory(1e-4, {"reference": comp["reference"]}))
    for name in ("plain", "ref"):
        assert main(["simulate", "--reference", str(d / f"{name}.csv"), "--out", str(d / f"{name}_run.csv")]) == 0
        run = read_trajectory(d / f"{name}_run.csv")
        write_trajectory(d / f"{name}_eval.csv", run.with_signals(desired=yd))
    capsys.readouterr()
    errs = {}
    for name in ("plain", "ref"):
        assert (
            main(
                [
                    "evaluate",
                    "--desired",
                    str(d / f"{name}_eval.csv"),
                    "--actual",
                    str(d / f"{name}_eval.csv"),
                    "--skip",
                    "0.2",
                    "--true",
                    "--json",
                ]
            )
            == 0
        )
        errs[name] = json.loads(capsys.readouterr().out)["erms_um"]
    assert errs["ref"] < 0.6 * errs["plain"]


def test_train_reads_mapped_columns(trained, tmp_path):
    d, _ = trained
    runs = read_trajectories(d / "refs.csv")
    assert len(runs) == 6
    rec = read_trajectories(d / "recorded.csv")[0]
    theirs = tmp_path / "theirs.csv"
    rows = np.c_[rec.time, rec["reference"], rec["actual"]]
    np.savetxt(theirs, rows, delimiter=",", header="t,r,y", comments="")
    assert (
        main(
            [
                "train",
                "--data",
                str(theirs),
                "--out",
                str(tmp_path / "m.ptk"),
                "--epochs",
                "1",
                "--window",
                "4,4",
                "--threads",
                "1",
                "--no-progress",
                "--map",
                "t=time_s,r=reference_um,y=actual_um",
            ]
        )
        == 0
    )


def test_compensate_refuses_out_of_envelope_and_wrong_rate(trained, tmp_path, capsys):
    _, model = trained
    t = np.arange(20000) * 1e-4
    fast = tmp_path / "fast.csv"
    write_trajectory(fast, Trajectory(1e-4, {"desired": 30 + 25 * np.sin(2 * np.pi * 20 * t)}))
    assert main(["compensate", "--model", str(model), "--desired", str(fast), "--out", str(tmp_path / "o.csv")]) == 2
    err = capsys.readouterr().err
    assert "envelope" in err and "--allow-extrapolation" in err
    assert not (tmp_path / "o.csv").exists()
    assert (
        main(
            [
                "compensate",
                "--model",
                str(model),
                "--desired",
                str(fast),
                "--out",
                str(tmp_path / "o.csv"),
                "--allow-extrapolation",
            ]
        )
        == 0
    )
    slow_rate = tmp_path / "slow_rate.csv"
    write_trajectory(slow_rate, Trajectory(1e-3, {"desired": 30 + 10 * np.sin(t[:2000])}))
    assert (
        main(["compensate", "--model", str(model), "--desired", str(slow_rate), "--out", str(tmp_path / "p.csv")]) == 2
    )
    assert "Hz" in capsys.readouterr().err


def test_corrupt_model_file_is_a_clear_error(tmp_path, capsys):
    bad = tmp_path / "bad.ptk"
    bad.write_bytes(b"not a model")
    desired = tmp_path / "d.csv"
    write_trajectory(desired, Trajectory(1e-4, {"desired": np.full(100, 30.0)}))
    assert main(["compensate", "--model", str(bad), "--desired", str(desired), "--out", str(tmp_path / "o.csv")]) == 2
    assert "not a piezotrack model" in capsys.readouterr().err


def test_a_declared_sensor_delay_serves_the_stage_and_bad_delays_are_refused(trained, tmp_path, capsys):
    from piezotrack.learn.closed_lstm import ClosedLSTM
    from piezotrack.learn.model_file import load_model
    from piezotrack.trajectories.delay import desired_for_delay

    d, model = trained
    t = np.arange(8000) * 1e-4
    desired = Trajectory(1e-4, {"desired": 30 - 15 * np.cos(2 * np.pi * 2.0 * t)})  # from rest
    write_trajectory(tmp_path / "desired.csv", desired)
    args = ["compensate", "--model", str(model), "--desired", str(tmp_path / "desired.csv")]
    assert main([*args, "--out", str(tmp_path / "late.csv"), "--sensor-delay-ms", "0.5"]) == 0
    assert main([*args, "--out", str(tmp_path / "plain.csv")]) == 0
    late, plain = read_trajectory(tmp_path / "late.csv"), read_trajectory(tmp_path / "plain.csv")
    np.testing.assert_allclose(late["desired"], desired["desired"])  # the desired is written as given
    # the reference is the one for the desired delayed by 5 samples: it lags the plain one by them
    expected = ClosedLSTM.from_model(load_model(model)).compensate(desired_for_delay(desired, 5e-4))["reference"]
    np.testing.assert_allclose(late["reference"], expected, atol=1e-9)
    mid = slice(1000, 7000)
    np.testing.assert_allclose(late["reference"][mid], plain["reference"][995:6995], atol=0.05)
    assert not np.allclose(late["reference"], plain["reference"], atol=0.05)
    capsys.readouterr()
    for bad in ("-1", "500", "nan"):
        assert main([*args, "--out", str(tmp_path / "bad.csv"), "--sensor-delay-ms", bad]) == 2
        assert "sensor delay" in capsys.readouterr().err
        assert not (tmp_path / "bad.csv").exists()


def test_the_twin_declares_its_sensor_delay():
    from piezotrack.twin import TwinPlant, presets

    assert TwinPlant(presets.load("paper")).sensor_delay_s == pytest.approx(5e-4)
    assert TwinPlant().sensor_delay_s == 0.0
