"""``piezotrack evaluate`` through :func:`piezotrack.cli.main`, on hand-made files."""

import json
import math

import numpy as np
import pytest

from piezotrack.analysis.metrics import tracking_errors
from piezotrack.cli import main
from piezotrack.io import write_trajectories
from piezotrack.trajectory import Trajectory

DT = 1e-3


@pytest.fixture
def signals():
    """A sine from 0 to 60 um tracked with a lag, a settling transient and noise."""
    t = np.arange(400) * DT
    desired = 30.0 + 30.0 * np.sin(2 * np.pi * 5 * t)
    rng = np.random.default_rng(0)
    actual = 30.0 + 29.8 * np.sin(2 * np.pi * 5 * (t - 2e-4)) + rng.normal(0, 0.05, t.size)
    actual[:50] += 4.0 * np.exp(-t[:50] / 0.01)  # settles within 0.05 s
    true = actual - 0.02
    return {"desired": desired, "actual": actual, "true": true}


def write(path, *trajs):
    write_trajectories(path, list(trajs))
    return str(path)


def evaluate(capsys, *argv):
    rc = main(["evaluate", *argv])
    captured = capsys.readouterr()
    return rc, captured.out, captured.err


def test_json_matches_tracking_errors(tmp_path, capsys, signals):
    path = write(tmp_path / "run.csv", Trajectory(DT, signals))
    rc, out, _ = evaluate(capsys, "--desired", path, "--actual", path, "--json")
    assert rc == 0
    got = json.loads(out)
    assert list(got) == ["emax_um", "erms_um", "eaver_percent"]
    expected = tracking_errors(signals["desired"], signals["actual"]).as_dict()
    assert got == pytest.approx(expected, rel=1e-12)


def test_table_shows_the_same_numbers(tmp_path, capsys, signals):
    path = write(tmp_path / "run.csv", Trajectory(DT, signals, name="sine"))
    rc, out, _ = evaluate(capsys, "--desired", path, "--actual", path)
    assert rc == 0
    e = tracking_errors(signals["desired"], signals["actual"])
    row = out.splitlines()[1].split()
    assert row[0] == "run"  # a file without ids: its stem
    assert [float(v) for v in row[1:4]] == pytest.approx([e.emax_um, e.erms_um, e.eaver_percent], rel=1e-3)
    assert int(row[4]) == e.n == 400


def test_separate_files_skip_and_true(tmp_path, capsys, signals):
    desired = write(tmp_path / "desired.npz", Trajectory(DT, {"desired": signals["desired"]}))
    recorded = {k: signals[k] for k in ("actual", "true")}
    actual = write(tmp_path / "actual.csv", Trajectory(DT, recorded))
    for extra, signal, skip in ((["--skip", "0.05"], "actual", 0.05), (["--true"], "true", 0.0)):
        rc, out, _ = evaluate(capsys, "--desired", desired, "--actual", actual, "--json", *extra)
        assert rc == 0
        expected = tracking_errors(signals["desired"], signals[signal], dt=DT, skip_s=skip)
        assert json.loads(out) == pytest.approx(expected.as_dict(), rel=1e-12)
    # The skip leaves out the settling transient, so it changes the figures.
    unskipped = tracking_errors(signals["desired"], signals["actual"])
    assert unskipped.emax_um > 2 * tracking_errors(signals["desired"], signals["actual"], dt=DT, skip_s=0.05).emax_um


def test_several_trajectories_one_object_per_id(tmp_path, capsys, signals):
    d, a = signals["desired"], signals["actual"]
    desired = write(
        tmp_path / "desired.csv",
        Trajectory(DT, {"desired": d}, name="slow"),
        Trajectory(DT, {"desired": d[::-1]}, name="fast"),
    )
    actual = write(  # the same ids in another order
        tmp_path / "actual.csv",
        Trajectory(DT, {"actual": a[::-1] + 0.3}, name="fast"),
        Trajectory(DT, {"actual": a}, name="slow"),
    )
    rc, out, _ = evaluate(capsys, "--desired", desired, "--actual", actual, "--json")
    assert rc == 0
    rows = [json.loads(line) for line in out.splitlines()]
    assert [r.pop("trajectory") for r in rows] == ["slow", "fast"]
    assert rows[0] == pytest.approx(tracking_errors(d, a).as_dict(), rel=1e-12)
    assert rows[1] == pytest.approx(tracking_errors(d[::-1], a[::-1] + 0.3).as_dict(), rel=1e-12)
    rc, out, _ = evaluate(capsys, "--desired", desired, "--actual", actual)
    assert [line.split()[0] for line in out.splitlines()[1:3]] == ["slow", "fast"]


def test_one_desired_against_repeated_runs(tmp_path, capsys, signals):
    d, a = signals["desired"], signals["actual"]
    desired = write(tmp_path / "desired.csv", Trajectory(DT, {"desired": d}))
    actual = write(tmp_path / "runs.csv", *(Trajectory(DT, {"actual": a + k}, name=f"rep{k}") for k in range(3)))
    rc, out, _ = evaluate(capsys, "--desired", desired, "--actual", actual, "--json")
    assert rc == 0
    rows = [json.loads(line) for line in out.splitlines()]
    assert [r["trajectory"] for r in rows] == ["rep0", "rep1", "rep2"]
    assert rows[2]["erms_um"] == pytest.approx(tracking_errors(d, a + 2).erms_um, rel=1e-12)


def test_no_relative_samples_gives_json_null(tmp_path, capsys):
    path = write(tmp_path / "zero.csv", Trajectory(DT, {"desired": np.zeros(5), "actual": np.full(5, 0.2)}))
    rc, out, _ = evaluate(capsys, "--desired", path, "--actual", path, "--json")
    assert rc == 0
    got = json.loads(out)
    assert got["eaver_percent"] is None and math.isclose(got["emax_um"], 0.2)


def test_mismatched_lengths_exit_2(tmp_path, capsys, signals):
    desired = write(tmp_path / "d.csv", Trajectory(DT, {"desired": signals["desired"]}))
    actual = write(tmp_path / "a.csv", Trajectory(DT, {"actual": signals["actual"][:-10]}))
    rc, out, err = evaluate(capsys, "--desired", desired, "--actual", actual)
    assert rc == 2 and out == ""
    assert f"desired_um in {desired} has 400 samples but actual_um in {actual} has 390" in err


def test_mismatched_rates_exit_2(tmp_path, capsys, signals):
    desired = write(tmp_path / "d.csv", Trajectory(DT, {"desired": signals["desired"]}))
    actual = write(tmp_path / "a.csv", Trajectory(2 * DT, {"actual": signals["actual"]}))
    rc, _, err = evaluate(capsys, "--desired", desired, "--actual", actual, "--json")
    assert rc == 2
    expected = f"desired_um in {desired} is sampled at 1000 Hz but actual_um in {actual} at 500 Hz"
    assert expected in err


@pytest.mark.parametrize(
    ("columns", "flags", "missing"),
    [(("desired",), [], "actual_um"), (("actual",), [], "desired_um"), (("desired", "actual"), ["--true"], "true_um")],
)
def test_missing_column_exit_2_naming_it_and_the_file(tmp_path, capsys, signals, columns, flags, missing):
    path = write(tmp_path / "run.csv", Trajectory(DT, {c: signals[c] for c in columns}))
    rc, out, err = evaluate(capsys, "--desired", path, "--actual", path, *flags)
    assert rc == 2 and out == ""
    assert path in err and f"missing required column(s) {missing}" in err


def test_differing_ids_exit_2(tmp_path, capsys, signals):
    d = signals["desired"]
    desired = write(tmp_path / "d.csv", *(Trajectory(DT, {"desired": d}, name=n) for n in "ab"))
    actual = write(tmp_path / "a.csv", *(Trajectory(DT, {"actual": d}, name=n) for n in "ac"))
    rc, _, err = evaluate(capsys, "--desired", desired, "--actual", actual)
    assert rc == 2
    assert f"{actual} lacks trajectory id(s) b" in err
    assert f"{desired} lacks trajectory id(s) c" in err


def test_missing_file_and_too_long_skip_exit_2(tmp_path, capsys, signals):
    path = write(tmp_path / "run.csv", Trajectory(DT, signals))
    rc, _, err = evaluate(capsys, "--desired", str(tmp_path / "nope.csv"), "--actual", path)
    assert rc == 2 and "--desired" in err and "nope.csv: no such file" in err
    rc, _, err = evaluate(capsys, "--desired", path, "--actual", path, "--skip", "1")
    assert rc == 2 and "leaves nothing" in err


def test_negative_skip_is_a_usage_error(tmp_path, capsys, signals):
    path = write(tmp_path / "run.csv", Trajectory(DT, signals))
    with pytest.raises(SystemExit) as exit_:
        main(["evaluate", "--desired", path, "--actual", path, "--skip", "-0.1"])
    assert exit_.value.code == 2
    assert "--skip" in capsys.readouterr().err


def _lab_file(path, desired_mm, dt=DT):
    """A lab-style desired trajectory: headerless ';'-separated text, time in ms, position in mm."""
    t_ms = np.arange(desired_mm.size) * dt * 1e3
    path.write_text("\n".join(f"{t:.6f};{y:.9f}" for t, y in zip(t_ms, desired_mm, strict=True)) + "\n")
    return str(path)


def test_per_file_read_options_score_a_lab_file_against_our_output(tmp_path, capsys, signals):
    """--desired-* options read the lab file only; the recording stays in piezotrack's own layout."""
    lab = _lab_file(tmp_path / "lab.txt", signals["desired"] / 1e3)
    ours = write(tmp_path / "run.csv", Trajectory(DT, {k: signals[k] for k in ("actual", "true")}))
    rc, out, err = evaluate(
        capsys,
        "--desired",
        lab,
        "--desired-columns",
        "time_ms,desired_mm",
        "--desired-delimiter",
        ";",
        "--actual",
        ours,
        "--json",
    )
    assert rc == 0, err
    expected = tracking_errors(signals["desired"], signals["actual"], dt=DT)
    assert json.loads(out) == pytest.approx(expected.as_dict(), rel=1e-6)
    # The same options given to both files (the old way) cannot read our own CSV as the lab's layout.
    rc, out, err = evaluate(
        capsys, "--desired", lab, "--columns", "time_ms,desired_mm", "--delimiter", ";", "--actual", ours
    )
    assert rc == 2 and out == ""


def test_a_per_file_option_replaces_the_shared_one_for_that_file(tmp_path, capsys, signals):
    """A shared --map that names the desired file's columns fails on the recording; --actual-map replaces it there."""
    desired = tmp_path / "d.csv"
    desired.write_text("t,yd\n" + "\n".join(f"{k * DT:.6f},{d:.9f}" for k, d in enumerate(signals["desired"])) + "\n")
    actual = write(tmp_path / "a.csv", Trajectory(DT, {"actual": signals["actual"]}))
    shared = ("--desired", str(desired), "--actual", actual, "--json", "--map", "t=time_s,yd=desired_um")
    rc, out, err = evaluate(capsys, *shared)
    assert rc == 2 and "names 't'" in err and actual in err
    rc, out, err = evaluate(capsys, *shared, "--actual-map", "time_s=time_s")
    assert rc == 0, err
    expected = tracking_errors(signals["desired"], signals["actual"], dt=DT)
    assert json.loads(out) == pytest.approx(expected.as_dict(), rel=1e-6)


def test_one_file_read_two_ways(tmp_path, capsys, signals):
    """--desired and --actual may name one file read with different options (two column mappings)."""
    path = tmp_path / "both.csv"
    path.write_text(
        "t,yd,y\n"
        + "\n".join(
            f"{k * DT:.6f},{d:.9f},{a:.9f}"
            for k, (d, a) in enumerate(zip(signals["desired"], signals["actual"], strict=True))
        )
        + "\n"
    )
    rc, out, err = evaluate(
        capsys,
        "--desired",
        str(path),
        "--actual",
        str(path),
        "--json",
        "--desired-map",
        "t=time_s,yd=desired_um",
        "--desired-ignore",
        "y",
        "--actual-map",
        "t=time_s,y=actual_um",
        "--actual-ignore",
        "yd",
    )
    assert rc == 0, err
    expected = tracking_errors(signals["desired"], signals["actual"], dt=DT)
    assert json.loads(out) == pytest.approx(expected.as_dict(), rel=1e-6)


def test_every_read_option_has_a_per_file_form():
    from piezotrack.cli import evaluate_cmd

    flags = [a.option_strings[0] for a in evaluate_cmd._read_actions()]
    assert "--map" in flags and "--units" in flags
    import argparse

    parser = argparse.ArgumentParser()
    evaluate_cmd.register(parser.add_subparsers())
    text = parser._subparsers._group_actions[0].choices["evaluate"].format_help()
    for role in evaluate_cmd.FILES:
        for flag in flags:
            assert f"--{role}-{flag[2:]}" in text
