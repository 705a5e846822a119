"""The model-file description: digest over model.json, schema check, version, maps and round trips."""

from __future__ import annotations

import math

import numpy as np
import pytest

from piezotrack.baselines.pi_model_file import load_pi_model, save_pi_model
from piezotrack.baselines.prandtl_ishlinskii import PrandtlIshlinskii, play
from piezotrack.errors import ModelFileError
from piezotrack.learn import model_file
from piezotrack.learn.features import FeatureSpec
from piezotrack.learn.model import Envelope, InverseModel
from piezotrack.learn.model_file import MAPS_REFERENCE, MAPS_VOLTAGE, load_model, save_model
from piezotrack.learn.networks import build_network

DT = 1e-4


def tiny_inverse(voltage: bool = False, kind: str = "lstm") -> InverseModel:
    spec = FeatureSpec("pos+vel", 2, 2, 10)
    hyper = {} if kind == "narx" else {"hidden": 4, "layers": 2, "dropout": 0.1, "skip": True}
    net = build_network(kind, spec.n_inputs, seed=0, **hyper)
    meta = {"method": "open-lstm", "output": "voltage_V", "voltage_V": [-20.0, 150.0]} if voltage else {}
    return InverseModel(net.eval(), spec, DT, (-5.0, 65.0), 5000.0, Envelope((0.0, 60.0), 2000.0, 1e6), meta)


@pytest.fixture
def saved(tmp_path):
    path = tmp_path / "m.ptk"
    save_model(path, tiny_inverse())
    return path


SCHEMA_CASES = [
    ("rate_limit_um_s", -5.0, "rate_limit_um_s"),
    ("rate_limit_um_s", math.nan, "rate_limit_um_s"),
    ("rate_limit_um_s", "fast", "rate_limit_um_s"),
    ("loop_rate_hz", 0, "loop_rate_hz"),
    ("loop_rate_hz", "10k", "loop_rate_hz"),
    ("loop_rate_hz", math.inf, "loop_rate_hz"),
    ("model_rate_hz", 777.0, "model_rate_hz"),
    ("envelope.velocity_um_s", math.nan, "envelope.velocity_um_s"),
    ("envelope.position_um", [60.0, 0.0], "envelope.position_um"),
    ("envelope.position_um", [0.0, math.nan], "envelope.position_um"),
    ("stroke_um", [0.0, 10.0, 20.0], "stroke_um"),
    ("stroke_um", [10.0, 10.0], "stroke_um"),
    ("network.hyper.dropout", 5, "network.hyper.dropout"),
    ("network.hyper.dropout", 1.0, "network.hyper.dropout"),
    ("network.hyper.hidden", -1, "network.hyper.hidden"),
    ("network.hyper.hidden", 5000, "network.hyper.hidden"),
    ("network.hyper.layers", 100000, "network.hyper.layers"),
    ("network.hyper.layers", 2.0, "network.hyper.layers"),
    ("network.hyper.skip", "yes", "network.hyper.skip"),
    ("network.hyper.extra", 1, "unknown keys"),
    ("network.kind", "transformer", "network.kind"),
    ("network.n_inputs", 11, "network.n_inputs"),
    ("features.decimation", 10.5, "features.decimation"),
    ("features.decimation", 0, "features.decimation"),
    ("features.past", True, "features.past"),
    ("features.features", "pos+jerk", "features.features"),
    ("normalisation.in_std", [1.0] * 9 + [0.0], "normalisation.in_std"),
    ("normalisation.in_std", [1.0] * 3, "normalisation.in_std"),
    ("normalisation.out_std", math.nan, "normalisation.out_std"),
    ("maps", "voltage->everything", "maps"),
    ("meta", [1, 2], "meta"),
]


@pytest.mark.parametrize(("field", "value", "named"), SCHEMA_CASES, ids=[f"{f}={v!r}" for f, v, _ in SCHEMA_CASES])
def test_a_malformed_field_is_refused_naming_it_even_with_a_valid_digest(
    saved, tmp_path, field, value, named, model_files
):
    bad = tmp_path / "bad.ptk"
    model_files.edited(saved, bad, model_files.set_field(field, value))
    with pytest.raises(ModelFileError) as info:
        load_model(bad)
    assert named in str(info.value) and str(bad) in str(info.value)


@pytest.mark.parametrize("missing", ["loop_rate_hz", "envelope", "features", "network", "normalisation"])
def test_a_missing_field_is_named(saved, tmp_path, missing, model_files):
    bad = tmp_path / "bad.ptk"
    model_files.edited(saved, bad, lambda d: d.pop(missing) and None)
    with pytest.raises(ModelFileError, match=missing):
        load_model(bad)


def test_the_digest_covers_the_description(saved, tmp_path, model_files):
    bad = tmp_path / "bad.ptk"

    def other_rate(desc):  # consistent, valid values, edited by hand: only the digest can tell
        desc["loop_rate_hz"], desc["model_rate_hz"] = 5000.0, 500.0

    model_files.edited(saved, bad, other_rate, resign=False)
    with pytest.raises(ModelFileError, match="sha256"):
        load_model(bad)
    model_files.edited(saved, bad, model_files.set_field("meta", {"note": "edited"}), resign=False)
    with pytest.raises(ModelFileError, match="sha256"):
        load_model(bad)
    model_files.edited(saved, bad, lambda d: None, resign=False)  # re-written unchanged: still fine
    assert load_model(bad).loop_dt == pytest.approx(DT)


def test_description_that_is_not_an_object(saved, tmp_path, model_files):
    bad = tmp_path / "bad.ptk"
    model_files.edited(saved, bad, lambda d: [d])
    with pytest.raises(ModelFileError, match="must be an object"):
        load_model(bad)


def test_format_version_1_is_refused_with_retrain(saved, tmp_path, model_files):
    bad = tmp_path / "old.ptk"
    model_files.edited(saved, bad, model_files.set_field("format_version", 1))
    with pytest.raises(ModelFileError, match="version 1.*re-train"):
        load_model(bad)


@pytest.mark.parametrize("kind", ["lstm", "gru", "narx"])
def test_round_trip_of_each_network(tmp_path, kind):
    model = tiny_inverse(kind=kind)
    save_model(tmp_path / "m.ptk", model)
    loaded = load_model(tmp_path / "m.ptk")
    y = 30 + 10 * np.sin(np.linspace(0, 6, 4000))
    np.testing.assert_array_equal(
        loaded.compensate(y, allow_extrapolation=True), model.compensate(y, allow_extrapolation=True)
    )
    assert loaded.envelope == model.envelope and loaded.stroke_um == model.stroke_um


def test_maps_is_recorded_and_checked(tmp_path):
    save_model(tmp_path / "c.ptk", tiny_inverse())
    save_model(tmp_path / "o.ptk", tiny_inverse(voltage=True))
    assert model_file.read_description(tmp_path / "c.ptk")["maps"] == MAPS_REFERENCE
    assert model_file.read_description(tmp_path / "o.ptk")["maps"] == MAPS_VOLTAGE
    load_model(tmp_path / "c.ptk", expect=MAPS_REFERENCE)
    load_model(tmp_path / "o.ptk", expect=MAPS_VOLTAGE)
    with pytest.raises(ModelFileError, match="piezotrack feedforward"):
        load_model(tmp_path / "o.ptk", expect=MAPS_REFERENCE)
    with pytest.raises(ModelFileError, match="piezotrack compensate"):
        load_model(tmp_path / "c.ptk", expect=MAPS_VOLTAGE)


def test_a_feedforward_network_needs_its_voltage_range(tmp_path, model_files):
    save_model(tmp_path / "o.ptk", tiny_inverse(voltage=True))
    inverted = model_files.set_field("meta.voltage_V", [150.0, -20.0])
    model_files.edited(tmp_path / "o.ptk", tmp_path / "bad.ptk", inverted)
    with pytest.raises(ModelFileError, match="meta.voltage_V"):
        load_model(tmp_path / "bad.ptk")


@pytest.fixture
def pi_fitted():
    u = np.concatenate([np.zeros(10), 75 - 75 * np.cos(np.linspace(0, 6 * np.pi, 3000))])
    y = play(u, [0.0, 30.0, 60.0]) @ [0.4, 0.1, 0.05] + 0.3
    return PrandtlIshlinskii(thresholds=[0.0, 30.0, 60.0]).fit(u, y)


def test_pi_model_round_trip_is_identical(pi_fitted, tmp_path):
    save_pi_model(tmp_path / "pi.ptk", pi_fitted, loop_dt=DT, meta={"data": "synthetic"})
    loaded = load_pi_model(tmp_path / "pi.ptk")
    u = 60 + 50 * np.sin(np.linspace(0, 20, 5000))
    np.testing.assert_array_equal(loaded.predict(u), pi_fitted.predict(u))
    y = pi_fitted.predict(u)
    np.testing.assert_array_equal(loaded.inverse(y), pi_fitted.inverse(y))
    np.testing.assert_array_equal(loaded.feedforward(y), pi_fitted.feedforward(y))
    assert loaded.voltage_range_ == pi_fitted.voltage_range_ and loaded.loop_dt_ == DT
    assert loaded.meta_ == {"data": "synthetic"}


def test_pi_model_file_is_checked(pi_fitted, tmp_path, model_files):
    path = tmp_path / "pi.ptk"
    save_pi_model(path, pi_fitted)
    with pytest.raises(ModelFileError, match="Prandtl-Ishlinskii"):
        load_model(path)  # not a network
    for field, value in [("operators", 5), ("operators", 0), ("voltage_V", [1.0]), ("offset_um", math.nan)]:
        model_files.edited(path, tmp_path / "bad.ptk", model_files.set_field(field, value))
        with pytest.raises(ModelFileError, match=field if (field, value) != ("operators", 5) else "thresholds_V"):
            load_pi_model(tmp_path / "bad.ptk")
    save_model(tmp_path / "c.ptk", tiny_inverse())
    with pytest.raises(ModelFileError, match="piezotrack compensate"):
        load_pi_model(tmp_path / "c.ptk")
