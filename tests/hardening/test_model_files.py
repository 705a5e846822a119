"""Adversarial model files: each is refused quickly, with a ModelFileError, before anything large is built or read."""

from __future__ import annotations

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


#: Defects of the description: (field "a.b" set to value, or an edit function), what the message names.
PROBE_CASES = {
    "negative rate limit": (("rate_limit_um_s", -969.0), "rate_limit_um_s"),
    "NaN rate limit": (("rate_limit_um_s", math.nan), "rate_limit_um_s"),
    "NaN envelope": (("envelope.velocity_um_s", math.nan), "envelope.velocity_um_s"),
    "NaN envelope position": (("envelope.position_um", [math.nan, 60.0]), "envelope.position_um"),
    "list instead of object": (lambda d: [d], "must be an object"),
    "rate 0": (("loop_rate_hz", 0), "loop_rate_hz"),
    "rate a string": (("loop_rate_hz", "10000"), "loop_rate_hz"),
    "dropout 5": (("network.hyper.dropout", 5), "dropout"),
    "hidden -1": (("network.hyper.hidden", -1), "hidden"),
    "3-element stroke": (("stroke_um", [0, 1, 2]), "stroke_um"),
    "decimation 10.5": (("features.decimation", 10.5), "decimation"),
    "layers 1e5": (("network.hyper.layers", 100000), "layers"),
    "layers 1e5 as float": (("network.hyper.layers", 1e5), "layers"),
    "hidden 1e6": (("network.hyper.hidden", 10**6), "hidden"),
    "envelope a string": (("envelope", "wide"), "envelope"),
    "features null": (("features", None), "features"),
}


@pytest.mark.parametrize("case", list(PROBE_CASES))
def test_probe_defects_are_refused_quickly(saved, tmp_path, case, monkeypatch, model_files):
    edit, named = PROBE_CASES[case]
    if isinstance(edit, tuple):
        edit = model_files.set_field(*edit)
    built = []
    real = model_file.build_network
    monkeypatch.setattr(model_file, "build_network", lambda *a, **k: built.append(k) or real(*a, **k))
    message = refused_quickly(model_files.edited(saved, tmp_path / "bad.ptk", edit), named)
    assert not built, f"a network was built before refusing: {built}"
    assert "must" in message or "expected" in message  # says what would be right


def test_a_changed_loop_rate_is_refused(saved, tmp_path, model_files):
    def rate(d):
        d["loop_rate_hz"], d["model_rate_hz"] = 20000.0, 2000.0

    refused_quickly(model_files.edited(saved, tmp_path / "bad.ptk", rate, resign=False), "sha256")
    loop_only = model_files.set_field("loop_rate_hz", 20000.0)
    refused_quickly(model_files.edited(saved, tmp_path / "bad2.ptk", loop_only, resign=False), "model_rate_hz")


def test_npy_renamed_ptk(tmp_path):
    path = tmp_path / "weights.ptk"
    with open(path, "wb") as handle:
        np.save(handle, np.zeros(1000))
    refused_quickly(path, "not a piezotrack model")


def test_compressed_zip_bomb_member_is_not_decompressed(saved, tmp_path, model_files):
    members = model_files.members(saved)
    members["w/head.bias.npy"] = b"\0" * (64 << 20)  # 64 MB of zeros, about 64 kB deflated
    bomb = tmp_path / "bomb.ptk"
    model_files.write(bomb, members, compress={"w/head.bias.npy": zipfile.ZIP_DEFLATED})
    assert bomb.stat().st_size < 2 << 20
    members.clear()
    refused_quickly(bomb, "compressed")


def test_oversized_stored_member_is_refused_from_the_directory(saved, tmp_path, model_files):
    members = model_files.members(saved)
    members["w/head.bias.npy"] = model_files.npy(np.zeros(4 << 20, dtype=np.float32))  # 16 MB, 4 bytes described
    big = tmp_path / "big.ptk"
    model_files.write(big, members)
    refused_quickly(big, "head.bias.*refusing to read")


def test_oversized_description_is_refused(saved, tmp_path, model_files):
    members = model_files.members(saved)
    members["model.json.npy"] = model_files.npy(np.full(8 << 20, ord(" "), dtype=np.uint8))
    model_files.write(tmp_path / "big.ptk", members)
    refused_quickly(tmp_path / "big.ptk", "model.json is .* bytes")


def test_unknown_and_missing_members(saved, tmp_path, model_files):
    members = model_files.members(saved)
    members["w/evil.npy"] = members["w/head.bias.npy"]
    model_files.write(tmp_path / "extra.ptk", members)
    refused_quickly(tmp_path / "extra.ptk", "unexpected archive members.*w/evil")
    members = model_files.members(saved)
    del members["w/head.bias.npy"]
    model_files.write(tmp_path / "missing.ptk", members)
    refused_quickly(tmp_path / "missing.ptk", "missing")


def test_wrong_weight_shape_and_nan_weight(saved, tmp_path, model_files):
    members = model_files.members(saved)
    members["w/head.bias.npy"] = model_files.npy(np.zeros((2,), dtype=np.float32))
    model_files.write(tmp_path / "shape.ptk", members)
    refused_quickly(tmp_path / "shape.ptk", r"head.bias .*shape \(2,\)")
    members = model_files.members(saved)
    members["w/head.bias.npy"] = model_files.npy(np.array([np.nan], dtype=np.float32))
    model_files.write(tmp_path / "nan.ptk", members)
    refused_quickly(tmp_path / "nan.ptk", "NaN")


def test_pickled_member_is_refused(saved, tmp_path, model_files):
    members = model_files.members(saved)
    members["w/head.bias.npy"] = model_files.npy(np.array([{"a": 1}], dtype=object), allow_pickle=True)
    model_files.write(tmp_path / "pickle.ptk", members)
    refused_quickly(tmp_path / "pickle.ptk", "head.bias")


def test_feedforward_loader_refuses_the_same_defects(saved, tmp_path, model_files):
    with pytest.raises(ModelFileError, match="piezotrack compensate"):
        load_feedforward(saved)
    bad = model_files.edited(saved, tmp_path / "bad.ptk", lambda d: [d])
    with pytest.raises(ModelFileError, match="must be an object"):
        load_feedforward(bad)
