"""Tests of piezotrack.io.files: CSV, .mat (v5, v7.3) and .npz trajectory files."""

from __future__ import annotations

import time

import h5py
import numpy as np
import pytest
import scipy.io

import piezotrack.io as pio
from piezotrack.errors import ConfigError, DataError
from piezotrack.io import parse_mapping, read_trajectories, read_trajectory, write_trajectories, write_trajectory
from piezotrack.trajectory import Trajectory

DT = 1e-4  # s, 10 kHz


@pytest.fixture
def rng():
    return np.random.default_rng(1234)


@pytest.fixture
def traj(rng):
    """One trajectory with awkward float64 values (full mantissas, tiny, huge, -0.0).

    The tiny and huge ones go in a signal without a unit: a position of 1.8e308 um is
    refused on reading as implausible (tests/hardening/test_units_io.py).
    """
    n = 200
    actual = rng.standard_normal(n) * 10.0
    actual[:2] = [-0.0, 1 / 3]
    extra = rng.standard_normal(n)
    extra[:4] = [-0.0, 5e-324, 1.7976931348623157e308, 1 / 3]
    return Trajectory(
        DT,
        {
            "voltage": rng.uniform(-10, 120, n),
            "actual": actual,
            "reference": rng.standard_normal(n),
            "desired": np.sin(np.arange(n) * 0.1),
            "true": rng.standard_normal(n),
            "feedforward": rng.standard_normal(n),
            "extra": extra,
        },
        t0=0.25,
        name="ignored-for-single",
    )


@pytest.fixture
def trajs(rng):
    """Three trajectories of different lengths and start times with string names."""
    out = []
    for k, (name, n) in enumerate([("step", 50), ("sine, 10 Hz", 80), ("7", 30)]):
        out.append(
            Trajectory(
                DT, {"reference": rng.standard_normal(n), "actual": rng.standard_normal(n)}, t0=0.1 * k, name=name
            )
        )
    return out


def write_text(path, text):
    path.write_text(text, encoding="utf-8")
    return path


def assert_same(a: Trajectory, b: Trajectory, *, name=True):
    assert set(a.signals) == set(b.signals)
    for key in a.signals:
        # bit for bit: compare the raw bytes, which also tells -0.0 from 0.0
        assert a[key].tobytes() == b[key].tobytes(), key
    assert b.dt == pytest.approx(a.dt, rel=1e-12)
    assert b.t0 == pytest.approx(a.t0, rel=1e-12, abs=1e-12 * a.dt)
    if name:
        assert b.name == a.name


# --------------------------------------------------------------------------- round trips


def test_csv_round_trip_is_bit_exact(tmp_path, traj):
    path = tmp_path / "run.csv"
    write_trajectory(path, traj)
    back = read_trajectory(path)
    assert_same(traj, back, name=False)
    assert back.name == "run"  # single trajectory: no id column, the stem names it
    header = path.read_text().splitlines()[0]
    assert header == ("time_s,desired_um,reference_um,actual_um,true_um,voltage_V,extra,feedforward_V")


def test_csv_is_compact(tmp_path):
    tr = Trajectory(DT, {"actual": np.full(1000, 0.1)})
    path = tmp_path / "c.csv"
    write_trajectory(path, tr)
    lines = path.read_text().splitlines()
    assert lines[1] == "0,0.1"
    assert lines[-1] == "0.0999,0.1"
    assert max(map(len, lines)) <= 20


def test_csv_long_time_axis_stays_uniform(tmp_path):
    # 1000 s at 100 kHz: %.10g would not resolve the step; the writer must add digits
    tr = Trajectory(1e-5, {"actual": np.zeros(3)}, t0=1000.0)
    path = tmp_path / "late.csv"
    write_trajectory(path, tr)
    back = read_trajectory(path, rate_tol=1e-9)
    assert back.dt == pytest.approx(1e-5, rel=1e-9)
    assert back.t0 == 1000.0


def test_npz_round_trip_is_bit_exact(tmp_path, traj):
    path = tmp_path / "run.npz"
    write_trajectory(path, traj)
    back = read_trajectory(path)
    assert_same(traj, back, name=False)
    with np.load(path) as npz:
        assert "trajectory" not in npz.files
        assert npz["voltage_V"].tobytes() == traj["voltage"].tobytes()


@pytest.mark.parametrize("suffix", [".csv", ".npz"])
def test_multiple_trajectories_round_trip(tmp_path, trajs, suffix):
    path = tmp_path / f"many{suffix}"
    write_trajectories(path, trajs)
    back = read_trajectories(path)
    assert [b.name for b in back] == ["step", "sine, 10 Hz", "7"]
    for a, b in zip(trajs, back, strict=True):
        assert_same(a, b)


def test_multiple_trajectories_csv_layout(tmp_path, trajs):
    path = tmp_path / "many.csv"
    write_trajectories(path, trajs)
    lines = path.read_text().splitlines()
    assert lines[0] == "trajectory,time_s,reference_um,actual_um"
    assert lines[1].startswith("step,0,")
    assert lines[51].startswith('"sine, 10 Hz",0.1,')
    assert len(lines) == 1 + 50 + 80 + 30


def test_unnamed_trajectories_get_index_ids(tmp_path, trajs):
    unnamed = [Trajectory(t.dt, t.signals, t0=t.t0) for t in trajs]
    path = tmp_path / "u.csv"
    write_trajectories(path, unnamed)
    assert [t.name for t in read_trajectories(path)] == ["0", "1", "2"]


def test_signals_restricts_and_orders(tmp_path, traj):
    path = tmp_path / "sub.csv"
    write_trajectory(path, traj, signals=["voltage", "actual"])
    assert path.read_text().splitlines()[0] == "time_s,voltage_V,actual_um"
    back = read_trajectory(path)
    assert list(back.signals) == ["voltage", "actual"]
    assert back["voltage"].tobytes() == traj["voltage"].tobytes()


def test_read_csv_with_ids_and_blank_lines(tmp_path):
    path = write_text(
        tmp_path / "ids.csv",
        "\ufefftrajectory, time_s ,actual_um\r\n1,0.0,1\r\n1,0.5,2\r\n\r\n 2 ,0.0,3\r\n2,0.5,4\r\n2,1.0,5\r\n",
    )
    a, b = read_trajectories(path)
    assert (a.name, a.n, a.dt, a["actual"].tolist()) == ("1", 2, 0.5, [1.0, 2.0])
    assert (b.name, b.n, b["actual"].tolist()) == ("2", 3, [3.0, 4.0, 5.0])


def test_fast_and_careful_csv_parsers_agree(tmp_path, trajs):
    # A whitespace-only line makes np.loadtxt give up; the csv-module path must then give
    # the same trajectories as the fast path gives for the clean file.
    clean = tmp_path / "clean.csv"
    write_trajectories(clean, trajs)
    lines = clean.read_text().splitlines(keepends=True)
    odd = write_text(tmp_path / "odd.csv", "".join(lines[:10] + ["   \n"] + lines[10:]))
    fast, careful = read_trajectories(clean), read_trajectories(odd)
    for a, b in zip(fast, careful, strict=True):
        assert_same(a, b)


# --------------------------------------------------------------------------- .mat files


def mat_arrays(n=40, dt=DT):
    t = 0.5 + dt * np.arange(n)
    y = np.cos(np.arange(n) / 7.0)
    r = np.sin(np.arange(n) / 5.0)
    return t, y, r


def test_mat_v5_row_and_column_vectors(tmp_path):
    t, y, r = mat_arrays()
    path = tmp_path / "v5.mat"
    scipy.io.savemat(
        path,
        {
            "time_s": t[:, None],
            "actual_um": y[None, :],
            "reference_um": r,
            "Ts": DT,
            "notes": "a comment",
            "gain": np.eye(3),
        },
    )
    tr = read_trajectory(path, required=("reference", "actual"))
    assert tr.name == "v5"
    assert set(tr.signals) == {"actual", "reference"}  # Ts, notes, gain are ignored
    assert tr["actual"].tobytes() == y.tobytes()
    assert tr.dt == pytest.approx(DT, rel=1e-9) and tr.t0 == 0.5


def test_mat_v5_with_mapping_and_cell_ids(tmp_path):
    t, y, r = mat_arrays(6)
    ids = np.empty((1, 6), dtype=object)
    ids[0, :3], ids[0, 3:] = "up", "down"
    time_two = np.concatenate([t[:3], t[:3]])
    path = tmp_path / "cells.mat"
    scipy.io.savemat(path, {"t": time_two, "y_meas": y, "run": ids})
    up, down = read_trajectories(path, mapping={"t": "time_s", "y_meas": "actual_um", "run": "trajectory"})
    assert (up.name, down.name) == ("up", "down")
    assert down["actual"].tolist() == y[3:].tolist()


def write_mat73(path, variables, *, userblock=True, cell=None):
    """A v7.3 MAT-file the way MATLAB lays one out: HDF5, root datasets, transposed."""
    kwargs = {"userblock_size": 512} if userblock else {}
    with h5py.File(path, "w", **kwargs) as f:
        for name, value in variables.items():
            ds = f.create_dataset(name, data=value)
            ds.attrs["MATLAB_class"] = np.bytes_("double")
        if cell is not None:  # a 1 x n cell array of strings
            name, strings = cell
            refs = f.create_group("#refs#")
            handles = []
            for k, text in enumerate(strings):
                ds = refs.create_dataset(f"s{k}", data=np.array([[ord(c)] for c in text], "u2"))
                ds.attrs["MATLAB_class"] = np.bytes_("char")
                handles.append(ds.ref)
            ds = f.create_dataset(name, data=np.array(handles, dtype=h5py.ref_dtype)[:, None])
            ds.attrs["MATLAB_class"] = np.bytes_("cell")
    if userblock:
        text = b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: Mon Jan  1 2024 HDF5 schema"
        with open(path, "r+b") as f:  # 116 bytes of text, subsystem offset, version 2, 'IM'
            f.write(text.ljust(116) + b" " * 8 + b"\x00\x02IM")


@pytest.mark.parametrize("userblock", [True, False])
def test_mat_v73(tmp_path, userblock):
    t, y, r = mat_arrays()
    path = tmp_path / "v73.mat"
    write_mat73(path, {"time_s": t[None, :], "actual_um": y[:, None], "reference_um": r[None]}, userblock=userblock)
    if userblock:
        with pytest.raises(NotImplementedError):
            scipy.io.loadmat(path)  # the case the reader must hand on to h5py
    tr = read_trajectory(path)
    assert tr["actual"].tobytes() == y.tobytes()
    assert tr["reference"].tobytes() == r.tobytes()
    assert tr.dt == pytest.approx(DT, rel=1e-9)


def test_mat_v73_string_ids_and_numeric_ids(tmp_path):
    t, y, _ = mat_arrays(4)
    tt = np.concatenate([t[:2], t[:2]])
    path = tmp_path / "ids.mat"
    write_mat73(path, {"time_s": tt[None], "actual_um": y[None]}, cell=("trajectory", ["ab", "ab", "cd", "cd"]))
    assert [tr.name for tr in read_trajectories(path)] == ["ab", "cd"]
    path2 = tmp_path / "num.mat"
    write_mat73(path2, {"time_s": tt[None], "actual_um": y[None], "trajectory": np.array([[3.0, 3.0, 1.0, 1.0]])})
    assert [tr.name for tr in read_trajectories(path2)] == ["3", "1"]


# --------------------------------------------------------------------------- mapping


def test_csv_mapping_of_other_names(tmp_path):
    path = write_text(tmp_path / "rig.csv", "t,r,y_meas,temp\n0,1,1.5,20\n0.001,2,2.5,20\n")
    tr = read_trajectory(path, mapping=parse_mapping("t=time_s,y_meas=actual_um,r=reference_um"), expected_rate_hz=1000)
    assert tr["actual"].tolist() == [1.5, 2.5]
    assert tr["reference"].tolist() == [1.0, 2.0]
    assert tr["temp"].tolist() == [20.0, 20.0]  # an unknown column keeps its name


def test_parse_mapping_accepts_spaces_and_empty():
    assert parse_mapping(" t = time_s , y=actual_um ") == {"t": "time_s", "y": "actual_um"}
    assert parse_mapping("") == {}


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("t:time_s", ["t:time_s", "NAME=COLUMN"]),
        ("t=time_s,", ["NAME=COLUMN"]),
        ("=time_s", ["NAME=COLUMN"]),
        ("t=time_s=x", ["NAME=COLUMN"]),
        ("y=actual", ["'actual' is not a known column", "did you mean 'actual_um'"]),
        ("y=position_mm", ["position_mm", "known columns: time_s"]),
        ("t=time_s,t=actual_um", ["'t' twice"]),
        ("a=actual_um,b=actual_um", ["both 'a' and 'b'"]),
    ],
)
def test_parse_mapping_errors(text, words):
    with pytest.raises(ConfigError) as info:
        parse_mapping(text)
    for word in words:
        assert word in str(info.value)


def test_mapping_source_missing_from_file(tmp_path):
    path = write_text(tmp_path / "a.csv", "time_s,actual_um\n0,1\n1,2\n")
    with pytest.raises(DataError, match=r"names 'y'.*found columns: time_s, actual_um"):
        read_trajectory(path, mapping={"y": "actual_um"})


def test_mapping_onto_existing_column(tmp_path):
    path = write_text(tmp_path / "a.csv", "time_s,y,actual_um\n0,1,1\n1,2,2\n")
    with pytest.raises(DataError, match="actual_um appears twice"):
        read_trajectory(path, mapping={"y": "actual_um"})


# --------------------------------------------------------------------------- bad input


def check_error(path, words, **kwargs):
    with pytest.raises(DataError) as info:
        read_trajectories(path, **kwargs)
    message = str(info.value)
    assert str(path) in message
    for word in words:
        assert word in message, f"{word!r} not in {message!r}"
    return message


def test_missing_time_column(tmp_path):
    path = write_text(tmp_path / "a.csv", "t,actual_um\n0,1\n1,2\n")
    check_error(path, ["no time_s column", "found columns: t, actual_um", "mapping="])


def test_headerless_file_is_explained(tmp_path):
    path = write_text(tmp_path / "a.csv", "0,1\n1,2\n")
    check_error(path, ["line 1", "not a header row", "needs a header row", "columns=('time_s', 'actual_um')"])


def test_required_column_missing(tmp_path):
    path = write_text(tmp_path / "a.csv", "time_s,reference_um\n0,1\n1,2\n")
    check_error(
        path,
        ["missing required column(s) actual_um", "found columns: time_s, reference_um"],
        required=("reference", "actual"),
    )
    assert read_trajectory(path, required=("reference_um",)).n == 2  # column names work too


@pytest.mark.parametrize(
    ("body", "words"),
    [
        ("0,1\n0.1,2\n0.2,abc\n", ["column actual_um", "data row 3 (line 4)", "'abc'", "not a number"]),
        ("0,1\n0.1,\n", ["column actual_um", "data row 2 (line 3)", "''"]),
        ("0,1\n\n0.1,nan\n0.2,inf\n", ["column actual_um", "data row 2 (line 4)", "nan", "not finite"]),
        ("0,1\n0.1,2\n0.2,-inf\n", ["column actual_um", "data row 3 (line 4)", "-inf"]),
        ("0,1\n0.1,2\nnan,3\n", ["column time_s", "data row 3 (line 4)", "nan"]),
        ("0,1\n0.1,2\n0.1,3\n", ["column time_s", "data row 3 (line 4)", "strictly increasing"]),
        ("0,1\n0.2,2\n0.1,3\n", ["column time_s", "data row 3 (line 4)", "strictly increasing"]),
        (
            "0,1\n0.1,2\n0.2,3\n0.35,4\n0.45,5\n",
            ["column time_s", "data row 4 (line 5)", "0.15 s", "median step is 0.1 s", "uniform"],
        ),
        ("0,1\n0.1,2,3\n", ["data row 2 (line 3)", "3 fields", "2 columns"]),
        ("0,1\n0.1\n", ["data row 2 (line 3)", "1 fields"]),
    ],
)
def test_bad_csv_values(tmp_path, body, words):
    path = write_text(tmp_path / "bad.csv", "time_s,actual_um\n" + body)
    check_error(path, words)


def test_first_bad_row_across_columns(tmp_path):
    path = write_text(tmp_path / "bad.csv", "time_s,a_um,b_um\n0,1,1\n1,1,nan\n2,inf,1\n")
    check_error(path, ["column b_um", "data row 2"])
    path = write_text(tmp_path / "bad2.csv", "time_s,a_um,b_um\n0,1,1\n1,1,x\n2,y,1\n")
    check_error(path, ["column b_um", "data row 2 (line 3)", "'x'"])


def test_nonuniform_within_tolerance_passes_and_rate_tol_tightens(tmp_path):
    path = write_text(tmp_path / "j.csv", "time_s,actual_um\n0,1\n1.0005,2\n2,3\n3,4\n")
    assert read_trajectory(path).n == 4
    check_error(path, ["data row 2 (line 3)", "1.0005 s"], rate_tol=1e-4)


def test_rate_mismatch(tmp_path, traj):
    path = tmp_path / "r.csv"
    write_trajectory(path, traj)
    assert read_trajectory(path, expected_rate_hz=10000.0).rate_hz == pytest.approx(1e4)
    message = check_error(path, ["time_s", "10000 Hz", "20000 Hz", "resample", "plant"], expected_rate_hz=20000.0)
    assert "sampled at 10000 Hz" in message


def test_empty_and_header_only(tmp_path):
    check_error(write_text(tmp_path / "e.csv", ""), ["empty"])
    check_error(write_text(tmp_path / "b.csv", "\n\n"), ["empty"])
    check_error(write_text(tmp_path / "h.csv", "time_s,actual_um\n"), ["header", "no data rows"])
    check_error(write_text(tmp_path / "h2.csv", "time_s,actual_um\n\n"), ["no data rows"])
    for suffix in (".npz", ".mat"):
        (tmp_path / f"e{suffix}").write_bytes(b"")
        check_error(tmp_path / f"e{suffix}", ["the file is empty"])
    np.savez(tmp_path / "z.npz", time_s=np.zeros(0), actual_um=np.zeros(0))
    check_error(tmp_path / "z.npz", ["no samples"])


def test_single_sample(tmp_path):
    path = write_text(tmp_path / "one.csv", "time_s,actual_um\n0,1\n")
    check_error(path, ["only one sample", "data row 1"])


def test_non_contiguous_ids(tmp_path):
    path = write_text(tmp_path / "ids.csv", "trajectory,time_s,actual_um\na,0,1\na,1,1\nb,0,1\nb,1,1\na,2,1\na,3,1\n")
    check_error(path, ["column trajectory", "data row 5 (line 6)", "'a'", "contiguous"])


def test_time_checked_within_each_trajectory(tmp_path):
    path = write_text(tmp_path / "ids.csv", "trajectory,time_s,actual_um\na,0,1\na,1,1\nb,5,1\nb,5,1\n")
    check_error(path, ["data row 4 (line 5)", "trajectory 'b'", "strictly increasing"])


def test_empty_id(tmp_path):
    path = write_text(tmp_path / "ids.csv", "trajectory,time_s,actual_um\na,0,1\n,1,1\n")
    check_error(path, ["column trajectory", "data row 2 (line 3)", "empty"])


def test_bare_signal_name_needs_unit(tmp_path):
    path = write_text(tmp_path / "a.csv", "time_s,actual\n0,1\n1,2\n")
    check_error(path, ["'actual'", "actual_um", "mapping="])


def test_only_time(tmp_path):
    path = write_text(tmp_path / "a.csv", "time_s\n0\n1\n")
    check_error(path, ["only the time_s column"])


def test_not_utf8(tmp_path):
    path = tmp_path / "a.csv"
    path.write_bytes(b"time_s,actual_um\n0,\xff\n")
    check_error(path, ["UTF-8"])


def test_inconsistent_lengths_npz(tmp_path):
    path = tmp_path / "len.npz"
    np.savez(path, time_s=np.arange(5) * DT, actual_um=np.zeros(4), other=np.zeros(3))
    check_error(path, ["inconsistent lengths", "time_s has 5", "actual_um", "(4,)"])


def test_inconsistent_lengths_mat(tmp_path):
    path = tmp_path / "len.mat"
    scipy.io.savemat(path, {"time_s": np.arange(5) * DT, "voltage_V": np.zeros((1, 6))})
    check_error(path, ["inconsistent lengths", "voltage_V", "(1, 6)"])


def test_matrix_signal_in_npz(tmp_path):
    path = tmp_path / "m.npz"
    np.savez(path, time_s=np.arange(4) * DT, actual_um=np.zeros((4, 2)))
    check_error(path, ["variable actual_um has shape (4, 2)", "expected a vector"])


def test_npz_mapping_onto_existing_variable(tmp_path):
    path = tmp_path / "dup.npz"
    np.savez(path, time_s=np.arange(3) * DT, y=np.zeros(3), actual_um=np.ones(3))
    check_error(path, ["actual_um appears twice"], mapping={"y": "actual_um"})


def test_npz_required_unknown_signal(tmp_path):
    path = tmp_path / "req.npz"
    np.savez(path, time_s=np.arange(3) * DT, actual_um=np.ones(3), gain=np.ones(4))
    check_error(path, ["missing required column(s) strain"], required=("strain",))
    check_error(path, ["variables have inconsistent lengths", "gain"], required=("gain",))
    assert "gain" not in read_trajectory(path)  # not required: another length is left out


def test_nan_in_npz_names_row(tmp_path):
    y = np.zeros(5)
    y[3] = np.nan
    path = tmp_path / "n.npz"
    np.savez(path, time_s=np.arange(5) * DT, actual_um=y)
    check_error(path, ["column actual_um", "data row 4", "nan"])


def test_pickled_npz_is_refused(tmp_path):
    path = tmp_path / "p.npz"
    np.savez(path, time_s=np.arange(3) * DT, actual_um=np.array([1, {}, 2], dtype=object))
    check_error(path, ["actual_um", "Python objects"])


def test_not_a_mat_file(tmp_path):
    path = tmp_path / "junk.mat"
    path.write_bytes(b"this is not a MAT file at all" * 10)
    check_error(path, ["cannot be read as a MATLAB file"])


def test_unsupported_suffix(tmp_path):
    path = write_text(tmp_path / "a.xlsx", "time_s,actual_um\n0,1\n1,2\n")
    check_error(path, ["'.xlsx'", ".csv, .txt", ".mat, .npz, .h5, .hdf5"])


def test_read_trajectory_wants_exactly_one(tmp_path, trajs):
    path = tmp_path / "many.csv"
    write_trajectories(path, trajs)
    with pytest.raises(DataError, match="holds 3 trajectories"):
        read_trajectory(path)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"rate_tol": -1},
        {"rate_tol": float("nan")},
        {"expected_rate_hz": 0},
        {"required": "actual"},
        {"mapping": {"y": "actual"}},
    ],
)
def test_bad_arguments(tmp_path, kwargs):
    path = write_text(tmp_path / "a.csv", "time_s,actual_um\n0,1\n1,2\n")
    with pytest.raises(ConfigError):
        read_trajectories(path, **kwargs)


# --------------------------------------------------------------------------- writing errors


def test_write_rejects_mixed_signals(tmp_path, trajs):
    odd = trajs[1].with_signals(voltage=np.zeros(trajs[1].n))
    with pytest.raises(DataError, match=r"trajectory 2 \('sine, 10 Hz'\).*same signals"):
        write_trajectories(tmp_path / "x.csv", [trajs[0], odd])
    write_trajectories(tmp_path / "x.csv", [trajs[0], odd], signals=["actual"])
    assert not list(tmp_path.glob(".*.tmp"))


@pytest.mark.parametrize(
    ("make", "words"),
    [
        (lambda t: [t[0], t[0]], ["both named 'step'"]),
        (lambda t: [t[0], Trajectory(DT, t[1].signals)], ["trajectory 2 has name ''"]),
        (lambda t: [t[0].with_signals(actual=np.full(t[0].n, np.inf))], ["signal actual", "inf"]),
        (lambda t: [t[0][:1]], ["1 samples"]),
        (lambda t: [t[0].with_signals(actual_um=np.zeros(t[0].n))], ["'actual_um'"]),
    ],
)
def test_write_errors(tmp_path, trajs, make, words):
    path = tmp_path / "x.csv"
    with pytest.raises(DataError) as info:
        write_trajectories(path, make(trajs))
    for word in words:
        assert word in str(info.value)
    assert not path.exists()


def test_write_unsupported_suffix_and_types(tmp_path, traj):
    with pytest.raises(DataError, match=r"'\.mat'.*\.csv, \.npz"):
        write_trajectory(tmp_path / "x.mat", traj)
    with pytest.raises(DataError, match="use write_trajectory"):
        write_trajectories(tmp_path / "x.csv", traj)
    with pytest.raises(DataError, match="no signal"):
        write_trajectory(tmp_path / "x.csv", traj, signals=["nope"])


def test_write_is_atomic(tmp_path, trajs):
    path = tmp_path / "keep.csv"
    write_trajectories(path, trajs[:1])
    before = path.read_bytes()
    with pytest.raises(DataError):
        write_trajectories(path, [trajs[0], trajs[0]])
    assert path.read_bytes() == before


def test_public_names():
    for name in pio.__all__:
        assert hasattr(pio, name), name
    assert {"read_trajectories", "read_trajectory", "write_trajectories", "write_trajectory", "parse_mapping"} <= set(
        pio.__all__
    )


@pytest.mark.slow
def test_million_rows_read_in_seconds(tmp_path, rng):
    n = 1_000_000
    tr = Trajectory(DT, {s: rng.standard_normal(n) for s in ("reference", "actual", "voltage")})
    path = tmp_path / "big.csv"
    write_trajectory(path, tr)
    start = time.perf_counter()
    back = read_trajectory(path, expected_rate_hz=1e4)
    elapsed = time.perf_counter() - start
    assert back["actual"].tobytes() == tr["actual"].tobytes()
    assert elapsed < 10.0, f"reading {n} rows took {elapsed:.1f} s"
