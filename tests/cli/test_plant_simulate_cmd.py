"""``piezotrack plant show`` and ``piezotrack simulate`` through the CLI's main."""

import sys

import numpy as np
import pytest

from piezotrack.cli import main
from piezotrack.io import read_trajectories, read_trajectory, write_trajectories
from piezotrack.trajectory import Trajectory
from piezotrack.twin import PlantConfig, TwinPlant
from piezotrack.twin.config import from_dict

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

DT = 1e-4


def _sine(n=1500, f=7.0, t0=0.0, name="sine"):
    t = np.arange(n) * DT
    return Trajectory(DT, {"reference": 30 + 12 * np.sin(2 * np.pi * f * t)}, t0=t0, name=name)


@pytest.fixture
def ref_file(tmp_path):
    path = tmp_path / "ref.csv"
    write_trajectories(path, [_sine(t0=0.5)])
    return path


@pytest.fixture
def plant_file(tmp_path):
    path = tmp_path / "rig.toml"
    path.write_text("[controller]\nkp_V_per_um = 0.2\n\n[sensor]\nnoise_rms_um = 0.02\n")
    return path


def _run(*argv):
    return main([str(a) for a in argv])


# --------------------------------------------------------------------------- plant show


def test_plant_show_prints_the_default_as_toml(capsys):
    assert _run("plant", "show") == 0
    out = capsys.readouterr().out
    assert from_dict(tomllib.loads(out)) == PlantConfig()
    assert "[µm/V]" in out and "[Hz]" in out


def test_plant_show_with_an_override_file(capsys, plant_file):
    assert _run("plant", "show", "--plant", plant_file) == 0
    config = from_dict(tomllib.loads(capsys.readouterr().out))
    assert config.controller.kp_V_per_um == 0.2
    assert config.sensor.noise_rms_um == 0.02
    assert config.hysteresis == PlantConfig().hysteresis


def test_plant_show_bad_file_exits_2_naming_the_key(capsys, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[mechanics]\nstiffness_N_per_um = -1\n")
    assert _run("plant", "show", "--plant", bad) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "mechanics.stiffness_N_per_um" in err
    assert _run("plant", "show", "--plant", tmp_path / "missing.toml") == 2
    assert "no such file" in capsys.readouterr().err


# --------------------------------------------------------------------------- simulate


def test_simulate_round_trip(tmp_path, ref_file):
    out = tmp_path / "out.csv"
    assert _run("simulate", "--reference", ref_file, "--out", out, "--seed", 3) == 0
    header = out.read_text().splitlines()[0]
    assert header == "time_s,reference_um,actual_um,true_um,voltage_V"
    got = read_trajectory(out, expected_rate_hz=1e4)
    ref = _sine()
    assert got.t0 == pytest.approx(0.5) and got.n == ref.n
    np.testing.assert_allclose(got["reference"], ref["reference"], rtol=0, atol=1e-12)
    # the same as the library call
    plant = TwinPlant()
    plant.reset(seed=3)
    direct = plant.run(ref["reference"])
    for signal in ("actual", "true", "voltage"):
        np.testing.assert_array_equal(got[signal], direct[signal])
    assert np.abs(got["actual"] - got["reference"]).max() < 3.0  # it tracks (3.5 ms lag)


def test_simulate_repeat_names_the_runs(tmp_path, ref_file):
    out = tmp_path / "rep.npz"
    assert _run("simulate", "--reference", ref_file, "--out", out, "--repeat", 3) == 0
    runs = read_trajectories(out)
    assert [r.name for r in runs] == ["ref-r0", "ref-r1", "ref-r2"]
    for r in runs[1:]:
        np.testing.assert_array_equal(r["reference"], runs[0]["reference"])
        assert not np.array_equal(r["actual"], runs[0]["actual"])  # fresh noise per run


def test_simulate_several_trajectories_keep_their_ids(tmp_path):
    src = tmp_path / "two.csv"
    write_trajectories(src, [_sine(name="slow", f=3.0), _sine(n=800, name="fast", f=20.0)])
    out = tmp_path / "two_out.csv"
    assert _run("simulate", "--reference", src, "--out", out) == 0
    runs = read_trajectories(out)
    assert [(r.name, r.n) for r in runs] == [("slow", 1500), ("fast", 800)]


def test_simulate_with_a_plant_file(tmp_path, ref_file, plant_file):
    out = tmp_path / "rig.csv"
    assert _run("simulate", "--reference", ref_file, "--out", out, "--plant", plant_file) == 0
    got = read_trajectory(out)
    noise = got["actual"] - got["true"]
    assert np.sqrt(np.mean(noise**2)) == pytest.approx(0.02, rel=0.15)


def test_simulate_warns_when_the_voltage_sits_at_a_limit(tmp_path, ref_file, caplog):
    capped = tmp_path / "capped.toml"
    capped.write_text("[amplifier]\nv_max = 80.0\n")  # the 42 um top of the sine needs more
    out = tmp_path / "capped.csv"
    with caplog.at_level("WARNING", logger="piezotrack"):
        assert _run("simulate", "--reference", ref_file, "--out", out, "--plant", capped) == 0
    got = read_trajectory(out)
    share = np.mean(got["voltage"] >= 80.0 - 1e-6)
    assert share > 0.05
    expected = f"the commanded voltage sat at the loop's limit (-30 or 80 V) for {100 * share:.0f}% of the run"
    assert expected in caplog.text
    caplog.clear()
    with caplog.at_level("WARNING", logger="piezotrack"):
        assert _run("simulate", "--reference", ref_file, "--out", tmp_path / "free.csv") == 0
    assert "limit" not in caplog.text


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("time_s,reference_um\n0,30\n0.0001,nan\n0.0002,30\n", "reference_um, data row 2"),
        ("time_s,reference_um\n0,30\n0.001,30\n0.002,30\n", "10000 Hz is expected"),
        ("time_s,desired_um\n0,30\n0.0001,30\n0.0002,30\n", "missing required column(s)"),
        ("time_s,reference_um\n0,30\n0.0001,90\n0.0002,30\n", "outside the stroke"),
    ],
)
def test_simulate_bad_file_exits_2_with_the_message(tmp_path, capsys, text, expected):
    src = tmp_path / "bad.csv"
    src.write_text(text)
    out = tmp_path / "never.csv"
    assert _run("simulate", "--reference", src, "--out", out) == 2
    err = capsys.readouterr().err
    lines = err.splitlines()
    assert lines[0].startswith("piezotrack simulate: error:") and err.endswith("\n")
    # one line, or one and the flags that would fix it (--resample for a file at another rate)
    assert len(lines) == 1 or (len(lines) == 2 and lines[1].startswith("piezotrack simulate: on the command line:"))
    assert expected in err and "bad.csv" in err
    assert not out.exists()


def test_simulate_bad_output_name_exits_2(tmp_path, capsys, ref_file):
    assert _run("simulate", "--reference", ref_file, "--out", tmp_path / "o.txt") == 2
    assert "unsupported file type '.txt'" in capsys.readouterr().err
    assert _run("simulate", "--reference", tmp_path / "none.csv", "--out", tmp_path / "o.csv") == 2


def test_simulate_help_names_the_columns_it_writes_and_the_twin_rate(capsys, tmp_path, ref_file):
    out_file = tmp_path / "o.csv"
    assert _run("simulate", "--reference", ref_file, "--out", out_file) == 0
    written = out_file.read_text().splitlines()[0].split(",")
    capsys.readouterr()
    with pytest.raises(SystemExit) as done:
        main(["simulate", "--help"])
    assert done.value.code == 0
    text = capsys.readouterr().out
    assert [c for c in written if c not in text] == []
    assert f"{PlantConfig().sampling.rate_hz / 1e3:g} kHz" in text


@pytest.mark.parametrize("command", [["plant", "show"], ["plant"]])
def test_plant_help_exits_0_and_names_the_file_format(capsys, command):
    with pytest.raises(SystemExit) as done:
        main([*command, "--help"])
    assert done.value.code == 0
    assert "TOML" in capsys.readouterr().out
