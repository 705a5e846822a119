"""Lab exports read through ReadOptions give the same Trajectory as piezotrack's own CSV.

Each test writes an export the way lab software does (no header and an index column,
time in ms, positions in mm, ';' with decimal commas, tabs, whitespace, HDF5 groups,
no time column) from the same data, and compares with the plain CSV read back.
"""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from piezotrack.errors import ConfigError
from piezotrack.io import ReadOptions, read_trajectories, read_trajectory, write_trajectories
from piezotrack.io.layout import parse_units
from piezotrack.trajectory import Trajectory

RATE = 5000.0  # Hz: 5 kHz, not the twin's 10 kHz
DT = 1 / RATE


@pytest.fixture
def data():
    """t (s), reference and actual (um), voltage (V) of one 60-sample trajectory."""
    rng = np.random.default_rng(7)
    n = 60
    t = 0.1 + DT * np.arange(n)
    reference = 15 + 10 * np.sin(np.arange(n) / 6.0)
    actual = reference + rng.normal(0, 0.05, n)
    voltage = 40 + 30 * np.sin(np.arange(n) / 6.0 - 0.2)
    return t, reference, actual, voltage


@pytest.fixture
def plain(tmp_path, data):
    """The same data in piezotrack's own CSV, read back."""
    t, r, y, u = data
    tr = Trajectory(DT, {"reference": r, "actual": y, "voltage": u}, t0=float(t[0]), name="x")
    path = tmp_path / "plain.csv"
    write_trajectories(path, [tr])
    return read_trajectory(path)


def assert_like(plain: Trajectory, other: Trajectory, *, exact: bool = False, t0=True):
    assert set(other.signals) == set(plain.signals)
    for key in plain.signals:
        if exact:
            assert other[key].tobytes() == plain[key].tobytes(), key
        else:
            np.testing.assert_allclose(other[key], plain[key], rtol=1e-12, atol=0, err_msg=key)
    assert other.dt == pytest.approx(plain.dt, rel=1e-9)
    if t0:
        assert other.t0 == pytest.approx(plain.t0, rel=1e-9)


def write_rows(path, rows, delimiter=",", header=None, decimal="."):
    def fmt(v):
        text = repr(float(v)) if not isinstance(v, str) else v
        return text.replace(".", ",") if decimal == "," and not isinstance(v, str) else text

    lines = [] if header is None else [delimiter.join(header)]
    lines += [delimiter.join(fmt(v) for v in row) for row in rows]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def test_headerless_with_index_column(tmp_path, data, plain):
    t, r, y, u = data
    rows = [[str(k + 1), *vals] for k, vals in enumerate(zip(t, r, y, u, strict=True))]
    path = write_rows(tmp_path / "export.csv", rows)
    opts = ReadOptions(columns="index,time_s,reference_um,actual_um,voltage_V", ignore="index")
    assert_like(plain, read_trajectory(path, options=opts), exact=True)
    by_number = ReadOptions(columns="n,time_s,reference_um,actual_um,voltage_V", ignore=[1])
    assert_like(plain, read_trajectory(path, options=by_number), exact=True)


def test_header_row_with_unnamed_index_column(tmp_path, data, plain):
    # pandas' to_csv writes an empty first header field over its index
    t, r, y, u = data
    rows = [[str(k), *vals] for k, vals in enumerate(zip(t, r, y, u, strict=True))]
    path = write_rows(tmp_path / "pandas.csv", rows, header=["", "time_s", "reference_um", "actual_um", "voltage_V"])
    assert_like(plain, read_trajectory(path, options=ReadOptions(ignore="1")), exact=True)


@pytest.mark.parametrize("how", ["option", "suffix"])
def test_time_in_ms(tmp_path, data, plain, how):
    t, r, y, u = data
    rows = list(zip(t * 1e3, r, y, u, strict=True))
    name = "t" if how == "option" else "time_ms"
    path = write_rows(tmp_path / "ms.csv", rows, header=[name, "reference_um", "actual_um", "voltage_V"])
    opts = ReadOptions(mapping={"t": "time_s"}, time_unit="ms") if how == "option" else None
    tr = read_trajectory(path, options=opts, expected_rate_hz=RATE)
    assert_like(plain, tr, exact=True)


def test_time_in_us(tmp_path, data, plain):
    t, r, y, u = data
    path = write_rows(
        tmp_path / "us.csv",
        list(zip(t * 1e6, r, y, u, strict=True)),
        header=["time_s", "reference_um", "actual_um", "voltage_V"],
    )
    assert_like(plain, read_trajectory(path, options=ReadOptions(time_unit="us")), exact=True)


@pytest.mark.parametrize("how", ["option", "suffix", "mapped suffix"])
def test_positions_in_mm_voltage_in_mv(tmp_path, data, plain, how):
    t, r, y, u = data
    rows = list(zip(t, r / 1e3, y / 1e3, u * 1e3, strict=True))
    if how == "option":
        header = ["time_s", "reference_um", "actual_um", "voltage_V"]
        opts = ReadOptions(units={"reference": "mm", "actual": "mm", "voltage": "mV"})
    elif how == "suffix":
        header = ["time_s", "reference_mm", "actual_mm", "voltage_mV"]
        opts = None
    else:
        header = ["time_s", "r", "pos", "u"]
        opts = ReadOptions(mapping="r=reference_mm,pos=actual_mm,u=voltage_mV")
    path = write_rows(tmp_path / "mm.csv", rows, header=header)
    assert_like(plain, read_trajectory(path, options=opts))


def test_positions_in_m_and_nm(tmp_path, data, plain):
    t, r, y, u = data
    path = write_rows(
        tmp_path / "m.csv",
        list(zip(t, r / 1e6, y * 1e3, u, strict=True)),
        header=["time_s", "reference_um", "actual_um", "voltage_V"],
    )
    opts = ReadOptions(units=parse_units("reference=m,actual_um=nm"))
    assert_like(plain, read_trajectory(path, options=opts))


def test_micro_sign_is_um(tmp_path, data, plain):
    t, r, y, u = data
    path = write_rows(
        tmp_path / "mu.csv",
        list(zip(t, r, y, u, strict=True)),
        header=["time_s", "reference_um", "actual_um", "voltage_V"],
    )
    opts = ReadOptions(units={"actual": "µm", "reference": "μm"})
    assert_like(plain, read_trajectory(path, options=opts), exact=True)


@pytest.mark.parametrize("decimal", [None, ","])  # detected, or given
def test_semicolon_and_decimal_comma(tmp_path, data, plain, decimal):
    t, r, y, u = data
    path = write_rows(
        tmp_path / "de.csv",
        list(zip(t, r, y, u, strict=True)),
        delimiter=";",
        header=["time_s", "reference_um", "actual_um", "voltage_V"],
        decimal=",",
    )
    assert ";" in path.read_text().splitlines()[1] and "," in path.read_text().splitlines()[1]
    tr = read_trajectory(path, options=ReadOptions(decimal=decimal))
    assert_like(plain, tr, exact=True)


def test_semicolon_decimal_comma_with_ids(tmp_path, data, plain):
    # ids go through their own converter, so a comma in an id survives the decimal comma
    t, r, y, u = data
    rows = [["a,1", *v] for v in zip(t, r, y, u, strict=True)]
    path = write_rows(
        tmp_path / "ids.csv",
        rows,
        delimiter=";",
        decimal=",",
        header=["trajectory", "time_s", "reference_um", "actual_um", "voltage_V"],
    )
    (tr,) = read_trajectories(path)
    assert tr.name == "a,1"
    assert_like(plain, tr, exact=True)


@pytest.mark.parametrize(
    ("delimiter", "given"), [("\t", None), ("\t", "tab"), (" ", None), ("   ", "whitespace"), (";", ";")]
)
def test_tab_and_whitespace(tmp_path, data, plain, delimiter, given):
    t, r, y, u = data
    path = write_rows(
        tmp_path / "tab.txt",
        list(zip(t, r, y, u, strict=True)),
        delimiter=delimiter,
        header=["time_s", "reference_um", "actual_um", "voltage_V"],
    )
    tr = read_trajectory(path, options=ReadOptions(delimiter=given))
    assert_like(plain, tr, exact=True)


def test_no_time_column_with_rate(tmp_path, data, plain):
    _, r, y, u = data
    path = write_rows(
        tmp_path / "norate.csv", list(zip(r, y, u, strict=True)), header=["reference_um", "actual_um", "voltage_V"]
    )
    tr = read_trajectory(path, options=ReadOptions(rate_hz=RATE))
    assert_like(plain, tr, exact=True, t0=False)
    assert tr.t0 == 0.0 and tr.rate_hz == pytest.approx(RATE, rel=1e-12)


def test_no_time_column_with_rate_and_ids_restarts_time(tmp_path):
    path = tmp_path / "ids.csv"
    path.write_text("trajectory,actual_um\na,1\na,2\nb,3\nb,4\nb,5\n")
    a, b = read_trajectories(path, options=ReadOptions(rate_hz=1000))
    assert (a.n, b.n, a.t0, b.t0) == (2, 3, 0.0, 0.0)
    assert b.dt == pytest.approx(1e-3, rel=1e-12)


def test_rate_agreeing_with_time_column_passes(tmp_path, plain):
    path = tmp_path / "p.csv"
    write_trajectories(path, [plain])
    assert_like(plain, read_trajectory(path, options=ReadOptions(rate_hz=RATE)), exact=True)


def test_hdf5_groups_are_trajectories(tmp_path, data):
    t, r, y, u = data
    first = Trajectory(DT, {"reference": r, "actual": y}, t0=float(t[0]), name="run1")
    second = Trajectory(DT, {"reference": r[:40] + 1, "actual": y[:40] - 1}, name="run2")
    csv_path = tmp_path / "two.csv"
    write_trajectories(csv_path, [first, second])
    expect = read_trajectories(csv_path)
    h5 = tmp_path / "runs.h5"
    with h5py.File(h5, "w") as f:
        for tr in (first, second):
            g = f.create_group(tr.name)
            g["t"] = tr.time[:, None]  # (n, 1)
            g["r"] = tr["reference"][None, :]  # (1, n)
            g["y"] = tr["actual"]
            g.attrs["note"] = "attributes are not read"
    got = read_trajectories(h5, options=ReadOptions(mapping="t=time_s,r=reference_um,y=actual_um"))
    assert [g.name for g in got] == ["run1", "run2"]
    for a, b in zip(expect, got, strict=True):
        assert_like(a, b, exact=True)


def test_hdf5_root_datasets_and_paths(tmp_path, data, plain):
    t, r, y, u = data
    h5 = tmp_path / "root.hdf5"
    with h5py.File(h5, "w") as f:
        f["time_s"], f["reference_um"], f["actual_um"], f["voltage_V"] = t, r, y, u
        f["label"] = np.bytes_("a string is left out")
    assert_like(plain, read_trajectory(h5), exact=True)
    nested = tmp_path / "nested.h5"
    with h5py.File(nested, "w") as f:
        f["/exp/2024/run1/t_ms"] = t * 1e3
        f["/exp/2024/run1/ref"] = r / 1e3
        f["/exp/2024/run1/y"] = y / 1e3
        f["/exp/2024/run1/u"] = u
        f["/exp/2024/other"] = np.zeros(3)
    opts = ReadOptions(
        mapping="/exp/2024/run1/t_ms=time_ms,/exp/2024/run1/ref=reference_um,"
        "/exp/2024/run1/y=actual_um,/exp/2024/run1/u=voltage_V",
        units={"reference": "mm", "actual": "mm"},
    )
    tr = read_trajectory(nested, options=opts)
    assert tr.name == "nested"
    assert_like(plain, tr)


def test_text_column_is_left_out(tmp_path, data, plain):
    t, r, y, u = data
    rows = [[*v, "ok" if k % 2 else "saturated"] for k, v in enumerate(zip(t, r, y, u, strict=True))]
    path = write_rows(
        tmp_path / "notes.csv", rows, header=["time_s", "reference_um", "actual_um", "voltage_V", "status"]
    )
    assert_like(plain, read_trajectory(path), exact=True)


def test_header_replaced_by_columns(tmp_path, data, plain):
    t, r, y, u = data
    path = write_rows(
        tmp_path / "odd.csv",
        list(zip(t, r, y, u, strict=True)),
        header=["Time [s]", "Ref. pos. [um]", "Pos. [um]", "U [V]"],
    )
    opts = ReadOptions(columns=["time_s", "reference_um", "actual_um", "voltage_V"])
    assert_like(plain, read_trajectory(path, options=opts), exact=True)


def test_many_blocks_with_blank_lines(tmp_path):
    # more rows than one np.loadtxt block, blank lines among them: rows and lines still match
    n = 150_000
    t = np.arange(n) * 1e-4
    y = (np.arange(n) % 100) * 0.01
    body = "\n".join(f"{a!r},{b!r}" for a, b in zip(t.tolist(), y.tolist(), strict=True)).split("\n")
    body.insert(70_000, "   ")
    path = tmp_path / "long.csv"
    path.write_text("time_s,actual_um\n" + "\n".join(body) + "\n")
    tr = read_trajectory(path)
    assert tr.n == n and tr["actual"].tobytes() == y.tobytes()


def test_options_are_checked():
    for kwargs in (
        {"delimiter": "|"},
        {"decimal": ";"},
        {"decimal": ",", "delimiter": ","},
        {"time_unit": "min"},
        {"rate_hz": 0},
        {"units": {"actual": "inch"}},
        {"units": {"temperature": "K"}},
        {"units": {"time": "ms"}},
        {"columns": "a,,b"},
        {"columns": "a,a"},
        {"ignore": "0"},
        {"mapping": "y=actual"},
    ):
        with pytest.raises(ConfigError):
            ReadOptions(**kwargs)


def test_mapping_keyword_and_options_mapping(tmp_path, plain):
    path = tmp_path / "m.csv"
    path.write_text("t,y\n0,1\n0.001,2\n")
    a = read_trajectory(path, mapping={"t": "time_s", "y": "actual_um"})
    b = read_trajectory(path, options=ReadOptions(mapping={"t": "time_s", "y": "actual_um"}))
    assert a["actual"].tolist() == b["actual"].tolist() == [1.0, 2.0]
    with pytest.raises(ConfigError, match="given twice"):
        read_trajectory(path, mapping={"t": "time_s"}, options=ReadOptions(mapping={"y": "actual_um"}))


def test_excel_sep_line_bom_and_crlf(tmp_path):
    path = tmp_path / "excel.csv"
    path.write_bytes("\ufeffsep=;\r\ntime_s;actual_um\r\n0;1,5\r\n0,001;2,5\r\n".encode())
    tr = read_trajectory(path)
    assert tr["actual"].tolist() == [1.5, 2.5] and tr.dt == pytest.approx(1e-3)
    headerless = tmp_path / "h.csv"
    headerless.write_text("sep=,\n0,1\n0.001,2\n")
    tr = read_trajectory(headerless, options=ReadOptions(columns="time_s,actual_um"))
    assert tr["actual"].tolist() == [1.0, 2.0]


def test_trailing_delimiter_column_is_skipped_by_number(tmp_path):
    path = tmp_path / "trail.csv"
    path.write_text("time_s,actual_um,\n0,1,\n0.001,2,\n")
    assert read_trajectory(path, options=ReadOptions(ignore=[3]))["actual"].tolist() == [1.0, 2.0]


def test_npz_and_mat_without_time_column(tmp_path, data, plain):
    import scipy.io

    _, r, y, u = data
    npz = tmp_path / "a.npz"
    np.savez(npz, Ts=np.float64(DT), reference_um=r, actual_um=y, voltage_V=u)
    assert_like(plain, read_trajectory(npz, options=ReadOptions(rate_hz=RATE)), exact=True, t0=False)
    mat = tmp_path / "a.mat"
    scipy.io.savemat(mat, {"Ts": DT, "r": r / 1e3, "y": y / 1e3, "u": u})
    opts = ReadOptions(mapping="r=reference_mm,y=actual_mm,u=voltage_V", rate_hz=RATE)
    assert_like(plain, read_trajectory(mat, options=opts), t0=False)


def test_hdf5_units_attributes(tmp_path, data, plain):
    t, r, y, u = data
    h5 = tmp_path / "attrs.h5"
    with h5py.File(h5, "w") as f:
        for name, values, unit in (
            ("time_s", t * 1e3, "ms"),
            ("reference_um", r / 1e3, b"mm"),
            ("actual_um", y / 1e3, "mm"),
            ("voltage_V", u * 1e3, "mV"),
        ):
            f[name] = values
            f[name].attrs["units"] = unit
    assert_like(plain, read_trajectory(h5))
