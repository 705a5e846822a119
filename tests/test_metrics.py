"""Tests of piezotrack.metrics against hand-made arrays with known figures."""

import json
import math

import numpy as np
import pytest

from piezotrack.errors import ConfigError, DataError
from piezotrack.metrics import (
    ZERO_FLOOR_UM,
    modelling_errors,
    repeatability,
    tracking_errors,
)


@pytest.fixture
def desired():
    return np.linspace(10.0, 50.0, 101)


def test_constant_error_gives_that_error(desired):
    r = tracking_errors(desired, desired + 0.25)
    assert r.emax_um == pytest.approx(0.25)
    assert r.erms_um == pytest.approx(0.25)
    assert r.eaver_percent == pytest.approx(np.mean(0.25 / desired) * 100)
    assert (r.n, r.n_relative) == (101, 101)


def test_max_and_rms_of_known_errors():
    yd = np.array([10.0, 10.0, 10.0, 10.0])
    y = yd + np.array([3.0, -4.0, 0.0, 0.0])
    r = tracking_errors(yd, y)
    assert r.emax_um == 4.0
    assert r.erms_um == pytest.approx(math.sqrt((9 + 16) / 4))
    assert r.eaver_percent == pytest.approx((0.3 + 0.4) / 4 * 100)


def test_perfect_tracking_is_zero(desired):
    r = tracking_errors(desired, desired)
    assert (r.emax_um, r.erms_um, r.eaver_percent) == (0.0, 0.0, 0.0)


def test_zero_floor_excludes_small_desired_from_relative_only():
    yd = np.array([0.0, 0.05, 0.1, 10.0, -20.0])
    y = yd + 1.0
    r = tracking_errors(yd, y)
    assert ZERO_FLOOR_UM == 0.1
    # |yd| <= 0.1 is left out of eaver: only 10 and -20 (by magnitude) remain.
    assert r.n_relative == 2
    assert r.eaver_percent == pytest.approx((1 / 10 + 1 / 20) / 2 * 100)
    # ...but every sample counts in emax and erms.
    assert r.n == 5 and r.emax_um == pytest.approx(1.0) and r.erms_um == pytest.approx(1.0)


def test_zero_floor_zero_excludes_only_exact_zeros():
    yd = np.array([0.0, 0.05, 10.0])
    r = tracking_errors(yd, yd + 0.01, zero_floor_um=0.0)
    assert r.n_relative == 2
    assert r.eaver_percent == pytest.approx((0.01 / 0.05 + 0.01 / 10) / 2 * 100)


def test_all_samples_below_floor_gives_nan_and_json_null():
    yd = np.zeros(10)
    r = tracking_errors(yd, yd + 0.2)
    assert math.isnan(r.eaver_percent) and r.n_relative == 0
    d = r.as_dict()
    assert d == {
        "emax_um": pytest.approx(0.2),
        "erms_um": pytest.approx(0.2),
        "eaver_percent": None,
    }
    json.dumps(d, allow_nan=False)  # must not raise


def test_as_dict_keys_are_exact(desired):
    assert list(tracking_errors(desired, desired).as_dict()) == [
        "emax_um",
        "erms_um",
        "eaver_percent",
    ]
    assert list(modelling_errors(desired, desired).as_dict()) == [
        "epsmax_um",
        "epsrms_um",
        "epsaver_percent",
    ]


def test_skip_samples_and_seconds(desired):
    actual = desired.copy()
    actual[:10] += 5.0  # a start-up transient
    assert tracking_errors(desired, actual).emax_um == pytest.approx(5.0)
    assert tracking_errors(desired, actual, skip_samples=10).emax_um == 0.0
    r = tracking_errors(desired, actual, dt=1e-4, skip_s=1e-3)
    assert r.emax_um == 0.0 and r.n == 91


@pytest.mark.parametrize(
    "kwargs, error",
    [
        ({"skip_s": 0.1}, ConfigError),  # no dt
        ({"skip_s": 1e-3, "skip_samples": 2, "dt": 1e-4}, ConfigError),
        ({"skip_samples": -1}, ConfigError),
        ({"skip_samples": 101}, DataError),
        ({"skip_s": 1.01, "dt": 1e-2}, DataError),
        ({"zero_floor_um": -1.0}, ConfigError),
    ],
)
def test_bad_skip_or_floor(desired, kwargs, error):
    with pytest.raises(error):
        tracking_errors(desired, desired, **kwargs)


def test_input_validation_names_the_problem(desired):
    with pytest.raises(DataError, match="same length"):
        tracking_errors(desired, desired[:-1])
    with pytest.raises(DataError, match=r"actual must have shape \(n,\)"):
        tracking_errors(desired, np.stack([desired, desired]))
    bad = desired.copy()
    bad[3] = np.nan
    with pytest.raises(DataError, match="desired contains 1 NaN"):
        tracking_errors(bad, desired)
    with pytest.raises(ValueError):  # DataError is a ValueError
        tracking_errors(desired, np.full(101, np.inf))


def test_modelling_divides_by_the_true_reference():
    ref = np.array([10.0, 40.0])
    hat = np.array([20.0, 40.0])
    m = modelling_errors(hat, ref)
    assert (m.epsmax_um, m.epsaver_percent) == (10.0, pytest.approx(50.0))
    # The same computation as tracking with the truth first:
    t = tracking_errors(ref, hat)
    assert (m.epsmax_um, m.epsrms_um, m.epsaver_percent) == (t.emax_um, t.erms_um, t.eaver_percent)
    # Swapping the arguments changes the denominator (20 instead of 10).
    assert modelling_errors(ref, hat).epsaver_percent == pytest.approx(25.0)


def test_modelling_validation_uses_its_own_names():
    with pytest.raises(DataError, match="reference_hat"):
        modelling_errors(np.array([1.0, np.nan]), np.array([1.0, 2.0]))


def test_repeatability_known_arrays():
    runs = np.array([[1.0, 2.0, 3.0, 4.0], [1.0, 2.0, 5.0, 4.5], [1.0, 2.6, 4.0, 4.0]])
    r = repeatability(runs)
    np.testing.assert_allclose(r.repetition_error_um, [0.0, 0.6, 2.0, 0.5])
    # Population variance (1/n): for column 2, mean 4, deviations -1, 1, 0.
    np.testing.assert_allclose(r.variance_um2[2], 2.0 / 3.0)
    np.testing.assert_allclose(r.variance_um2, runs.var(axis=0, ddof=0))
    assert r.max_repetition_error_um == pytest.approx(2.0)
    assert r.mean_repetition_error_um == pytest.approx(3.1 / 4)
    assert r.max_variance_um2 == pytest.approx(2.0 / 3.0)
    assert r.mean_variance_um2 == pytest.approx(runs.var(axis=0).mean())
    assert (r.n_repeats, r.n) == (3, 4)
    assert set(r.as_dict()) >= {"max_variance_um2", "mean_variance_um2", "max_repetition_error_um"}
    with pytest.raises(ValueError):
        r.variance_um2[0] = 1.0  # read-only results


def test_repeatability_identical_runs_and_skip():
    base = np.sin(np.linspace(0, 3, 50))
    runs = np.stack([base, base, base])
    assert repeatability(runs).max_repetition_error_um == 0.0
    runs[1, :5] += 1.0
    assert repeatability(runs).max_repetition_error_um == pytest.approx(1.0)
    assert repeatability(runs, skip_samples=5).max_repetition_error_um == 0.0
    assert repeatability(runs, skip_samples=5).n == 45


def test_repeatability_validation():
    with pytest.raises(DataError, match="at least 2"):
        repeatability(np.ones((1, 10)))
    with pytest.raises(DataError, match="n_repeats, n"):
        repeatability(np.ones(10))
    with pytest.raises(DataError, match="NaN"):
        repeatability(np.array([[1.0, np.nan], [1.0, 1.0]]))
