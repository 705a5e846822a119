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
