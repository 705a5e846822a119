"""Tests of piezotrack.analysis.metrics against hand-made arrays with known figures."""

import json
import math

import numpy as np
import pytest

from piezotrack.analysis.metrics import ZERO_FLOOR_UM, modelling_errors, repeatability, tracking_errors
from piezotrack.errors import ConfigError, DataError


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
    assert d == {"emax_um": pytest.approx(0.2), "erms_um": pytest.approx(0.2), "eaver_percent": None}
    json.dumps(d, allow_nan=False)  # must not raise


def test_as_dict_keys_are_exact(desired):
    assert list(tracking_errors(desired, desired).as_dict()) == ["emax_um", "erms_um", "eaver_percent"]
    assert list(modelling_errors(desired, desired).as_dict()) == ["epsmax_um", "epsrms_um", "epsaver_percent"]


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


# ---------------------------------------------------------------- the paper's average relative error

#: The paper's Table 3 as (w rad/s, method, erms um, eaver %).
PAPER_TABLE3_ERMS_EAVER = [
    (5, "Closed-LSTM", 0.0389, 0.14),
    (5, "Open-LSTM", 0.0599, 0.18),
    (5, "PI-PISMC", 0.0631, 0.19),
    (5, "PID", 0.3764, 1.22),
    (15, "Closed-LSTM", 0.0458, 0.14),
    (15, "Open-LSTM", 0.1766, 0.58),
    (15, "PI-PISMC", 0.2911, 0.94),
    (15, "PID", 1.1255, 3.62),
    (30, "Closed-LSTM", 0.0795, 0.26),
    (30, "Open-LSTM", 0.3983, 1.39),
    (30, "PI-PISMC", 0.7765, 2.49),
    (30, "PID", 2.2575, 7.34),
    (50, "Closed-LSTM", 0.1255, 0.42),
    (50, "Open-LSTM", 0.7599, 2.69),
    (50, "PI-PISMC", 1.3307, 4.04),
    (50, "PID", 3.7567, 12.17),
]


def test_ratio_of_means_is_sum_of_errors_over_sum_of_desired():
    desired = np.array([0.0, 10.0, 20.0, 50.0])
    actual = desired + np.array([0.2, -0.3, 0.4, 0.1])
    r = tracking_errors(desired, actual)
    assert r.eaver_ratio_of_means_percent == pytest.approx(1.0 / 80.0 * 100)
    assert r.eaver_percent == pytest.approx((0.3 / 10 + 0.4 / 20 + 0.1 / 50) / 3 * 100)  # literal, floor drops 0
    m = modelling_errors(actual, desired)
    assert m.epsaver_ratio_of_means_percent == pytest.approx(1.0 / 80.0 * 100)
    assert math.isnan(tracking_errors(np.zeros(3), np.ones(3)).eaver_ratio_of_means_percent)
    assert tracking_errors(desired, actual, skip_samples=1).eaver_ratio_of_means_percent == pytest.approx(
        0.8 / 80.0 * 100
    )


def test_as_dict_adds_the_ratio_of_means_only_when_asked():
    r = tracking_errors(np.array([10.0, 20.0]), np.array([11.0, 20.0]))
    assert "eaver_ratio_of_means_percent" not in r.as_dict()
    assert r.as_dict(ratio_of_means=True)["eaver_ratio_of_means_percent"] == pytest.approx(100 / 30)
    m = modelling_errors(np.array([11.0, 20.0]), np.array([10.0, 20.0]))
    assert m.as_dict(ratio_of_means=True)["epsaver_ratio_of_means_percent"] == pytest.approx(100 / 30)


@pytest.mark.parametrize("w, method, erms, eaver", PAPER_TABLE3_ERMS_EAVER)
def test_the_ratio_of_means_matches_the_papers_table3_and_the_literal_mean_does_not(w, method, erms, eaver):
    """A sinusoidal (phase-lag) error of the row's erms on 30 + 30 sin(w t), four periods at 10 kHz."""
    t = np.arange(0.0, 4 * 2 * np.pi / w, 1e-4)
    desired = 30 + 30 * np.sin(w * t)
    actual = desired + np.sqrt(2) * erms * np.cos(w * t)
    r = tracking_errors(desired, actual)
    assert r.erms_um == pytest.approx(erms, rel=1e-3)
    # the ratio of means: within 20 % of the paper's eaver on every row (0.83 .. 1.0 x)
    assert 0.8 * eaver <= r.eaver_ratio_of_means_percent <= 1.05 * eaver, (w, method)
    # Eq. 20 read literally: more than 2.5 x the paper's figure on every row
    assert r.eaver_percent > 2.5 * eaver, (w, method)
