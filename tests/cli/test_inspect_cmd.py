"""``piezotrack inspect`` and the read options every file-reading command shares."""

from __future__ import annotations

import json
import subprocess
import sys

import h5py
import numpy as np
import pytest

from piezotrack.cli import build_parser, main
from piezotrack.cli.options import read_options
from piezotrack.io import ReadOptions, write_trajectories
from piezotrack.io.inspect import inspect_file
from piezotrack.trajectory import Trajectory


def inspect(capsys, *argv):
    rc = main(["inspect", *argv])
    captured = capsys.readouterr()
    return rc, captured.out, captured.err


@pytest.fixture
def lab_file(tmp_path):
    """';' and decimal commas, an index column, time in ms, position in mm, a text column."""
    n = 50
    lines = ["idx;t_ms;pos_mm;ref_mm;status"]
    for k in range(n):
        t = k * 0.2  # ms: 5 kHz
        y = 0.010 + 0.005 * float(np.sin(k / 5))
        lines.append(f"{k};{t!r};{y!r};{y!r};ok".replace(".", ","))
    path = tmp_path / "scope.csv"
    path.write_text("\n".join(lines) + "\n")
    return path


LAB = ["--map", "t_ms=time_ms,pos_mm=actual_mm,ref_mm=reference_mm", "--ignore", "idx"]


def test_report_of_a_lab_export(capsys, lab_file):
    rc, out, err = inspect(capsys, str(lab_file), *LAB)
    assert rc == 0, err
    assert "delimiter ';', decimal comma" in out
    assert "t_ms" in out and "time  [ms, converted to s]" in out
    assert "pos_mm  -> actual_um" in out and "[mm, converted to um]" in out
    assert "idx     -> -              ignored (as asked)" in out
    assert "status  -> -              ignored (not numeric)" in out
    assert "5000 Hz" in out and "50 samples" in out
    line = next(x for x in out.splitlines() if x.strip().startswith("actual "))
    lo, hi = float(line.split()[2]), float(line.split()[3])
    assert 5.0 <= lo < hi <= 15.0  # um, after conversion from mm
    assert "train                 yes" in out
    assert "compensate            no (needs desired_um)" in out
    assert "identify (open loop)  no (needs voltage_V)" in out


def test_report_object(lab_file):
    args = build_parser(["piezotrack.cli.inspect_cmd"]).parse_args(["inspect", str(lab_file), *LAB])
    report = inspect_file(lab_file, read_options(args))
    assert report.rate_hz == pytest.approx(5000, rel=1e-9)
    assert report.jitter < 1e-6
    assert report.duration_s == pytest.approx(49 * 2e-4)
    assert [s.signal for s in report.signals] == ["actual", "reference"]
    assert [(t.name, t.n) for t in report.trajectories] == [("scope", 50)]
    assert not report.problems
    assert {c.command: c.usable for c in report.commands}["train"]


def test_problems_are_reported_not_raised(tmp_path, capsys):
    path = tmp_path / "gaps.csv"
    path.write_text("time_s,actual_um,voltage_V\n0,1,1\n0.001,nan,2\n0.002,3,3\n0.0045,4,4\n")
    rc, out, _ = inspect(capsys, str(path))
    assert rc == 0
    assert "problems" in out and "data row 2 (line 3)" in out and "not finite" in out
    line = next(x for x in out.splitlines() if x.strip().startswith("actual "))
    assert line.split()[-1] == "1"  # one NaN
    assert "identify (open loop)  no (see problems)" in out
    report = inspect_file(path)
    assert report.jitter == pytest.approx(1.5)  # a 2.5 ms step against a 1 ms median


def test_hdf5_groups_and_rate(tmp_path, capsys):
    path = tmp_path / "runs.h5"
    with h5py.File(path, "w") as f:
        for name, n in (("sine", 30), ("step", 20)):
            f[f"{name}/reference_um"] = np.linspace(0, 10, n)
            f[f"{name}/actual_um"] = np.linspace(0, 10, n)
            f[f"{name}/voltage_V"] = np.linspace(0, 50, n)
    rc, out, err = inspect(capsys, str(path), "--rate", "10000")
    assert rc == 0, err
    assert "one trajectory per group (2 groups)" in out
    assert "'sine': 30 samples" in out and "'step': 20 samples" in out
    assert "time from rate_hz 10000 Hz" in out
    assert "identify (open loop)  yes" in out


def test_errors_exit_2(tmp_path, capsys):
    path = tmp_path / "raw.csv"
    path.write_text("1,2\n3,4\n")
    rc, _, err = inspect(capsys, str(path))
    assert rc == 2 and "columns=(" in err and str(path) in err
    assert "on the command line: --columns time_s,actual_um" in err
    rc, _, err = inspect(capsys, str(tmp_path))
    assert rc == 2 and "is a folder" in err


def test_inspect_does_not_import_torch(lab_file):
    code = (
        "import sys; from piezotrack.cli import main; "
        f"rc = main(['inspect', {str(lab_file)!r}, *{LAB!r}]); "
        "print('TORCH' if 'torch' in sys.modules else 'NO-TORCH', rc)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip().splitlines()[-1] == "NO-TORCH 0"


@pytest.mark.parametrize(
    "argv",
    [
        ["train", "--data", "x.csv", "--out", "m.ptk"],
        ["compensate", "--model", "m.ptk", "--desired", "x.csv", "--out", "y.csv"],
        ["evaluate", "--desired", "x.csv", "--actual", "y.csv"],
        ["simulate", "--reference", "x.csv", "--out", "y.csv"],
        ["inspect", "x.csv"],
    ],
)
def test_every_reading_command_takes_the_read_options(argv):
    extra = [
        "--columns",
        "i,time_s,actual_um",
        "--ignore",
        "i",
        "--delimiter",
        "tab",
        "--decimal",
        ",",
        "--time-unit",
        "ms",
        "--rate",
        "5000",
        "--units",
        "actual=mm",
        "--map",
        "a=desired_um",
    ]
    args = build_parser([f"piezotrack.cli.{argv[0]}_cmd"]).parse_args([*argv, *extra])
    assert read_options(args) == ReadOptions(
        mapping={"a": "desired_um"},
        columns="i,time_s,actual_um",
        ignore="i",
        delimiter="\t",
        decimal=",",
        time_unit="ms",
        rate_hz=5000.0,
        units={"actual": "mm"},
    )


def test_evaluate_reads_a_lab_export(tmp_path, capsys):
    n = 200
    t = np.arange(n) * 1e-3
    desired = 20 + 10 * np.sin(t * 30)
    actual = desired + 0.1 * np.cos(t * 50)
    plain = tmp_path / "plain.csv"
    write_trajectories(plain, [Trajectory(1e-3, {"desired": desired, "actual": actual})])
    lab = tmp_path / "lab.txt"
    rows = [
        f"{k}\t{d / 1e3!r}\t{a / 1e3!r}".replace(".", ",")
        for k, (d, a) in enumerate(zip(desired.tolist(), actual.tolist(), strict=True))
    ]
    lab.write_text("\n".join(rows) + "\n")
    assert main(["evaluate", "--desired", str(plain), "--actual", str(plain), "--json"]) == 0
    expect = json.loads(capsys.readouterr().out)
    assert (
        main(
            [
                "evaluate",
                "--desired",
                str(lab),
                "--actual",
                str(lab),
                "--json",
                "--columns",
                "k,desired_um,actual_um",
                "--ignore",
                "k",
                "--rate",
                "1000",
                "--units",
                "desired=mm,actual=mm",
            ]
        )
        == 0
    )
    got = json.loads(capsys.readouterr().out)
    assert got == pytest.approx(expect, rel=1e-9)


def test_unused_options_are_shown(tmp_path, capsys):
    path = tmp_path / "a.npz"
    np.savez(path, time_s=np.arange(3) * 1e-3, actual_um=np.ones(3))
    rc, out, _ = inspect(capsys, str(path), "--columns", "a,b", "--units", "voltage=mV")
    assert rc == 0
    assert "columns: for delimited text files only; not used here" in out
    assert "--columns" not in out
    assert "units: voltage=mV given, but the file has no voltage" in out
