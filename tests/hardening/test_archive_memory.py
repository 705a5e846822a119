"""Array files that declare far more data than they hold: read only what is needed, within budget.

Each file declares 1e12 samples (8 TB of float64) in one member while the file
itself is a few kB. A member that is not needed must not be read at all: the
read (and ``piezotrack inspect``) finishes in seconds and well under 500 MB,
measured in a fresh subprocess. A member that is needed is refused in one line
before anything is allocated, never a MemoryError.

MAT v5 stores dimensions as int32, so its "1e12" member is a 1e6 x 1e6 matrix and
its needed member a vector of 2e9 samples (the most a v5 vector can declare).
"""

from __future__ import annotations

import io
import json
import struct
import subprocess
import sys
import textwrap
import zipfile
import zlib

import h5py
import numpy as np
import pytest
import scipy.io

from piezotrack.errors import DataError
from piezotrack.io import read_trajectories
from piezotrack.io.budget import MAX_READ_BYTES, Budget
from piezotrack.io.inspect import inspect_file

N = 50
DT = 1e-4
HUGE = 10**12
SECONDS = 5.0  # generous: the honest read takes milliseconds
MAX_RSS_MB = 500.0


def _signals():
    t = np.arange(N) * DT
    return {"time_s": t, "reference_um": 10 + np.sin(t * 100), "actual_um": 10 + np.sin(t * 100 - 0.1)}


# --------------------------------------------------------------------------- file builders


def _npy(shape, descr="<f8", data=b"\0" * 64) -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": descr, "fortran_order": False, "shape": shape})
    return buf.getvalue() + data


def write_npz(path, huge: str, shape=(HUGE,), compression=zipfile.ZIP_DEFLATED, descr="<f8"):
    """An .npz of real signals plus members ``huge`` (comma-separated) whose headers declare ``shape``."""
    huge_names = huge.split(",")
    with zipfile.ZipFile(path, "w", compression) as zf:
        for name, values in _signals().items():
            if name not in huge_names:
                buf = io.BytesIO()
                np.save(buf, values)
                zf.writestr(f"{name}.npy", buf.getvalue())
        for name in huge_names:
            zf.writestr(f"{name}.npy", _npy(shape, descr))


def _mat_elements(raw: bytes):
    """(offset, length) of each top-level data element of a MAT v5 file."""
    pos, out = 128, []
    while pos < len(raw):
        _, nbytes = struct.unpack_from("<II", raw, pos)
        out.append((pos, 8 + nbytes + (-nbytes % 8)))
        pos = out[-1][0] + out[-1][1]
    return out


def write_mat5(path, huge: str, dims, *, compress: bool):
    """A MAT v5 file whose variable ``huge`` declares ``dims`` (patched in; its data stays tiny)."""
    values = {k: v.reshape(1, -1) for k, v in _signals().items()}
    if huge not in values:
        values[huge] = np.zeros((2, 3))
    mark = (2, 3) if huge not in _signals() else (1, N)
    buf = io.BytesIO()
    scipy.io.savemat(buf, values, do_compression=False, oned_as="row")
    raw = buf.getvalue()
    parts = [raw[:128]]
    for offset, length in _mat_elements(raw):
        element = raw[offset : offset + length]
        if struct.pack("<II", 1, len(huge)) + huge.encode() in element:  # its array-name subelement
            old = struct.pack("<IIii", 5, 8, *mark)
            assert old in element
            element = element.replace(old, struct.pack("<IIii", 5, 8, *dims), 1)
        if compress:
            packed = zlib.compress(element)
            element = struct.pack("<II", 15, len(packed)) + packed  # no padding after compressed data
        parts.append(element)
    path.write_bytes(b"".join(parts))


def write_h5(path, huge: str, *, matlab: bool = False, groups: bool = False):
    """HDF5 (or a v7.3 MAT-file) with real signals and a gzip dataset ``huge`` of 1e12 samples."""
    with h5py.File(path, "w") as f:
        for g in ("run1", "run2") if groups else ("",):
            where = f.require_group(g) if g else f
            for name, values in _signals().items():
                if name != huge:
                    data = values.reshape(-1, 1) if matlab else values
                    where.create_dataset(name, data=data)
                    if matlab:
                        where[name].attrs["MATLAB_class"] = np.bytes_(b"double")
            if not groups or g == "run1":  # in one group only: not common, not needed
                shape = (HUGE, 1) if matlab else (HUGE,)
                where.create_dataset(huge, shape=shape, dtype="f8", chunks=(2**20,) + shape[1:], compression="gzip")
                if matlab:
                    where[huge].attrs["MATLAB_class"] = np.bytes_(b"double")


# --------------------------------------------------------------------------- the cases

UNNEEDED = [
    ("big.npz", lambda p: write_npz(p, "big")),
    ("big2d.npz", lambda p: write_npz(p, "big", shape=(10**6, 10**6))),
    ("stored.npz", lambda p: write_npz(p, "big", compression=zipfile.ZIP_STORED)),
    ("pickled.npz", lambda p: write_npz(p, "notes", shape=(HUGE,), descr="|O")),
    ("v5.mat", lambda p: write_mat5(p, "big", (10**6, 10**6), compress=False)),
    ("v7.mat", lambda p: write_mat5(p, "big", (10**6, 10**6), compress=True)),
    ("v73.mat", lambda p: write_h5(p, "big", matlab=True)),
    ("root.h5", lambda p: write_h5(p, "big")),
    ("groups.h5", lambda p: write_h5(p, "big", groups=True)),
]

NEEDED = [
    ("need.npz", lambda p: write_npz(p, "actual_um"), "actual_um"),
    ("need_time.npz", lambda p: write_npz(p, "time_s"), "time_s"),
    ("need_all.npz", lambda p: write_npz(p, "time_s,reference_um,actual_um"), "time_s"),
    ("need_v5.mat", lambda p: write_mat5(p, "actual_um", (1, 2_000_000_000), compress=False), "actual_um"),
    ("need_v7.mat", lambda p: write_mat5(p, "actual_um", (1, 2_000_000_000), compress=True), "actual_um"),
    ("need_v73.mat", lambda p: write_h5(p, "actual_um", matlab=True), "actual_um"),
    ("need.h5", lambda p: write_h5(p, "actual_um"), "actual_um"),
]

CHILD = textwrap.dedent(
    """
    import json, resource, sys, time
    from piezotrack.cli import main
    from piezotrack.io import read_trajectories
    path = sys.argv[1]
    start = time.perf_counter()
    trajectories = read_trajectories(path, required=("reference", "actual"))
    rc = main(["inspect", path])
    elapsed = time.perf_counter() - start
    # the peak of this process image: VmHWM starts afresh at exec, while ru_maxrss keeps the peak of the
    # process it was forked from (a pytest process grown to gigabytes by the tests before)
    try:
        with open("/proc/self/status") as status:
            rss_mb = next(int(line.split()[1]) for line in status if line.startswith("VmHWM:")) / 1024
    except (OSError, StopIteration):
        rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps({"n": [t.n for t in trajectories], "rc": rc, "seconds": elapsed, "rss_mb": rss_mb}))
    """
)


@pytest.mark.parametrize(("name", "build"), UNNEEDED, ids=[c[0] for c in UNNEEDED])
def test_a_huge_member_not_needed_is_not_read(tmp_path, name, build):
    path = tmp_path / name
    build(path)
    assert path.stat().st_size < 1 << 20
    done = subprocess.run([sys.executable, "-c", CHILD, str(path)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    lines = done.stdout.strip().splitlines()
    result = json.loads(lines[-1])
    assert result["rc"] == 0
    assert set(result["n"]) == {N}
    assert result["seconds"] < SECONDS, result
    assert result["rss_mb"] < MAX_RSS_MB, result
    assert "ignored" in done.stdout  # inspect lists the member, from its header only


@pytest.mark.parametrize(("name", "build", "member"), NEEDED, ids=[c[0] for c in NEEDED])
def test_a_huge_member_needed_is_refused_in_one_line(tmp_path, name, build, member):
    path = tmp_path / name
    build(path)
    with pytest.raises(DataError) as info:
        read_trajectories(path, required=("reference", "actual"))
    message = str(info.value)
    assert "\n" not in message and str(path) in message and member in message
    assert "declares" in message or "has shape" in message  # the budget, or the lengths, refuse it
    with pytest.raises(DataError):
        inspect_file(path)


def test_the_cli_refuses_a_needed_huge_member_with_exit_2(tmp_path):
    path = tmp_path / "need.h5"
    write_h5(path, "actual_um")
    code = f"import sys; from piezotrack.cli import main; sys.exit(main(['inspect', {str(path)!r}]))"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert "MemoryError" not in done.stderr and "Traceback" not in done.stderr
    assert done.stderr.strip().count("\n") <= 1 and "actual_um" in done.stderr


def test_all_needed_members_huge_is_the_budget_refusal(tmp_path):
    path = tmp_path / "all.npz"
    write_npz(path, "time_s,reference_um,actual_um")
    with pytest.raises(DataError, match=r"variable time_s declares shape \(1000000000000,\).*GiB"):
        read_trajectories(path)


def test_the_budget_adds_up_the_arrays_of_one_file(tmp_path):
    budget = Budget(tmp_path / "x.npz", limit=1000)
    budget.charge("variable a", (40,), np.dtype("f8"))  # 40 * 16 = 640 bytes
    with pytest.raises(DataError, match="variable b declares shape"):
        budget.charge("variable b", (40,), np.dtype("f8"))
    assert MAX_READ_BYTES >= 1 << 30
