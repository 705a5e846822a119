"""Readers, second round of hardening (issues 23 and 24): each defect ends in a correct
result or a one-line refusal naming the file, the place and the fix."""

from __future__ import annotations

import logging
import shlex

import h5py
import numpy as np
import pytest
import scipy.io

from piezotrack.cli import main
from piezotrack.errors import ConfigError, DataError
from piezotrack.io import ReadOptions, read_trajectories, read_trajectory
from piezotrack.io.inspect import inspect_file
from piezotrack.io.names import header_unit, suggest_mapping
from piezotrack.io.toml_read import read_toml
from piezotrack.sweep.spec import load_spec
from piezotrack.twin.config import load_config

DT = 1e-4


def refused(path, words, error=DataError, **kwargs):
    with pytest.raises(error) as info:
        read_trajectories(path, **kwargs)
    message = str(info.value)
    assert "\n" not in message and str(path) in message
    for word in words:
        assert word in message, f"{word!r} not in {message!r}"
    return info.value


def cli(capsys, *argv):
    rc = main(list(argv))
    captured = capsys.readouterr()
    return rc, captured.out, captured.err


def wave(n, rate=1e4):
    t = np.arange(n) / rate
    return t, 10 + 5 * np.sin(2 * np.pi * 50 * t)


# --------------------------------------------------------------------------- 1. thousands


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("30.001", 30001.0),
        ("1.234,5", 1234.5),
        ("-12.345.678,25", -12345678.25),
        ("12,5", 12.5),
        ("999", 999.0),
        ("1.000", 1000.0),
    ],
)
def test_decimal_comma_reads_thousands_separators(tmp_path, field, value):
    path = tmp_path / "nm.csv"
    rows = "".join(f"{k * DT:.4f};{field}\n".replace(".", ",", 1) for k in range(20))
    path.write_text("time_s;actual_nm\n" + rows)
    tr = read_trajectory(path, options=ReadOptions(units={"actual": "nm"}, decimal=","))
    assert tr["actual"] == pytest.approx(np.full(20, value * 1e-3))
    assert tr.rate_hz == pytest.approx(1e4)


def test_detected_decimal_comma_with_thousands_is_not_a_decimal_point(tmp_path, capsys):
    path = tmp_path / "nm.csv"
    path.write_text("time_s;actual_nm\n" + "".join(f"{k},0001;30.001\n" for k in range(20)))
    tr = read_trajectory(path, options=ReadOptions(units={"actual": "nm"}))
    assert tr["actual"][0] == pytest.approx(30.001)  # 30001 nm, not 0.030 um
    rc, out, err = cli(capsys, "inspect", str(path), "--units", "actual=nm")
    assert rc == 0, err
    assert "decimal comma" in out and "30.001" in out


@pytest.mark.parametrize(
    ("field", "value"), [("1 000,5", 1000.5), ("12\u00a0345", 12345.0), ("-1\u202f234,25", -1234.25)]
)
def test_decimal_comma_reads_space_thousands_separators(tmp_path, field, value):
    path = tmp_path / "spaced.csv"
    path.write_text("time_s;actual_nm\n" + "".join(f"{k},{k:04d};{field}\n" for k in range(10)), encoding="utf-8")
    tr = read_trajectory(path, options=ReadOptions(units={"actual": "nm"}, delimiter=";"))
    assert tr["actual"] == pytest.approx(np.full(10, value * 1e-3))


def test_a_long_column_name_beside_others_is_read(tmp_path):
    path = tmp_path / "longname.csv"
    path.write_text("time_s,actual_um," + "c" * 200000 + "\n" + "".join(f"{k * DT!r},1.5,0\n" for k in range(5)))
    assert read_trajectory(path).n == 5


@pytest.mark.parametrize("field", ["1.23,4", "0.5", "1.2345", "12.34.567", "1.234e3", ".5"])
def test_a_point_that_is_no_thousands_separator_is_refused(tmp_path, field):
    path = tmp_path / "bad.csv"
    path.write_text(f"time_s;actual_um\n0,0000;1,5\n0,0001;{field}\n0,0002;2,5\n")
    error = refused(path, ["column actual_um", "data row 2 (line 3)", repr(field), "thousands"])
    assert error.suggest == {"decimal": "."}


def test_thousands_in_a_file_with_ids(tmp_path):
    path = tmp_path / "ids.csv"
    rows = [f"{run};{k},{k:04d};1.{k:03d}" for run in ("a", "b") for k in range(5)]
    path.write_text("trajectory;time_ms;actual_nm\n" + "\n".join(rows) + "\n")
    a, b = read_trajectories(path, options=ReadOptions(decimal=","))
    assert a["actual"][1] == pytest.approx(1.001) and b["actual"][4] == pytest.approx(1.004)


# --------------------------------------------------------------------------- 2. headerless


def _headerless(path, n, lead=""):
    rows = [f"{lead}{k * DT!r},{np.sin(k / 10):.4f},0" for k in range(n)]
    path.write_text("\n".join(rows) + "\n")


def test_headerless_file_whose_first_field_is_empty_keeps_every_row(tmp_path):
    path = tmp_path / "scope.csv"
    _headerless(path, 50001, lead=",")
    tr = read_trajectory(path, options=ReadOptions(columns="index,time_s,actual_um,voltage_V"))
    assert tr.n == 50001
    assert tr.t0 == 0.0


def test_headerless_with_empty_field_and_no_columns_is_refused(tmp_path):
    path = tmp_path / "scope.csv"
    _headerless(path, 10, lead=",")
    error = refused(path, ["line 1", "is data, not a header row", "columns="])
    assert "columns" in error.suggest


def test_headerless_empty_fields_elsewhere(tmp_path):
    path = tmp_path / "gappy.csv"
    path.write_text("".join(f"{k * DT!r},{k},,\n" for k in range(10)))
    tr = read_trajectory(path, options=ReadOptions(columns="time_s,actual_um,a,b"))
    assert tr.n == 10 and tr["actual"][3] == 3.0


def test_an_empty_field_in_a_needed_column_is_refused_by_place(tmp_path):
    path = tmp_path / "gappy.csv"
    path.write_text("0,1\n0.0001,\n0.0002,3\n")
    refused(path, ["column actual_um", "data row 2 (line 2)", "empty"], options=ReadOptions(columns="time_s,actual_um"))


# --------------------------------------------------------------------------- 4. long lines


def test_a_quoted_field_over_the_csv_limit_is_read(tmp_path):
    path = tmp_path / "blob.csv"
    blob = '"' + "QUJD" * 50000 + '"'
    path.write_text("time_s,actual_um,blob\n" + "".join(f"{k * DT!r},1.5,{blob}\n" for k in range(5)))
    tr = read_trajectory(path)
    assert tr.n == 5 and set(tr.signals) == {"actual"}


def test_a_long_metadata_line_is_refused_naming_the_line(tmp_path):
    path = tmp_path / "meta.csv"
    path.write_text("# exported " + "x" * 200000 + "\ntime_s,actual_um\n0,1\n0.1,2\n")
    error = refused(path, ["line 1", "characters long", "metadata"])
    assert len(str(error)) < 600


def test_a_transposed_export_is_refused(tmp_path):
    path = tmp_path / "wide.csv"
    n = 30000
    path.write_text(
        "time_s," + ",".join(repr(k * DT) for k in range(n)) + "\nactual_um," + ",".join("1.5" for _ in range(n)) + "\n"
    )
    refused(path, ["line 1", f"{n + 1} fields", "transposed"])


def test_a_long_unquoted_text_field_in_a_numeric_column_is_named_short(tmp_path):
    path = tmp_path / "b64.csv"
    path.write_text("time_s,actual_um\n0,1\n0.0001," + "A" * 200000 + "\n")
    error = refused(path, ["column actual_um", "data row 2 (line 3)", "200000 characters", "not a number"])
    assert len(str(error)) < 600


# --------------------------------------------------------------------------- 5. HDF5 groups


def _groups(path, extra):
    with h5py.File(path, "w") as f:
        for g, names in extra.items():
            t, y = wave(40)
            f[f"{g}/time_s"] = t
            f[f"{g}/actual_um"] = y
            for name in names:
                f[f"{g}/{name}"] = np.ones(40 if name != "gains" else 3)


def test_hdf5_groups_with_an_extra_dataset_in_some(tmp_path):
    path = tmp_path / "runs.h5"
    _groups(path, {"sine": ["temperature"], "step": [], "chirp": ["gains"]})
    runs = read_trajectories(path)
    assert sorted(tr.name for tr in runs) == ["chirp", "sine", "step"]
    assert all(set(tr.signals) == {"actual"} for tr in runs)
    report = inspect_file(path)
    ignored = {c.source: c.role for c in report.columns if c.column is None}
    assert "only in 1 of 3 groups" in ignored["temperature"]


def test_hdf5_group_lacking_a_needed_dataset_is_named(tmp_path):
    path = tmp_path / "runs.h5"
    _groups(path, {"a": ["voltage_V"], "b": []})
    refused(path, ["group /b", "voltage_V", "group /a"])
    _groups(path, {"a": ["u"], "b": []})
    refused(path, ["group /b", "no dataset u", "as voltage_V"], mapping={"u": "voltage_V"})
    assert {tr.name for tr in read_trajectories(path)} == {"a", "b"}  # unmapped, u is not needed


def test_hdf5_group_extra_vector_of_run_length_in_some_groups_only(tmp_path):
    path = tmp_path / "runs.h5"
    with h5py.File(path, "w") as f:
        for g, n_extra in (("a", 40), ("b", 7)):
            t, y = wave(40)
            f[f"{g}/time_s"], f[f"{g}/actual_um"], f[f"{g}/aux"] = t, y, np.ones(n_extra)
    runs = read_trajectories(path)
    assert all(set(tr.signals) == {"actual"} for tr in runs)


# --------------------------------------------------------------------------- 6. inspect


@pytest.mark.parametrize("last", ["0", "inf"])
def test_inspect_describes_a_time_column_that_does_not_advance(tmp_path, capsys, last):
    path = tmp_path / "flat.csv"
    path.write_text(f"time_s,actual_um\n0,1\n0,2\n{last},3\n")
    rc, out, err = cli(capsys, "inspect", str(path))
    assert rc == 0, err
    assert "does not advance" in out and "sample rate: n/a" in out
    refused(path, ["time_s"])  # the other commands still refuse it


def test_inspect_of_a_single_constant_time(tmp_path, capsys):
    path = tmp_path / "flat.csv"
    path.write_text("time_s,actual_um\n5,1\n5,2\n")
    rc, out, _ = cli(capsys, "inspect", str(path))
    assert rc == 0 and "does not advance" in out


# --------------------------------------------------------------------------- 7. TOML


def test_toml_with_a_bom_is_read(tmp_path):
    path = tmp_path / "plant.toml"
    path.write_bytes(b"\xef\xbb\xbf[sampling]\nrate_hz = 5000\n")
    assert load_config(path).sampling.rate_hz == 5000


@pytest.mark.parametrize("encoding", ["utf-16", "utf-16-le", "utf-32"])
def test_toml_in_utf16_is_refused_in_one_line(tmp_path, encoding):
    path = tmp_path / "spec.toml"
    path.write_text('plants = ["reference"]\n', encoding=encoding)
    with pytest.raises(ConfigError) as info:
        load_spec(path)
    message = str(info.value)
    assert "not UTF-8" in message and "UTF-" in message and "save it as UTF-8" in message
    assert str(path) in message and "\n" not in message


def test_toml_nested_5000_deep_is_refused(tmp_path):
    path = tmp_path / "plant.toml"
    path.write_text("x = " + "[" * 5000 + "]" * 5000 + "\n")
    with pytest.raises(ConfigError, match="nests .* too deeply"):
        load_config(path)


def test_toml_in_latin1_is_refused(tmp_path):
    path = tmp_path / "plant.toml"
    path.write_bytes(b"# Pi\xe9zo\n[sampling]\nrate_hz = 5000\n")
    with pytest.raises(ConfigError, match="not UTF-8.*line 1"):
        read_toml(path, "plant file")


def test_a_bom_spec_reads(tmp_path):
    path = tmp_path / "spec.toml"
    path.write_bytes(b"\xef\xbb\xbf" + b"[sweep]\n")
    with pytest.raises(ConfigError) as info:  # a real spec needs more; the BOM is not the complaint
        load_spec(path)
    assert "Invalid statement" not in str(info.value)


# --------------------------------------------------------------------------- 8. absolute time


def test_absolute_float_time_stamps(tmp_path):
    path = tmp_path / "epoch.csv"
    t0 = 1.7e9
    path.write_text("time_s,actual_um\n" + "".join(f"{t0 + k * DT:.4f},{k % 7}\n" for k in range(2000)))
    tr = read_trajectory(path)
    assert tr.rate_hz == pytest.approx(1e4, rel=1e-6)
    assert tr.t0 == pytest.approx(t0)


@pytest.mark.parametrize(("dtype", "unit", "step"), [("<i8", "us", 100), ("<u8", "us", 100), ("<i8", "ns", 100_000)])
def test_integer_epoch_time_stamps(tmp_path, dtype, unit, step):
    start = 1_700_000_000_123_456 if unit == "us" else 1_700_000_000_123_456_789
    time = (start + step * np.arange(500)).astype(dtype)
    path = tmp_path / "epoch.npz"
    if unit == "ns":  # no ns unit: the mapping's suffix says us, so give ns as us / 1000 steps
        np.savez(path, time_us=time // 1000, actual_um=np.ones(500))
    else:
        np.savez(path, time_us=time, actual_um=np.ones(500))
    tr = read_trajectory(path)
    assert tr.rate_hz == pytest.approx(1e4, rel=1e-9)
    assert tr.t0 == pytest.approx(start * (1e-6 if unit == "us" else 1e-9), abs=1e-6)


def test_integer_epoch_in_hdf5_groups(tmp_path):
    path = tmp_path / "epoch.h5"
    with h5py.File(path, "w") as f:
        for g, start in (("a", 1_700_000_000_000_000), ("b", 1_700_000_100_000_000)):
            f[f"{g}/time_us"] = start + 100 * np.arange(30, dtype=np.int64)
            f[f"{g}/actual_um"] = np.ones(30)
    a, b = read_trajectories(path)
    assert a.rate_hz == pytest.approx(1e4) and b.rate_hz == pytest.approx(1e4)
    assert b.t0 - a.t0 == pytest.approx(100.0)


# --------------------------------------------------------------------------- 9. units in names


HEADER = "Time [ms];Setpoint [mm];Position [mm];Uout [V]"


@pytest.fixture
def bracket_file(tmp_path):
    path = tmp_path / "lab.csv"
    rows = []
    for k in range(300):
        y = 0.010 + 0.005 * np.sin(k / 10)
        rows.append(f"{k * 0.1:.1f};{y:.6f};{y:.6f};{50 + 10 * np.sin(k / 10):.3f}".replace(".", ","))
    path.write_text(HEADER + "\n" + "\n".join(rows) + "\n")
    return path


@pytest.mark.parametrize(
    ("name", "parsed"),
    [
        ("Time [ms]", ("Time", "ms")),
        ("actual (mm)", ("actual", "mm")),
        ("time/ms", ("time", "ms")),
        ("Uout [ V ]", ("Uout", "V")),
        ("a/b", None),
        ("/run1/t", None),
        ("x/y/mm", None),
        ("plain", None),
    ],
)
def test_header_unit_forms(name, parsed):
    assert header_unit(name) == parsed


def test_bracket_header_inspect_describes_and_suggests(capsys, bracket_file):
    rc, out, err = cli(capsys, "inspect", str(bracket_file))
    assert rc == 0, err
    assert "Time [ms]" in out and "[ms, converted to s]" in out and "10000 Hz" in out
    hint = next(line for line in out.splitlines() if "--map" in line)
    assert "Position [mm]=actual_mm" in hint and "Setpoint [mm]=reference_mm" in hint
    # the hint works literally: run it as printed
    words = shlex.split(hint.split("on the command line:", 1)[1])
    rc, out, err = cli(capsys, "inspect", str(bracket_file), *words)
    assert rc == 0, err
    assert "train                 yes" in out and "[mm, converted to um]" in out


def test_bracket_header_train_refusal_names_the_map_flag(capsys, bracket_file, tmp_path):
    rc, _, err = cli(capsys, "train", "--data", str(bracket_file), "--out", str(tmp_path / "m.ptk"))
    assert rc == 2
    assert "piezotrack train: on the command line: --map 'Setpoint [mm]=reference_mm,Position [mm]=actual_mm" in err


def test_a_unit_in_the_name_read_as_its_signal(tmp_path):
    path = tmp_path / "named.csv"
    path.write_text("time (ms),actual [mm],voltage/mV\n0,0.010,1000\n0.1,0.011,1100\n0.2,0.012,1200\n")
    tr = read_trajectory(path)
    assert tr.rate_hz == pytest.approx(1e4)
    assert tr["actual"] == pytest.approx([10, 11, 12])
    assert tr["voltage"] == pytest.approx([1, 1.1, 1.2])


def test_mapping_against_the_unit_in_the_name_is_refused(tmp_path, capsys, bracket_file):
    error = refused(bracket_file, ["'Time [ms]'", "ms", "time_ms"], mapping={"Time [ms]": "time_s"})
    assert error.suggest == {"mapping": "Time [ms]=time_ms"}
    rc, _, err = cli(capsys, "inspect", str(bracket_file), "--map", "Time [ms]=time_s")
    assert rc == 2 and "--map 'Time [ms]=time_ms'" in err
    tr = read_trajectory(
        bracket_file,
        options=ReadOptions(mapping="Time [ms]=time_ms,Position [mm]=actual_mm,Setpoint [mm]=reference_mm"),
    )
    assert tr.rate_hz == pytest.approx(1e4) and 5 <= tr["actual"].min() < tr["actual"].max() <= 15


def test_suggest_mapping_needs_a_fitting_unit():
    assert suggest_mapping(["t [s]", "Position [V]"]) == "t [s]=time_s"
    assert suggest_mapping(["time_s", "actual_um"]) is None


def test_bracket_names_in_npz(tmp_path):
    path = tmp_path / "named.npz"
    t, y = wave(20)
    np.savez(path, **{"time [s]": t, "actual (um)": y})
    tr = read_trajectory(path)
    assert tr["actual"] == pytest.approx(y)


# --------------------------------------------------------------------------- 10. resampling


@pytest.fixture
def irregular(tmp_path):
    rng = np.random.default_rng(3)
    t = np.cumsum(np.r_[0, rng.uniform(0.012, 0.016, 400)])
    y = 10 + np.sin(t)
    path = tmp_path / "log.csv"
    rows = (f"{a!r},{b!r},{b!r}\n" for a, b in zip(t.tolist(), y.tolist(), strict=True))
    path.write_text("time_s,reference_um,actual_um\n" + "".join(rows))
    return path, t, y


def test_irregular_log_refusal_names_resample(capsys, irregular, tmp_path):
    path, _, _ = irregular
    error = refused(path, ["uniform", "resample_hz=", "linear interpolation"])
    assert set(error.suggest) == {"resample_hz"}
    rc, _, err = cli(capsys, "train", "--data", str(path), "--out", str(tmp_path / "m.ptk"))
    assert rc == 2 and "--resample " in err


def test_resample_interpolates_linearly_and_warns(irregular, caplog):
    path, t, y = irregular
    with caplog.at_level(logging.WARNING, logger="piezotrack.io.files"):
        tr = read_trajectory(path, options=ReadOptions(resample_hz=100))
    assert tr.rate_hz == pytest.approx(100)
    assert tr.t0 == t[0] and tr.time[-1] <= t[-1] + 1e-12 and tr.time[-1] > t[-1] - 0.01
    assert tr["actual"] == pytest.approx(np.interp(tr.time, t, y))
    text = " ".join(r.getMessage() for r in caplog.records if r.levelno == logging.WARNING)
    assert "linear interpolation" in text and "100 Hz" in text and "median" in text


def test_resample_through_the_cli(capsys, irregular):
    path, _, _ = irregular
    rc, out, err = cli(capsys, "inspect", str(path), "--resample", "100")
    assert rc == 0, err
    assert "resampled by linear interpolation" in out and "100 Hz" in out and "train                 yes" in out


def test_resample_refuses_a_gap(tmp_path):
    t = np.r_[np.arange(50) * 0.01, 0.49 + 0.2 + np.arange(50) * 0.01]
    path = tmp_path / "gap.csv"
    path.write_text("time_s,actual_um\n" + "".join(f"{a!r},1\n" for a in t.tolist()))
    refused(path, ["gap of 0.2 s", "after time 0.49", "invent data"], options=ReadOptions(resample_hz=100))


def test_resample_and_rate_together_are_refused():
    with pytest.raises(ConfigError, match="give one"):
        ReadOptions(rate_hz=100, resample_hz=100)


# --------------------------------------------------------------------------- 11. multi-axis


@pytest.mark.parametrize("transposed", [False, True])
@pytest.mark.parametrize("fmt", ["npz", "mat", "h5"])
def test_a_multi_axis_signal_is_read_with_axis(tmp_path, capsys, fmt, transposed):
    t, _ = wave(60)
    axes = np.stack([10 + k + np.sin(t * 100 * (k + 1)) for k in range(3)], axis=1)  # (n, 3)
    data = {"time_s": t, "actual_um": axes.T if transposed else axes}
    path = tmp_path / f"axes.{fmt}"
    if fmt == "npz":
        np.savez(path, **data)
    elif fmt == "mat":
        scipy.io.savemat(path, data)
    else:
        with h5py.File(path, "w") as f:
            for k, v in data.items():
                f[k] = v
    error = refused(path, ["actual_um", "axes of one signal", "axis=N (0 to 2"])
    assert error.suggest == {"axis": "0"}
    tr = read_trajectory(path, options=ReadOptions(axis=1))
    assert tr["actual"] == pytest.approx(axes[:, 1])
    refused(path, ["axis=3", "0 to 2"], options=ReadOptions(axis=3))
    rc, out, err = cli(capsys, "inspect", str(path), "--axis", "2")
    assert rc == 0, err
    assert "axis 2 read" in out


# --------------------------------------------------------------------------- 12. plausibility


def test_a_slow_loop_is_warned_with_the_time_unit(tmp_path, caplog, capsys):
    path = tmp_path / "ms.csv"
    path.write_text("time_s,actual_um\n" + "".join(f"{k * 0.1!r},{10 + np.sin(k)}\n" for k in range(30)))
    with caplog.at_level(logging.WARNING):
        read_trajectory(path)
    assert any("10 Hz" in r.getMessage() and "time_unit='ms'" in r.getMessage() for r in caplog.records)
    rc, out, _ = cli(capsys, "inspect", str(path))
    assert rc == 0 and "warnings" in out and "--time-unit ms" in out


@pytest.mark.parametrize(("scale", "unit", "better"), [(1e-3, "um", "mm"), (1e3 * 150, "um", "nm")])
def test_an_implausible_stroke_is_warned(tmp_path, caplog, capsys, scale, unit, better):
    path = tmp_path / "stroke.csv"
    y = 0.5 + 0.5 * np.sin(np.arange(40) / 5)
    if better == "nm":  # spans more than 1e5 um without a peak above the refusal's 1e5 um
        y = 6e4 * np.sin(np.arange(40) / 5)
    else:
        y = 0.004 + y * 0.01 * scale * 1e3
    path.write_text("time_s,actual_um\n" + "".join(f"{k * DT!r},{v!r}\n" for k, v in enumerate(y.tolist())))
    with caplog.at_level(logging.WARNING):
        read_trajectory(path)
    text = " ".join(r.getMessage() for r in caplog.records)
    assert f"units={{'actual': '{better}'}}" in text
    rc, out, _ = cli(capsys, "inspect", str(path))
    assert rc == 0 and f"--units actual={better}" in out


def test_a_plausible_recording_gives_no_warning(tmp_path, caplog):
    path = tmp_path / "ok.csv"
    t, y = wave(200)
    rows = (f"{a!r},{b!r}\n" for a, b in zip(t.tolist(), y.tolist(), strict=True))
    path.write_text("time_s,actual_um\n" + "".join(rows))
    with caplog.at_level(logging.WARNING):
        read_trajectory(path)
    assert not [r for r in caplog.records if r.levelno >= logging.WARNING]


# --------------------------------------------------------------------------- other archive members


def test_npz_with_an_object_member_not_needed(tmp_path):
    path = tmp_path / "obj.npz"
    t, y = wave(10)
    np.savez(path, time_s=t, actual_um=y, notes=np.array([{"a": 1}], dtype=object))
    assert read_trajectory(path).n == 10
    np.savez(path, time_s=t, actual_um=np.array(list(y), dtype=object))
    refused(path, ["actual_um", "not numeric"])


def test_a_truncated_npz_member_is_refused(tmp_path):
    import io
    import zipfile

    path = tmp_path / "cut.npz"
    t, y = wave(100)
    with zipfile.ZipFile(path, "w") as zf:
        for name, v in (("time_s", t), ("actual_um", y)):
            buf = io.BytesIO()
            np.save(buf, v)
            data = buf.getvalue()
            zf.writestr(f"{name}.npy", data[:-400] if name == "actual_um" else data)
    refused(path, ["actual_um", "truncated"])


def test_mat_v5_reads_only_the_named_variables(tmp_path):
    path = tmp_path / "run.mat"
    t, y = wave(30)
    scipy.io.savemat(path, {"t": t, "y": y, "gains": np.eye(4), "label": "run 1"}, do_compression=True)
    tr = read_trajectory(path, mapping={"t": "time_s", "y": "actual_um"})
    assert tr["actual"] == pytest.approx(y)


def test_integer_epoch_microseconds_in_csv_keep_their_steps(tmp_path):
    path = tmp_path / "epoch.csv"
    path.write_text("time_us,actual_um\n" + "".join(f"{1700000000123456 + 100 * k},1.5\n" for k in range(1000)))
    tr = read_trajectory(path, expected_rate_hz=1e4, rate_tol=1e-9)
    assert tr.rate_hz == pytest.approx(1e4, rel=1e-12)
    assert tr.t0 == pytest.approx(1700000000.123456, abs=1e-6)
