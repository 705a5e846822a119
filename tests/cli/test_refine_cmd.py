"""piezotrack refine: rounds of runs with the model in the loop, a table per round, the refined model."""

from __future__ import annotations

import pytest

from piezotrack.cli import main
from piezotrack.learn.model_file import load_model


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    d = tmp_path_factory.mktemp("refine")
    data, model = d / "train.csv", d / "model.ptk"
    assert main(["excite", "--out", str(data), "--count", "4", "--duration", "1", "--seed", "1"]) == 0
    args = ["train", "--data", str(data), "--out", str(model), "--epochs", "2", "--threads", "1", "--no-progress"]
    assert main(args) == 0
    return d, data, model


def test_refine_runs_rounds_and_writes_the_last_model(trained, capsys):
    d, data, model = trained
    capsys.readouterr()
    out = d / "refined.ptk"
    argv = ["refine", "--model", str(model), "--data", str(data), "--out", str(out), "--rounds", "2"]
    assert main([*argv, "--count", "2", "--duration", "1", "--epochs", "1", "--no-progress"]) == 0
    printed = capsys.readouterr().out
    rows = [line for line in printed.splitlines() if line.startswith("| ") and not line.startswith("| round")]
    assert [r.split("|")[1].strip() for r in rows] == ["0", "1", "2"]
    assert [r.split("|")[2].strip() for r in rows] == ["(given)", "6", "8"]  # 4 recordings, then 2 more per round
    assert "sine 50 rad/s true" in printed and f"wrote {out}" in printed
    refined = load_model(out)
    assert refined.meta["recordings"] == 8


def test_refine_refuses_a_plant_of_another_rate(trained, tmp_path, capsys):
    d, data, model = trained
    argv = ["refine", "--model", str(model), "--data", str(data), "--out", str(tmp_path / "r.ptk")]
    assert main([*argv, "--set", "sampling.rate_hz=5000"]) == 2
    assert "was trained at 10000 Hz but the --plant runs at 5000 Hz" in capsys.readouterr().err
    assert not (tmp_path / "r.ptk").exists()
