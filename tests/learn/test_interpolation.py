"""Interpolation of the model-rate correction to the loop rate, and its model-file field."""

from __future__ import annotations

import numpy as np
import pytest

from piezotrack.errors import ConfigError, ModelFileError
from piezotrack.learn import model_file
from piezotrack.learn.features import (
    INTERPOLATIONS,
    FeatureSpec,
    Timing,
    correction_to_loop_rate,
    end_samples,
    interpolation_weights,
)
from piezotrack.learn.model import Envelope, InverseModel
from piezotrack.learn.networks import build_network


def amplitude_loss(kind: str, f_hz: float, model_rate_hz: float, loop_rate_hz: float = 10_000.0) -> float:
    """1 - amplitude of the f-Hz component of a unit sine sampled at the model rate and interpolated."""
    D = int(round(loop_rate_hz / model_rate_hz))
    t_m = np.arange(int(model_rate_hz)) / model_rate_hz  # 1 s
    c_m = np.sin(2 * np.pi * f_hz * t_m + 0.3)
    n = (t_m.size - 1) * D + 1
    y = correction_to_loop_rate(c_m, n, D, kind)
    t = np.arange(n) / loop_rate_hz
    keep = slice(50 * D, -50 * D)  # away from the held ends
    basis = np.c_[np.sin(2 * np.pi * f_hz * t), np.cos(2 * np.pi * f_hz * t)][keep]
    a = np.linalg.lstsq(basis, y[keep], rcond=None)[0]
    return 1.0 - float(np.hypot(*a))


def test_a_150_hz_sine_from_1_khz_keeps_its_amplitude_with_quintic_but_not_linear():
    assert amplitude_loss("quintic", 150.0, 1000.0) < 0.005
    assert amplitude_loss("linear", 150.0, 1000.0) > 0.04  # what linear costs: ~7 %


@pytest.mark.parametrize("model_rate", [1000.0, 2000.0, 5000.0])
@pytest.mark.parametrize("f", [20.0, 50.0, 100.0, 150.0])
def test_higher_order_never_loses_more_than_linear(model_rate, f):
    lin, cub, quin = (amplitude_loss(k, f, model_rate) for k in ("linear", "cubic", "quintic"))
    assert quin <= cub + 1e-6 <= lin + 2e-6
    if model_rate >= 2000.0:
        assert cub < 0.001  # cubic is enough from 2 kHz up


@pytest.mark.parametrize("kind", list(INTERPOLATIONS))
@pytest.mark.parametrize("D", [1, 2, 5, 10])
def test_weights_pass_model_samples_through_and_sum_to_one(kind, D):
    w = interpolation_weights(kind, D)
    assert w.shape == (D, len(INTERPOLATIONS[kind]))
    row0 = np.zeros(w.shape[1])
    row0[INTERPOLATIONS[kind].index(0)] = 1.0
    assert np.array_equal(w[0], row0)  # exactly
    np.testing.assert_allclose(w.sum(axis=1), 1.0, rtol=0, atol=1e-14)


@pytest.mark.parametrize(("kind", "degree"), [("linear", 1), ("cubic", 2), ("quintic", 5)])
def test_each_interpolation_is_exact_for_polynomials_of_its_degree(kind, degree):
    D = 8
    j = np.arange(40.0)
    coeffs = np.random.default_rng(0).normal(size=degree + 1)
    c_m = np.polyval(coeffs, j / 10)
    k = np.arange(10 * D, 30 * D)  # inside: no held ends
    got = correction_to_loop_rate(c_m, 40 * D, D, kind)[k]
    np.testing.assert_allclose(got, np.polyval(coeffs, k / D / 10), atol=1e-9)
    if kind != "quintic":  # one degree more is not exact
        worse = np.polyval(np.r_[1.0, np.zeros(degree + 1)], j / 10)
        got = correction_to_loop_rate(worse, 40 * D, D, kind)[k]
        assert np.abs(got - np.polyval(np.r_[1.0, np.zeros(degree + 1)], k / D / 10)).max() > 1e-6


def test_linear_is_the_old_formula_and_holds_the_last_value():
    c_m = np.array([0.0, 1.0, 3.0])
    got = correction_to_loop_rate(c_m, 25, 10)
    np.testing.assert_allclose(got[:20], np.r_[np.linspace(0, 0.9, 10), 1 + 0.2 * np.arange(10)])
    np.testing.assert_allclose(got[20:], 3.0, rtol=1e-15)


@pytest.mark.parametrize(("kind", "extra"), [("linear", 0), ("cubic", 1), ("quintic", 2)])
def test_the_preview_grows_by_the_look_ahead(kind, extra):
    spec = FeatureSpec(interpolation=kind).validate()
    assert spec.lookahead_steps == extra
    assert end_samples(spec) == 10 * (8 + 1 + 1 + extra)


def test_unknown_interpolation_is_refused_with_the_choices():
    with pytest.raises(ConfigError, match="interpolation must be one of linear, cubic, quintic, got 'spline'"):
        FeatureSpec(interpolation="spline").validate()
    with pytest.raises(ConfigError, match="interpolation"):
        interpolation_weights("spline", 10)


def test_timing_sets_the_interpolation_and_none_keeps_the_base():
    spec, _ = Timing(model_rate_hz=5000.0, past_ms=4.0, future_ms=4.0, interpolation="cubic").resolve(10_000.0)
    assert (spec.decimation, spec.past, spec.future, spec.interpolation) == (2, 20, 20, "cubic")
    base = FeatureSpec(interpolation="quintic")
    assert Timing().resolve(10_000.0, base)[0].interpolation == "quintic"


def _model(interpolation: str) -> InverseModel:
    spec = FeatureSpec("pos+vel", 2, 2, 5, interpolation=interpolation).validate()
    net = build_network("lstm", spec.n_inputs, seed=0, hidden=4, layers=1, skip=False)
    return InverseModel(net.eval(), spec, 1e-4, (0.0, 60.0), 5000.0, Envelope((0.0, 60.0), 2e3, 1e6))


def test_model_files_record_the_interpolation(tmp_path):
    path = tmp_path / "m.ptk"
    model_file.save_model(path, _model("quintic"))
    assert model_file.load_model(path).spec.interpolation == "quintic"


def _write_with_features(path, model, edit):
    desc = model_file.describe(model)
    edit(desc["features"])
    arrays = {k: v.detach().cpu().numpy() for k, v in model.network.state_dict().items()}
    model_file.write_model_file(path, desc, arrays)


def test_files_without_the_field_are_linear(tmp_path):
    path = tmp_path / "old.ptk"
    _write_with_features(path, _model("linear"), lambda f: f.pop("interpolation"))
    assert model_file.load_model(path).spec.interpolation == "linear"


def test_an_unknown_interpolation_in_a_file_is_refused_naming_the_field(tmp_path):
    path = tmp_path / "bad.ptk"
    _write_with_features(path, _model("linear"), lambda f: f.update(interpolation="sinc"))
    match = r"features\.interpolation is 'sinc'; one of \['linear', 'cubic', 'quintic'\]"
    with pytest.raises(ModelFileError, match=match):
        model_file.load_model(path)
