"""Adversarial inputs to the lab-layout reader: each refusal names file, column and row."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from piezotrack.cli import main
from piezotrack.errors import ConfigError, DataError
from piezotrack.io import ReadOptions, read_trajectories, read_trajectory
from piezotrack.io.units import POSITION_MAX_UM, POSITION_MIN_UM, VOLTAGE_MAX_V


def refused(path, words, suggest=None, **kwargs):
    """The DataError of reading ``path``: it names the file and every word, no CLI flag
    (the library names settings by keyword), and carries ``suggest`` when given."""
    with pytest.raises(DataError) as info:
        read_trajectories(path, **kwargs)
    message = str(info.value)
    assert str(path) in message
    for word in words:
        assert word in message, f"{word!r} not in {message!r}"
    assert " --" not in message and "(--" not in message, f"a CLI flag in {message!r}"
    if suggest is not None:
        assert info.value.suggest == suggest
    return message


def csv(tmp_path, text, name="a.csv"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_headerless_without_columns(tmp_path):
    path = csv(tmp_path, "1;0,0;1,5\n2;0,1;2,5\n")
    refused(
        path,
        ["line 1", "not a header row", "columns=(", "3 columns"],
        suggest={"columns": "time_s,reference_um,actual_um"},
    )


def test_columns_of_the_wrong_count(tmp_path):
    path = csv(tmp_path, "1,0,1.5\n2,0.1,2.5\n")
    refused(path, ["line 1 has 3 fields", "names 2"], options=ReadOptions(columns="time_s,actual_um"))


def test_rate_disagrees_with_time_column(tmp_path):
    path = csv(tmp_path, "time_s,actual_um\n0,1\n0.2,2\n0.4,3\n")  # 5 Hz
    refused(path, ["column time_s", "gives 5 Hz", "1000 Hz", "rate_hz", "agree"], options=ReadOptions(rate_hz=1000))
    # the time column is in ms: 0.2 ms steps are 5 kHz, and the message says so
    refused(path, ["time_unit='ms'"], suggest={"time_unit": "ms"}, options=ReadOptions(rate_hz=5000))


def test_time_unit_without_time_column(tmp_path):
    path = csv(tmp_path, "actual_um\n1\n2\n")
    refused(path, ["time unit", "no time column"], options=ReadOptions(rate_hz=10, time_unit="ms"))


def test_no_time_column_and_no_rate(tmp_path):
    path = csv(tmp_path, "actual_um,reference_um\n1,1\n2,2\n")
    refused(path, ["no time_s column", "rate_hz="], suggest={"mapping": "NAME=time_s", "rate_hz": "HZ"})


def test_metres_read_as_micrometres(tmp_path):
    path = csv(tmp_path, "time_s,y\n0,1e-6\n0.001,2.5e-5\n0.002,2e-5\n")
    message = refused(
        path,
        [
            "column y (read as actual_um)",
            "1e-06 to 2.5e-05 µm",
            "data row 2 (line 3)",
            "looks like m",
            "units={'actual': 'm'}",
        ],
        suggest={"units": "actual=m"},
        options=ReadOptions(mapping={"y": "actual_um"}),
    )
    assert "plausible position" in message


def test_micrometres_declared_as_mm(tmp_path):
    path = csv(tmp_path, "time_s,actual_um\n0,0\n0.001,150\n0.002,120\n")
    refused(
        path,
        ["column actual_um", "0 to 150 mm", "data row 2", "units={'actual': 'um'}"],
        suggest={"units": "actual=um"},
        options=ReadOptions(units={"actual": "mm"}),
    )


def test_nanometres_read_as_micrometres(tmp_path):
    path = csv(tmp_path, "time_s,desired_um\n0,150000\n0.001,-160000\n")
    refused(path, ["column desired_um", "units={'desired': 'nm'}", "data row 2"], suggest={"units": "desired=nm"})


def test_millivolts_read_as_volts(tmp_path):
    path = csv(tmp_path, "time_s,voltage_V,actual_um\n0,100000,1\n0.001,120000,2\n")
    refused(
        path,
        ["column voltage_V", "plausible voltage", "units={'voltage': 'mV'}", "data row 2"],
        suggest={"units": "voltage=mV"},
    )


def test_zero_and_threshold_edges_pass(tmp_path):
    path = csv(
        tmp_path,
        f"time_s,actual_um,voltage_V\n0,0,0\n0.001,{POSITION_MIN_UM},{VOLTAGE_MAX_V}\n0.002,{-POSITION_MAX_UM},0\n",
    )
    assert read_trajectory(path).n == 3
    still = csv(tmp_path, "time_s,actual_um\n0,0\n0.001,0\n", "zero.csv")
    assert read_trajectory(still)["actual"].tolist() == [0.0, 0.0]


def test_unit_suffix_contradicting_units_option(tmp_path):
    path = csv(tmp_path, "time_s,actual_mm\n0,0.01\n0.001,0.02\n")
    refused(path, ["actual_mm", "mm", "actual=nm"], options=ReadOptions(units={"actual": "nm"}))
    path = csv(tmp_path, "time_ms,actual_um\n0,1\n1,2\n", "ms.csv")
    refused(path, ["time_ms", "ms", "us"], options=ReadOptions(time_unit="us"))


@pytest.mark.parametrize("field", ["3_0.5", "1_000", "١", "0x10", "1.5.2", "1,5"])
def test_python_only_numbers_are_refused(tmp_path, field):
    # Python's float('3_0.5') is 30.5; no lab export means that
    path = csv(tmp_path, f'time_s,actual_um\n0,1\n0.001,2\n0.002,"{field}"\n')
    refused(path, ["column actual_um", "data row 3 (line 4)", "is not a number"])


def test_underscore_in_a_decimal_comma_file(tmp_path):
    path = csv(tmp_path, "time_s;actual_um\n0;1,5\n0,001;3_0,5\n")
    refused(path, ["column actual_um", "data row 2 (line 3)", "'3_0,5'", "1,5"])


def test_unknown_unit_name():
    with pytest.raises(ConfigError, match=r"unknown unit 'inch' for actual.*m, mm, um"):
        ReadOptions(units={"actual": "inch"})
    with pytest.raises(ConfigError, match=r"unknown unit 'mA' for voltage.*V, mV, kV"):
        ReadOptions(units="voltage=mA")
    with pytest.raises(ConfigError, match="converts the units of the position signals"):
        ReadOptions(units={"temp": "K"})


def test_unknown_unit_on_the_command_line(tmp_path, capsys):
    path = csv(tmp_path, "time_s,actual_um\n0,1\n0.001,2\n")
    with pytest.raises(SystemExit) as info:
        main(["inspect", str(path), "--units", "actual=inch"])
    assert info.value.code == 2
    assert "unknown unit 'inch'" in capsys.readouterr().err


def test_hdf5_path_missing(tmp_path):
    path = tmp_path / "r.h5"
    with h5py.File(path, "w") as f:
        f["/run1/t"] = np.arange(3) * 1e-3
        f["/run1/y"] = np.ones(3)
    refused(
        path,
        ["dataset /run1/x", "not in the file", "/run1/t, /run1/y"],
        options=ReadOptions(mapping="/run1/t=time_s,/run1/x=actual_um"),
    )
    refused(
        path, ["/run1 (named in the mapping) is a group"], options=ReadOptions(mapping="/run1=actual_um,/run1/t=time_s")
    )


def test_hdf5_groups_with_different_datasets(tmp_path):
    path = tmp_path / "g.h5"
    with h5py.File(path, "w") as f:
        for g, names in (("a", ("time_s", "actual_um")), ("b", ("time_s", "actul_um"))):
            for name in names:
                f[f"{g}/{name}"] = np.arange(3) * 1e-3
    refused(path, ["group /b", "group /a", "only in /b: actul_um", "same datasets"])


def test_hdf5_group_row_is_named(tmp_path):
    path = tmp_path / "nan.h5"
    with h5py.File(path, "w") as f:
        f["a/time_s"], f["a/actual_um"] = np.arange(3) * 1e-3, np.ones(3)
        f["b/time_s"], f["b/actual_um"] = np.arange(3) * 1e-3, np.array([1, np.nan, 1])
    refused(path, ["column actual_um", "group /b, data row 2", "nan"])


def test_not_hdf5(tmp_path):
    path = tmp_path / "x.h5"
    path.write_bytes(b"not an hdf5 file" * 4)
    refused(path, ["cannot be read as an HDF5 file"])


def test_folder_as_input(tmp_path, capsys):
    folder = tmp_path / "runs.csv"
    folder.mkdir()
    refused(folder, ["is a folder"])
    refused(tmp_path / "absent.csv", ["no such file"])
    assert main(["inspect", str(folder)]) == 2
    err = capsys.readouterr().err
    assert "is a folder" in err and str(folder) in err and "Traceback" not in err


def test_ignore_names_a_missing_column(tmp_path):
    path = csv(tmp_path, "time_s,actual_um\n0,1\n0.001,2\n")
    refused(path, ["ignore names 'index'", "found columns: time_s, actual_um"], options=ReadOptions(ignore="index"))
    refused(path, ["ignore names column 5", "2 columns"], options=ReadOptions(ignore=[5]))
    npz = tmp_path / "a.npz"
    np.savez(npz, time_s=np.arange(2) * 1e-3, actual_um=np.ones(2))
    refused(npz, ["column number(s) [1]", "name the variables"], options=ReadOptions(ignore=[1]))


def test_a_numeric_column_with_one_text_field_is_refused(tmp_path):
    # a text column (text in its first row) is left out; a numeric one with a stray
    # text field is an error, not a silently dropped column
    path = csv(tmp_path, "time_s,actual_um,temp\n0,1,20.5\n0.001,2,n/a\n")
    refused(path, ["column temp", "data row 2 (line 3)", "'n/a'"])


def test_mapped_text_column_is_refused(tmp_path):
    path = csv(tmp_path, "time_s,pos\n0,high\n0.001,low\n")
    refused(path, ["column pos (read as actual_um)", "data row 1 (line 2)", "'high'"], mapping={"pos": "actual_um"})


def test_bad_field_late_in_a_long_file_is_found_in_one_block(tmp_path):
    n = 200_000
    lines = [f"{k * 1e-4!r},{k % 7}" for k in range(n)]
    lines[-1] = lines[-1].split(",")[0] + ",oops"
    path = csv(tmp_path, "time_s,actual_um\n" + "\n".join(lines) + "\n", "long.csv")
    refused(path, ["column actual_um", f"data row {n} (line {n + 1})", "'oops'"])


def test_wrong_field_count_in_a_later_block(tmp_path):
    n = 70_000
    lines = [f"{k * 1e-4!r},1" for k in range(n)]
    lines[66_000] += ",3"
    path = csv(tmp_path, "time_s,actual_um\n" + "\n".join(lines) + "\n", "w.csv")
    refused(path, ["data row 66001 (line 66002)", "3 fields", "2 columns"])


@pytest.mark.slow
def test_bad_last_row_costs_little_memory(tmp_path):
    # 300k rows (7.2 MB as float64): the old row-by-row explanation held every field as a
    # Python string (about 100 MB traced); block-wise parsing stays near the result's size
    import tracemalloc

    n = 300_000
    lines = [f"{k * 1e-4!r},{k % 7}.25,{k % 11}.5" for k in range(n)]
    lines[-1] = lines[-1].rsplit(",", 1)[0] + ",oops"
    path = csv(tmp_path, "time_s,actual_um,reference_um\n" + "\n".join(lines) + "\n", "m.csv")
    del lines
    tracemalloc.start()
    try:
        refused(path, ["column reference_um", f"data row {n} (line {n + 1})", "'oops'"])
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 40e6, f"peak {peak / 1e6:.0f} MB"


def test_unnamed_column_and_ignored_mapped_column(tmp_path):
    path = csv(tmp_path, "time_s,actual_um,\n0,1,\n0.001,2,\n")
    refused(
        path, ["header (line 1) column 3 has no name", "ignore=(3,)"], suggest={"ignore": "3", "columns": "NAME,..."}
    )
    path = csv(tmp_path, "t,y\n0,1\n0.001,2\n", "b.csv")
    refused(
        path, ["column y is both ignored and mapped"], options=ReadOptions(mapping="t=time_s,y=actual_um", ignore="y")
    )


# --------------------------------------------------------------------------- property


def _layout_cases():
    from hypothesis import strategies as st

    values = st.floats(min_value=-500, max_value=500, allow_nan=False, allow_subnormal=False)
    return st.fixed_dictionaries(
        {
            "actual": st.lists(values, min_size=2, max_size=30),
            "delimiter": st.sampled_from([",", ";", "\t", " "]),
            "comma": st.booleans(),
            "unit": st.sampled_from(["um", "mm", "nm"]),
            "header": st.booleans(),
        }
    )


def test_any_layout_reads_back_what_was_written(tmp_path_factory):
    from hypothesis import HealthCheck, given, settings

    scale = {"um": 1.0, "mm": 1e-3, "nm": 1e3}

    @settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(_layout_cases())
    def check(case):
        y = np.array(case["actual"])
        if 0 < np.abs(y).max() < 1e-2:  # below 1 nm in every unit tried: refused, rightly
            return
        n = y.size
        t = np.arange(n) * 1e-3
        comma = case["comma"] and case["delimiter"] != ","
        d = case["delimiter"]

        def fmt(v):
            text = repr(float(v))
            return text.replace(".", ",") if comma else text

        lines = [d.join(["time_s", "actual_um"])] if case["header"] else []
        lines += [d.join([fmt(a), fmt(b * scale[case["unit"]])]) for a, b in zip(t, y, strict=True)]
        path = tmp_path_factory.mktemp("p") / "x.txt"
        path.write_text("\n".join(lines) + "\n")
        opts = ReadOptions(columns=None if case["header"] else "time_s,actual_um", units={"actual": case["unit"]})
        tr = read_trajectory(path, options=opts)
        np.testing.assert_allclose(tr["actual"], y, rtol=1e-12, atol=1e-12)
        assert tr.dt == pytest.approx(1e-3, rel=1e-9)

    check()


def test_hdf5_units_attributes_refused_when_unknown_or_contradicted(tmp_path):
    path = tmp_path / "a.h5"
    with h5py.File(path, "w") as f:
        f["time_s"] = np.arange(3) * 1e-3
        f["actual_um"] = np.array([1.0, 2.0, 3.0])
        f["actual_um"].attrs["units"] = "micron"
    refused(path, ["dataset actual_um", "'micron'", "units={'actual': UNIT}"], suggest={"units": "actual=UNIT"})
    assert read_trajectory(path, options=ReadOptions(units={"actual": "um"}))["actual"][2] == 3.0
    with h5py.File(path, "a") as f:
        f["actual_um"].attrs["units"] = "mm"
    refused(path, ["actual_um", "mm", "actual=nm"], options=ReadOptions(units={"actual": "nm"}))
