"""``piezotrack characterize`` as a user runs it: a multisine recorded with ``simulate``, then ``--data``."""

import json
import math

import numpy as np
import pytest

from piezotrack.cli import main
from piezotrack.experiments import feasibility as fz
from piezotrack.io import read_trajectory, write_trajectories, write_trajectory
from piezotrack.trajectory import Trajectory


def _record(d, name: str, *extra: str) -> str:
    """Write characterize's multisine, play it on the default twin with ``simulate``; the recording's path."""
    assert main(["characterize", "--write-multisine", str(d / f"{name}.csv"), *extra]) == 0
    assert main(["simulate", "--reference", str(d / f"{name}.csv"), "--out", str(d / f"{name}_rec.csv")]) == 0
    return str(d / f"{name}_rec.csv")


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("characterize")


def test_data_gives_the_bandwidth_feasibility_finds_on_the_plant(folder, capsys):
    recording = _record(folder, "ms")
    out = folder / "bode"
    capsys.readouterr()
    assert main(["characterize", "--data", recording, "--out", str(out), "--no-progress"]) == 0
    printed = capsys.readouterr().out
    record = json.loads((out / "bode.json").read_text(encoding="utf-8"))
    from_data = record["closed_loop"]["bandwidth_hz"]
    on_plant = fz.run_feasibility(seed=0, n_repeats=2, omegas_rad_s=(50.0,), repeat_duration_s=0.5).frequency
    assert from_data == pytest.approx(on_plant.bandwidth_hz, rel=0.05)  # measured: 39.44 against 39.16 Hz (+0.7 %)
    assert record["closed_loop"]["method"] == "h1" and record["closed_loop"]["coherent_band_hz"] == [2.0, 150.0]
    assert f"-3 dB bandwidth {from_data:.1f} Hz" in printed and str(out / "bode.png") in printed
    assert (out / "bode.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    table = (out / "bode.md").read_text(encoding="utf-8")
    assert f"| closed loop | reference -> actual | h1 | {from_data:.1f} Hz |" in table
    assert "piezotrack characterize --data" in table
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]


def test_an_excitation_up_to_20_hz_cannot_tell_the_bandwidth(folder, capsys):
    recording = _record(folder, "slow", "--max-frequency", "20")
    capsys.readouterr()
    assert main(["characterize", "--data", recording, "--out", str(folder / "slow_bode"), "--no-progress"]) == 0
    printed = capsys.readouterr().out
    closed = json.loads((folder / "slow_bode" / "bode.json").read_text(encoding="utf-8"))["closed_loop"]
    assert closed["bandwidth_hz"] is None and "not reached within the coherent band" in closed["bandwidth"]
    assert "not reached" in printed and "up to 20 Hz" in printed
    above = [p for p in closed["points"] if p["frequency_hz"] > 21]
    assert above and not any(p["coherent"] for p in above)
    assert np.median([p["coherence"] for p in above]) < 0.5  # low coherence shows where nothing was excited


def _fails(argv, capsys, *needles):
    assert main(argv) == 2
    err = capsys.readouterr().err
    for needle in needles:
        assert needle in err, err
    return err


def test_bad_input_is_refused_clearly(folder, capsys):
    t = np.arange(3000) * 1e-4
    short = Trajectory(1e-4, {"reference": 30 + np.sin(2 * np.pi * 10 * t), "actual": 30 + np.sin(20 * np.pi * t)})
    write_trajectory(folder / "short.csv", short)
    write_trajectory(folder / "flat.csv", Trajectory(1e-4, {"reference": np.full(9000, 30.0), "actual": np.ones(9000)}))
    write_trajectories(folder / "two.csv", [Trajectory(1e-4, short.signals, name=n) for n in ("a", "b")])
    out = str(folder / "bad")
    _fails(["characterize", "--data", str(folder / "short.csv"), "--out", out], capsys, "too short", "0.3 s")
    _fails(["characterize", "--data", str(folder / "flat.csv"), "--out", out], capsys, "does not move", "excitation")
    _fails(["characterize", "--data", str(folder / "two.csv"), "--out", out], capsys, "2 trajectories", "--trajectory")
    _fails(["characterize", "--out", out], capsys, "give --data REC", "--plant")
    _fails(["characterize", "--data", str(folder / "flat.csv"), "--plant", "reference", "--out", out], capsys, "one of")
    _fails(["characterize", "--data", str(folder / "flat.csv")], capsys, "--out DIR")
    _fails(["characterize", "--data", str(folder / "none.csv"), "--out", out], capsys, "no such file")
    _fails(["characterize", "--plant", "reference", "--out", out, "--max-frequency", "3"], capsys, "leaves 1")
    with pytest.raises(SystemExit):
        main(["characterize", "--data", str(folder / "flat.csv"), "--out", out, "--min-coherence", "2"])
    assert "between 0 and 1" in capsys.readouterr().err
    assert not (folder / "bad").exists()


def test_the_plant_is_characterised_with_coherence(folder, capsys):
    out = folder / "plant_bode"
    assert main(["characterize", "--plant", "reference", "--out", str(out), "--no-progress"]) == 0
    closed = json.loads((out / "bode.json").read_text(encoding="utf-8"))["closed_loop"]
    assert closed["method"] == "multisine" and len(closed["points"]) == 18
    assert all(p["coherence"] > 0.99 for p in closed["points"])
    assert 30 < closed["bandwidth_hz"] < 50 and math.isfinite(closed["points"][-1]["phase_deg"])
    assert "the twin (reference), seed 0" in (out / "bode.md").read_text(encoding="utf-8")
    assert read_trajectory(folder / "ms.csv").n == 45000  # the written multisine: a faded-in period and 8 more
