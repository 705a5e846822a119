"""``piezotrack characterize --model``: the compensated loop, desired to measured, of a tiny trained model.

The model: 8 band-limited references up to 40 Hz (2 s each, 2-6 um) recorded on the twin by ``excite``,
``train`` for 4 epochs with a 4 ms window on one thread (it keeps its linear FIR inverse when the LSTM does
not beat it). The compensated loop is then flat to within 1 dB and 10 deg up to 20 Hz, where the PI loop
alone has lost 0.7 dB and 27 deg.
"""

import json

import pytest

from piezotrack.cli import main
from piezotrack.io import read_trajectory, write_trajectory

UP_TO_HZ = 20.0


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    d = tmp_path_factory.mktemp("compensated")
    excite = ["excite", "--out", str(d / "ex.csv"), "--count", "8", "--duration", "2", "--seed", "2"]
    assert main([*excite, "--bandwidth-hz", "40", "--amplitude-um", "2:6"]) == 0
    train = ["train", "--data", str(d / "ex.csv"), "--out", str(d / "m.ptk"), "--epochs", "4", "--window", "4,4"]
    assert main([*train, "--threads", "1", "--no-progress"]) == 0
    return d, str(d / "m.ptk")


def _points(path, loop: str) -> list:
    record = json.loads(path.read_text(encoding="utf-8"))
    return [p for p in record[loop]["points"] if p["coherent"] and p["frequency_hz"] <= UP_TO_HZ]


def _flat(points: list) -> None:
    assert len(points) == 7  # the lines 2 ... 20 Hz
    worst_db = max(abs(p["magnitude_db"]) for p in points)
    worst_deg = max(abs(p["phase_deg"]) for p in points)
    assert worst_db <= 1.0 and worst_deg <= 10.0, (worst_db, worst_deg)


def test_the_compensated_loop_on_the_twin_is_flat_to_20_hz(model, capsys):
    d, path = model
    out = d / "plant"
    argv = ["characterize", "--plant", "reference", "--model", path, "--out", str(out), "--max-frequency", "20"]
    assert main([*argv, "--no-progress"]) == 0
    printed = capsys.readouterr().out
    _flat(_points(out / "bode.json", "compensated_loop"))
    closed = _points(out / "bode.json", "closed_loop")
    assert closed[-1]["phase_deg"] < -20  # the loop alone lags: the model did the work
    assert "compensated loop up to 20 Hz: within ±" in printed
    assert "| compensated loop | desired -> actual | multisine |" in (out / "bode.md").read_text(encoding="utf-8")


def test_the_compensated_loop_from_a_recording_made_with_the_model(model, capsys):
    d, path = model
    assert main(["characterize", "--write-multisine", str(d / "ms.csv"), "--max-frequency", "20"]) == 0
    assert main(["compensate", "--model", path, "--desired", str(d / "ms.csv"), "--out", str(d / "ms_ref.csv")]) == 0
    assert main(["simulate", "--reference", str(d / "ms_ref.csv"), "--out", str(d / "run.csv")]) == 0
    # "the rig" recorded the desired trajectory beside what the model sent and what it measured
    desired = read_trajectory(d / "ms_ref.csv")["desired"]
    write_trajectory(d / "rec.csv", read_trajectory(d / "run.csv").with_signals(desired=desired))
    out = d / "data"
    assert main(["characterize", "--data", str(d / "rec.csv"), "--model", path, "--out", str(out)]) == 0
    _flat(_points(out / "bode.json", "compensated_loop"))
    assert "WARNING" not in capsys.readouterr().err  # the recorded reference is this model's


def test_model_errors_say_what_is_needed(model, capsys):
    d, path = model
    recording = ["--data", str(d / "ex.csv"), "--trajectory", "excite0"]  # recorded without the model: no desired
    assert main(["characterize", *recording, "--model", path, "--out", str(d / "x")]) == 2
    err = capsys.readouterr().err
    assert "no desired_um column" in err and "with the model in the loop" in err
    assert main(["characterize", "--plant", "reference", "--model", path, "--out", str(d / "x"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "training envelope" in err and "--allow-extrapolation" in err and "--max-frequency" in err
    slower = ["--plant", "reference", "--set", "sampling.rate_hz=5000", "--model", path, "--out", str(d / "x")]
    assert main(["characterize", *slower, "--no-progress"]) == 2
    assert "trained on a loop at 10000 Hz" in capsys.readouterr().err
    assert not (d / "x").exists()
