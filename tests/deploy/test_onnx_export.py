"""ONNX export of one model step, checked with ONNX Runtime against PyTorch."""

from __future__ import annotations

import json

import numpy as np
import pytest

from piezotrack.deploy.onnx_export import compare_onnx, export_onnx, onnx_session, state_names
from piezotrack.errors import ConfigError

#: ONNX and ONNX Runtime must be there (tests/conftest.py fails the tests, not skips them).
pytestmark = pytest.mark.usefixtures("onnx")


@pytest.fixture(scope="module")
def exported(tmp_path_factory, make_model):
    """Export each case once; the tests share the files."""
    cases = {
        "lstm": ("pos+vel", "correction"),
        "gru": ("pos+vel+acc", "reference"),
        "narx": ("pos", "reference"),
        "linear": ("pos+vel", "correction"),
    }
    out = {}
    folder = tmp_path_factory.mktemp("onnx")
    for kind, (features, target) in cases.items():
        model = make_model(kind, features, target, seed=5)
        path = folder / kind / "model.onnx"
        export_onnx(model, path)
        out[kind] = (model, path)
    return out


@pytest.mark.parametrize("kind", ["lstm", "gru", "narx", "linear"])
def test_onnx_runtime_matches_pytorch_over_10000_steps(exported, kind):
    model, path = exported[kind]
    worst, state_worst = compare_onnx(model, path, steps=10_000, seed=11)
    scale = 1.0 + abs(float(model.network.out_mean)) + float(model.network.out_std)
    assert worst <= 1e-5 * scale, f"worst correction difference {worst:.3g} um"
    assert state_worst <= 1e-5


@pytest.mark.parametrize("kind", ["lstm", "gru", "narx", "linear"])
def test_one_self_contained_file_with_state_per_layer(exported, kind, onnx):
    model, path = exported[kind]
    assert sorted(p.name for p in path.parent.iterdir()) == ["model.onnx"]
    proto = onnx.load(str(path), load_external_data=False)
    assert all(t.data_location == onnx.TensorProto.DEFAULT for t in proto.graph.initializer)
    names = state_names(model)
    assert [i.name for i in proto.graph.input] == ["features", *names]
    assert [o.name for o in proto.graph.output] == ["correction", *[f"{n}_next" for n in names]]
    expected = {"lstm": ["h0", "c0", "h1", "c1"], "gru": ["h0", "h1"], "narx": [], "linear": []}[kind]
    assert names == expected


def test_distinct_states_are_wired_to_distinct_inputs(exported):
    model, path = exported["lstm"]
    session = onnx_session(path)
    rng = np.random.default_rng(0)
    feeds = {"features": rng.standard_normal((1, model.spec.n_inputs)).astype(np.float32)}
    for name in state_names(model):
        feeds[name] = rng.standard_normal((1, 64)).astype(np.float32)
    base = session.run(None, feeds)[0]
    for name in state_names(model):  # every state input changes the output on its own
        changed = dict(feeds, **{name: feeds[name] + 0.5})
        assert abs(session.run(None, changed)[0] - base).max() > 1e-6, name


def test_metadata_describes_the_streaming_algorithm(exported, onnx):
    model, path = exported["gru"]
    props = {p.key: p.value for p in onnx.load(str(path)).metadata_props}
    meta = json.loads(props["piezotrack"])
    assert meta["features"]["target"] == "reference"
    assert meta["preview_samples"] == 100
    assert meta["n_inputs"] == model.spec.n_inputs
    assert meta["stroke_um"] == [0.0, 60.0]
    assert meta["accepted_desired_um"] == [-60.0, 120.0]  # the streaming step's fault rule


def test_float64_recurrent_export_is_refused(make_model, tmp_path):
    with pytest.raises(ConfigError, match="float32 only"):
        export_onnx(make_model("lstm"), tmp_path / "m.onnx", dtype="float64")
    assert not (tmp_path / "m.onnx").exists()
