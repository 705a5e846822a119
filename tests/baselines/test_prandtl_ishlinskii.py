"""Closed-form tests of the play operator, the PI model and its Kuhnen inverse."""

from __future__ import annotations

import numpy as np
import pytest

from piezotrack.baselines.prandtl_ishlinskii import DEFAULT_THRESHOLDS_V, PrandtlIshlinskii, inverse_parameters, play
from piezotrack.errors import DataError

KNOWN_WEIGHTS = np.array([0.32, 0.06, 0.04, 0.03, 0.03, 0.025, 0.0, 0.01, 0.0, 0.0])


@pytest.fixture
def sweep() -> np.ndarray:
    """A dense 0-150 V sweep with full loops and nested minor loops, V."""
    t = np.linspace(0.0, 1.0, 20001)
    amplitude = 75.0 * (1.0 - 0.85 * t)
    return 75.0 - amplitude * np.cos(2 * np.pi * 8 * t)


@pytest.fixture
def known_model() -> PrandtlIshlinskii:
    model = PrandtlIshlinskii()
    u = 75 - 75 * np.cos(np.linspace(0, 4 * np.pi, 500))
    model.fit(u, play(u, DEFAULT_THRESHOLDS_V) @ KNOWN_WEIGHTS + 0.5)
    return model


def test_single_play_operator_follows_the_backlash_by_hand():
    u = np.array([0.0, 3.0, 5.0, 4.0, 2.0, 1.0, 3.0, 6.0, -2.0])
    # r = 1: y = max(u - 1, min(u + 1, y_prev)) from y = 0
    expected = np.array([0.0, 2.0, 4.0, 4.0, 3.0, 2.0, 2.0, 5.0, -1.0])
    np.testing.assert_array_equal(play(u, [1.0])[:, 0], expected)
    np.testing.assert_array_equal(play(u, [0.0])[:, 0], u)  # r = 0 is the identity


def test_play_operator_on_a_sine_has_the_closed_form_loop():
    # H_r of A sin: plateaus at +-(A - r); after a peak it holds until
    # u < A - 2r, then follows u + r (falling); after a trough it follows u - r.
    phase = np.linspace(0, 4 * np.pi, 4001)
    u = 10.0 * np.sin(phase)
    y = play(u, [3.0])[:, 0]
    assert y.max() == pytest.approx(7.0)
    assert y.min() == pytest.approx(-7.0)
    falling = (np.cos(phase) < 0) & (u < 4.0)
    rising = (np.cos(phase) > 0) & (u > -4.0) & (phase > np.pi)
    held = (np.cos(phase) < 0) & (u > 4.0)
    np.testing.assert_allclose(y[falling], u[falling] + 3.0)
    np.testing.assert_allclose(y[rising], u[rising] - 3.0)
    np.testing.assert_allclose(y[held], 7.0)


def test_inverse_parameters_of_a_two_operator_model_by_hand():
    w_inv, r_inv = inverse_parameters(np.array([0.4, 0.1]), np.array([0.0, 10.0]))
    # r'_1 = w0 (r1 - r0) = 4; w'_0 = 1/w0; w'_1 = -w1 / ((w0 + w1) w0)
    np.testing.assert_allclose(r_inv, [0.0, 4.0])
    np.testing.assert_allclose(w_inv, [2.5, -0.1 / (0.5 * 0.4)])


def test_inverse_undoes_forward_on_a_dense_sweep(known_model, sweep):
    position = known_model.predict(sweep)
    np.testing.assert_allclose(known_model.inverse(position), sweep, atol=1e-9)


def test_forward_undoes_inverse_on_a_dense_sweep(known_model):
    t = np.linspace(0.0, 1.0, 20001)
    position = 30.0 - (30.0 - 25 * t) * np.cos(2 * np.pi * 6 * t) + 0.5
    np.testing.assert_allclose(known_model.predict(known_model.inverse(position)), position, atol=1e-9)


def test_weights_and_offset_are_recovered_from_a_known_model(known_model, sweep):
    noise = np.random.default_rng(0).normal(0.0, 0.01, sweep.size)
    truth = play(sweep, DEFAULT_THRESHOLDS_V) @ KNOWN_WEIGHTS - 0.7
    model = PrandtlIshlinskii().fit(sweep, truth + noise)
    np.testing.assert_allclose(model.weights_, KNOWN_WEIGHTS, atol=2e-4)
    assert model.offset_ == pytest.approx(-0.7, abs=5e-3)
    assert model.rms_residual_ == pytest.approx(0.01, rel=0.05)
    assert (model.weights_ >= 0).all()


def test_weights_stay_non_negative_where_least_squares_would_go_negative(sweep):
    truth = play(sweep, [0.0, 30.0]) @ [0.5, 0.0] + np.sin(np.arange(sweep.size))
    model = PrandtlIshlinskii([0.0, 30.0, 60.0], fit_offset=False).fit(sweep, truth)
    assert (model.weights_ >= 0).all()
    assert model.offset_ == 0.0


def test_skip_leaves_the_start_out_of_the_fit(sweep):
    # Operators wider than the loops left after the skip only hold a constant,
    # so this model keeps to thresholds the skipped record still moves.
    thresholds, weights = [0.0, 15.0, 30.0, 45.0], np.array([0.35, 0.07, 0.04, 0.03])
    truth = play(sweep, thresholds) @ weights + 0.2
    spoiled = truth.copy()
    spoiled[:1000] += 5.0  # a bad start (e.g. a transient) that skip removes
    model = PrandtlIshlinskii(thresholds).fit(sweep, spoiled, skip=1000)
    np.testing.assert_allclose(model.weights_, weights, atol=1e-8)
    assert model.offset_ == pytest.approx(0.2)
    unskipped = PrandtlIshlinskii(thresholds).fit(sweep, spoiled)
    assert not np.allclose(unskipped.weights_, weights, atol=1e-3)


def test_no_inverse_without_the_zero_threshold_weight(sweep):
    model = PrandtlIshlinskii([0.0, 20.0], fit_offset=False).fit(sweep, play(sweep, [20.0])[:, 0])
    assert model.weights_[0] == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(DataError, match="no inverse"):
        model.inverse(np.array([1.0, 2.0]))


@pytest.mark.parametrize("thresholds", [(5.0, 10.0), (0.0, 10.0, 10.0), (0.0, 20.0, 10.0), ()])
def test_bad_thresholds_are_rejected_at_fit_not_construction(thresholds, sweep):
    model = PrandtlIshlinskii(thresholds)  # stores only
    assert model.thresholds == thresholds
    with pytest.raises(DataError, match="thresholds"):
        model.fit(sweep, sweep)


def test_fit_rejects_mismatched_or_non_finite_data(sweep):
    with pytest.raises(DataError, match="same length"):
        PrandtlIshlinskii().fit(sweep, sweep[:-1])
    bad = sweep.copy()
    bad[3] = np.nan
    with pytest.raises(DataError, match="finite"):
        PrandtlIshlinskii().fit(sweep, bad)
