"""Adversarial model files: each is refused quickly, with a ModelFileError, before anything large is built or read."""

from __future__ import annotations

import io
import json
import math
import time
import tracemalloc
import zipfile

import numpy as np
import pytest

from piezotrack.baselines.identify import load_feedforward
from piezotrack.errors import ModelFileError
from piezotrack.learn import model_file
from piezotrack.learn.features import FeatureSpec
from piezotrack.learn.model import Envelope, InverseModel
from piezotrack.learn.model_file import load_model, save_model
from piezotrack.learn.networks import build_network


@pytest.fixture
def saved(tmp_path):
    spec = FeatureSpec("pos+vel", 2, 2, 10)
    net = build_network("lstm", spec.n_inputs, seed=0, hidden=4, layers=2, dropout=0.1, skip=False)
    path = tmp_path / "m.ptk"
    save_model(path, InverseModel(net.eval(), spec, 1e-4, (-5.0, 65.0), 5000.0, Envelope((0.0, 60.0), 2e3, 1e6)))
    return path


def members_of(path) -> dict[str, bytes]:
    with zipfile.ZipFile(path) as zf:
        return {i.filename: zf.read(i) for i in zf.infolist()}


def write_members(path, members, compress=None) -> None:
    with zipfile.ZipFile(path, "w", zipfile.ZIP_STORED) as zf:
        for name, data in members.items():
            zf.writestr(name, data, compress_type=(compress or {}).get(name, zipfile.ZIP_STORED))


def edited(src, dst, edit, *, resign=True):
    members = members_of(src)
    desc = json.loads(np.load(io.BytesIO(members["model.json.npy"])).tobytes())
    new = edit(desc)
    desc = desc if new is None else new
    if resign and isinstance(desc, dict):
        arrays = {k[:-4]: np.load(io.BytesIO(v)) for k, v in members.items() if k.startswith("w/")}
        desc["sha256"] = model_file._digest(desc, arrays)
    buffer = io.BytesIO()
    np.save(buffer, np.frombuffer(json.dumps(desc).encode(), dtype=np.uint8))
    members["model.json.npy"] = buffer.getvalue()
    write_members(dst, members)
    return dst


def refused_quickly(path, match, *, seconds=2.0, peak_bytes=20 << 20):
    """Loading ``path`` raises ModelFileError matching ``match``, fast and without large allocations."""
    tracemalloc.start()
    start = time.perf_counter()
    try:
        with pytest.raises(ModelFileError, match=match) as info:
            load_model(path)
        elapsed = time.perf_counter() - start
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert elapsed < seconds, f"took {elapsed:.2f} s"
    assert peak < peak_bytes, f"allocated {peak / 1e6:.1f} MB"
    assert str(path) in str(info.value)
    return str(info.value)


def _hyper(key, value):
    def edit(d):
        d["network"]["hyper"][key] = value
    return edit


def _top(key, value):
    def edit(d):
        d[key] = value
    return edit


def _env(key, value):
    def edit(d):
        d["envelope"][key] = value
    return edit


PROBE_CASES = {
    "negative rate limit": (_top("rate_limit_um_s", -969.0), "rate_limit_um_s"),
    "NaN rate limit": (_top("rate_limit_um_s", math.nan), "rate_limit_um_s"),
    "NaN envelope": (_env("velocity_um_s", math.nan), "envelope.velocity_um_s"),
    "NaN envelope position": (_env("position_um", [math.nan, 60.0]), "envelope.position_um"),
    "list instead of object": (lambda d: [d], "must be an object"),
    "rate 0": (_top("loop_rate_hz", 0), "loop_rate_hz"),
    "rate a string": (_top("loop_rate_hz", "10000"), "loop_rate_hz"),
    "dropout 5": (_hyper("dropout", 5), "dropout"),
    "hidden -1": (_hyper("hidden", -1), "hidden"),
    "3-element stroke": (_top("stroke_um", [0, 1, 2]), "stroke_um"),
    "decimation 10.5": (lambda d: d["features"].update(decimation=10.5), "decimation"),
    "layers 1e5": (_hyper("layers", 100000), "layers"),
    "layers 1e5 as float": (_hyper("layers", 1e5), "layers"),
    "hidden 1e6": (_hyper("hidden", 10**6), "hidden"),
    "envelope a string": (_top("envelope", "wide"), "envelope"),
    "features null": (_top("features", None), "features"),
}


@pytest.mark.parametrize("case", list(PROBE_CASES))
def test_probe_defects_are_refused_quickly(saved, tmp_path, case, monkeypatch):
    edit, named = PROBE_CASES[case]
    built = []
    real = model_file.build_network
    monkeypatch.setattr(model_file, "build_network", lambda *a, **k: built.append(k) or real(*a, **k))
    message = refused_quickly(edited(saved, tmp_path / "bad.ptk", edit), named)
    assert not built, f"a network was built before refusing: {built}"
    assert "must" in message or "expected" in message  # says what would be right


def test_a_changed_loop_rate_is_refused(saved, tmp_path):
    def rate(d):
        d["loop_rate_hz"], d["model_rate_hz"] = 20000.0, 2000.0

    refused_quickly(edited(saved, tmp_path / "bad.ptk", rate, resign=False), "sha256")
    refused_quickly(edited(saved, tmp_path / "bad2.ptk", _top("loop_rate_hz", 20000.0), resign=False), "model_rate_hz")


def test_npy_renamed_ptk(tmp_path):
    path = tmp_path / "weights.ptk"
    with open(path, "wb") as handle:
        np.save(handle, np.zeros(1000))
    refused_quickly(path, "not a piezotrack model")


def test_compressed_zip_bomb_member_is_not_decompressed(saved, tmp_path):
    members = members_of(saved)
    members["w/head.bias.npy"] = b"\0" * (64 << 20)  # 64 MB of zeros, about 64 kB deflated
    bomb = tmp_path / "bomb.ptk"
    write_members(bomb, members, compress={"w/head.bias.npy": zipfile.ZIP_DEFLATED})
    assert bomb.stat().st_size < 2 << 20
    members.clear()
    refused_quickly(bomb, "compressed")


def test_oversized_stored_member_is_refused_from_the_directory(saved, tmp_path):
    members = members_of(saved)
    buffer = io.BytesIO()
    np.save(buffer, np.zeros(4 << 20, dtype=np.float32))  # 16 MB where 4 bytes are described
    members["w/head.bias.npy"] = buffer.getvalue()
    big = tmp_path / "big.ptk"
    write_members(big, members)
    refused_quickly(big, "head.bias.*refusing to read")


def test_oversized_description_is_refused(saved, tmp_path):
    members = members_of(saved)
    buffer = io.BytesIO()
    np.save(buffer, np.full(8 << 20, ord(" "), dtype=np.uint8))
    members["model.json.npy"] = buffer.getvalue()
    write_members(tmp_path / "big.ptk", members)
    refused_quickly(tmp_path / "big.ptk", "model.json is .* bytes")


def test_unknown_and_missing_members(saved, tmp_path):
    members = members_of(saved)
    members["w/evil.npy"] = members["w/head.bias.npy"]
    write_members(tmp_path / "extra.ptk", members)
    refused_quickly(tmp_path / "extra.ptk", "unexpected archive members.*w/evil")
    members = members_of(saved)
    del members["w/head.bias.npy"]
    write_members(tmp_path / "missing.ptk", members)
    refused_quickly(tmp_path / "missing.ptk", "missing")


def test_wrong_weight_shape_and_nan_weight(saved, tmp_path):
    members = members_of(saved)
    buffer = io.BytesIO()
    np.save(buffer, np.zeros((2,), dtype=np.float32))
    members["w/head.bias.npy"] = buffer.getvalue()
    write_members(tmp_path / "shape.ptk", members)
    refused_quickly(tmp_path / "shape.ptk", r"head.bias .*shape \(2,\)")
    members = members_of(saved)
    buffer = io.BytesIO()
    np.save(buffer, np.array([np.nan], dtype=np.float32))
    members["w/head.bias.npy"] = buffer.getvalue()
    write_members(tmp_path / "nan.ptk", members)
    refused_quickly(tmp_path / "nan.ptk", "NaN")


def test_pickled_member_is_refused(saved, tmp_path):
    members = members_of(saved)
    buffer = io.BytesIO()
    np.save(buffer, np.array([{"a": 1}], dtype=object), allow_pickle=True)
    members["w/head.bias.npy"] = buffer.getvalue()
    write_members(tmp_path / "pickle.ptk", members)
    refused_quickly(tmp_path / "pickle.ptk", "head.bias")


def test_feedforward_loader_refuses_the_same_defects(saved, tmp_path):
    with pytest.raises(ModelFileError, match="piezotrack compensate"):
        load_feedforward(saved)
    bad = edited(saved, tmp_path / "bad.ptk", lambda d: [d])
    with pytest.raises(ModelFileError, match="must be an object"):
        load_feedforward(bad)
