"""Tests of the random NURBS generator, coverage and velocity calibration."""

import dataclasses

import numpy as np
import pytest
from scipy import interpolate

from piezotrack.errors import ConfigError, DataError
from piezotrack.trajectories import (
    Coverage,
    NurbsSpec,
    TrajectoryLimits,
    coverage,
    random_nurbs,
    rational_bspline,
    sine,
    spec_for_velocity,
    velocity_reached,
)

RATE = 10000.0
DT = 1.0 / RATE


@pytest.fixture
def spec():
    return NurbsSpec(duration_s=3.0)


def _within(x, spec):
    v = np.gradient(x, DT)
    a = np.gradient(v, DT)
    lo, hi = spec.limits.stroke_um
    return (
        x.min() >= lo + spec.margin_um - 1e-9
        and x.max() <= hi - spec.margin_um + 1e-9
        and np.abs(v).max() <= spec.limits.velocity_um_s * (1 + 1e-9)
        and np.abs(a).max() <= spec.limits.acceleration_um_s2 * (1 + 1e-9)
    )


def test_default_spec_is_the_papers():
    s = NurbsSpec(duration_s=1.0)
    assert (s.rate_hz, s.mean_um, s.std_um, s.spacing_s, s.degree) == (10000.0, 25.0, 10.0, (0.2, 0.4), 3)
    assert s.limits == TrajectoryLimits((0.0, 60.0), 3000.0, 3e5)


def test_shape_and_limits(spec):
    xs = random_nurbs(spec, seed=0, count=3)
    assert len(xs) == 3 and all(x.shape == (30000,) for x in xs)
    assert all(_within(x, spec) for x in xs)
    # Not flat: the paper's spread survives.
    assert all(x.std() > 3.0 for x in xs)


def test_limit_step_scales_down_to_the_limits(spec):
    tight = dataclasses.replace(spec, limits=TrajectoryLimits(velocity_um_s=40.0), min_scale=0.01)
    x_free = random_nurbs(spec, seed=3)[0]
    x = random_nurbs(tight, seed=3)[0]
    v = np.gradient(x, DT)
    assert np.abs(np.gradient(x_free, DT)).max() > 40.0  # the limit binds
    assert np.abs(v).max() == pytest.approx(40.0, rel=1e-6)  # and is met, not undershot
    assert _within(x, tight)
    # The shape is kept: the deviation about the mean is scaled, not clipped.
    scaled = x_free.mean() + (x_free - x_free.mean()) * (x.std() / x_free.std())
    np.testing.assert_allclose(x, scaled, atol=1e-9)


def test_acceleration_limit(spec):
    tight = dataclasses.replace(spec, limits=TrajectoryLimits(acceleration_um_s2=200.0), min_scale=0.01)
    x = random_nurbs(tight, seed=1)[0]
    assert np.abs(np.gradient(np.gradient(x, DT), DT)).max() == pytest.approx(200.0, rel=1e-6)


def test_impossible_spec_raises(spec):
    hopeless = dataclasses.replace(spec, limits=TrajectoryLimits(velocity_um_s=1.0))
    with pytest.raises(ConfigError, match="exceeds its limits"):
        random_nurbs(hopeless, seed=0)
    with pytest.raises(ConfigError, match="no room"):
        random_nurbs(dataclasses.replace(spec, margin_um=30.0), seed=0)


@pytest.mark.parametrize(
    "change",
    [
        {"spacing_s": (0.4, 0.2)},
        {"spacing_s": (0.0, 0.2)},
        {"weight_range": (-1.0, 2.0)},
        {"filter_hz": 6000.0},
        {"degree": 0},
        {"std_um": -1.0},
        {"min_scale": 0.0},
        {"duration_s": -1.0},
        {"limits": TrajectoryLimits(acceleration_um_s2=0.0)},
    ],
)
def test_invalid_specs(spec, change):
    with pytest.raises(ConfigError):
        random_nurbs(dataclasses.replace(spec, **change), seed=0)


def test_seed_determinism(spec):
    a = random_nurbs(spec, seed=7, count=2)
    b = random_nurbs(spec, seed=7, count=4)
    np.testing.assert_array_equal(a[0], b[0])  # independent of count
    np.testing.assert_array_equal(a[1], b[1])
    assert not np.allclose(a[0], a[1])
    assert not np.allclose(a[0], random_nurbs(spec, seed=8)[0])
    gen = np.random.default_rng(0)
    first, second = random_nurbs(spec, seed=gen)[0], random_nurbs(spec, seed=gen)[0]
    assert not np.allclose(first, second)  # a Generator advances
    gen2 = np.random.default_rng(0)
    np.testing.assert_array_equal(first, random_nurbs(spec, seed=gen2)[0])


def test_time_scaling_is_exact(spec):
    # Halving spacing and doubling the filter corner draws the same shapes on
    # half the time scale: exactly twice the velocity.
    fast = dataclasses.replace(spec, spacing_s=(0.1, 0.2), filter_hz=40.0)
    ratio = velocity_reached(fast, count=2) / velocity_reached(spec, count=2)
    assert ratio == pytest.approx(2.0, rel=1e-6)


def test_shorter_spacing_is_faster():
    slow = NurbsSpec(duration_s=8.0)
    fast = dataclasses.replace(slow, spacing_s=(0.1, 0.2))
    v_slow = coverage(random_nurbs(slow, seed=0, count=6), DT).velocity_p99_um_s
    v_fast = coverage(random_nurbs(fast, seed=0, count=6), DT).velocity_p99_um_s
    assert 1.4 < v_fast / v_slow < 2.8  # about 2 (a statistical estimate)


def test_default_velocity_reached():
    v99 = velocity_reached(NurbsSpec(duration_s=1.0), count=4)
    assert 40.0 < v99 < 120.0  # about 70 µm/s: the paper's spacing is slow
    vmax = velocity_reached(NurbsSpec(duration_s=1.0), count=4, quantile=1.0)
    assert v99 < vmax < 250.0


def test_spec_for_velocity_reaches_its_target():
    base = NurbsSpec(duration_s=4.0)
    fast = spec_for_velocity(800.0, base, count=4)
    assert fast.spacing_s[1] / fast.spacing_s[0] == pytest.approx(2.0)
    assert fast.filter_hz / 20.0 == pytest.approx(0.4 / fast.spacing_s[1])
    assert (fast.mean_um, fast.std_um, fast.duration_s) == (25.0, 10.0, 4.0)
    xs = random_nurbs(fast, seed=11, count=4)
    c = coverage(xs, DT)
    assert c.velocity_p99_um_s == pytest.approx(800.0, rel=0.2)
    assert all(_within(x, fast) for x in xs)


def test_spec_for_velocity_covers_a_50_rad_s_sine():
    # A wider spread reaches a 1500 µm/s 99th percentile within 3e5 µm/s².
    base = NurbsSpec(duration_s=4.0, mean_um=30.0, std_um=15.0)
    fast = spec_for_velocity(1500.0, base, count=4)
    data = coverage(random_nurbs(fast, seed=0, count=4), DT)
    test = coverage(sine(0.5, RATE, omega_rad_s=50.0), DT)
    assert data.velocity_max_um_s > test.velocity_max_um_s
    assert data.velocity_p99_um_s > 0.8 * 1500.0


def test_spec_for_velocity_says_when_it_cannot():
    with pytest.raises(ConfigError, match="the most it reaches is"):
        spec_for_velocity(1500.0, NurbsSpec(duration_s=1.0), count=4)
    with pytest.raises(ConfigError):
        spec_for_velocity(-1.0)


def test_mixed_specs_alternate():
    slow = NurbsSpec(duration_s=1.0)
    fast = dataclasses.replace(slow, duration_s=2.0, spacing_s=(0.05, 0.1), filter_hz=80.0)
    xs = random_nurbs([slow, fast], seed=0, count=4)
    assert [x.size for x in xs] == [10000, 20000, 10000, 20000]
    with pytest.raises(ConfigError):
        random_nurbs([], seed=0)


def test_rational_bspline_properties():
    rng = np.random.default_rng(0)
    times = np.cumsum(rng.uniform(0.2, 0.4, 12)) - 0.2
    values = rng.uniform(10.0, 20.0, 12)
    t = np.linspace(times[0], times[-1], 2001)
    # Equal weights: a plain B-spline on the same clamped, averaged knots.
    plain = rational_bspline(times, values, np.full(12, 3.0), 3, t)
    interior = np.convolve(times[1:-1], np.ones(3) / 3, mode="valid")
    knots = np.r_[[times[0]] * 4, interior, [times[-1]] * 4]
    np.testing.assert_allclose(plain, interpolate.BSpline(knots, values, 3)(t), atol=1e-12)
    # Clamped ends and the convex hull.
    weights = rng.uniform(0.5, 2.0, 12)
    x = rational_bspline(times, values, weights, 3, t)
    assert x[0] == pytest.approx(values[0]) and x[-1] == pytest.approx(values[-1])
    assert x.min() >= values.min() and x.max() <= values.max()
    # A heavier weight pulls the curve towards its control point.
    heavy = weights.copy()
    heavy[5] *= 10
    i = np.argmin(np.abs(t - times[5]))
    y = rational_bspline(times, values, heavy, 3, t)
    assert abs(y[i] - values[5]) < abs(x[i] - values[5])


def test_coverage_of_a_sine():
    c = coverage(sine(2 * np.pi / 50, RATE, omega_rad_s=50.0), DT)
    assert c.position_min_um == pytest.approx(0.0, abs=1e-3)
    assert c.position_max_um == pytest.approx(60.0, abs=1e-3)
    assert c.velocity_max_um_s == pytest.approx(1500.0, rel=1e-4)
    assert c.acceleration_max_um_s2 == pytest.approx(75000.0, rel=1e-3)
    assert c.velocity_p99_um_s == pytest.approx(1500.0, rel=1e-3)
    assert c.velocity_p01_um_s < 50.0
    assert c.as_dict()["velocity_max_um_s"] == c.velocity_max_um_s


def test_coverage_pools_trajectories_and_compares():
    slow = sine(1.0, RATE, omega_rad_s=5.0)
    fast = sine(1.0, RATE, omega_rad_s=50.0, amplitude_um=10.0)
    both = coverage([slow, fast], DT)
    assert both.n == 20000
    assert both.velocity_max_um_s == pytest.approx(500.0, rel=1e-3)
    assert both.covers(coverage(fast, DT)) and both.covers(coverage(slow, DT))
    assert not coverage(slow, DT).covers(both)
    assert isinstance(both, Coverage)
    with pytest.raises(DataError):
        coverage(np.array([1.0, np.nan, 2.0]), DT)
    with pytest.raises(DataError):
        coverage(slow, 0.0)


def test_nurbs_family_takes_config_style_settings():
    from piezotrack.trajectories import make

    x = make(
        "nurbs",
        duration_s=2.0,
        rate_hz=RATE,
        seed=0,
        spacing_s=[0.1, 0.2],
        limits={"velocity_um_s": 50.0},
        min_scale=0.01,
    )
    assert x.shape == (20000,)
    assert np.abs(np.gradient(x, DT)).max() <= 50.0 * (1 + 1e-9)


def test_public_names_exist():
    import piezotrack.analysis.metrics
    import piezotrack.trajectories
    import piezotrack.trajectories.families
    import piezotrack.trajectories.nurbs

    for module in (
        piezotrack.trajectories,
        piezotrack.trajectories.families,
        piezotrack.trajectories.nurbs,
        piezotrack.analysis.metrics,
    ):
        missing = [name for name in module.__all__ if not hasattr(module, name)]
        assert not missing, f"{module.__name__}.__all__ names missing objects: {missing}"


def test_nurbs_limits_take_the_range_of_motion_names():
    from piezotrack.trajectories import make

    x = make(
        "nurbs",
        duration_s=1.0,
        rate_hz=RATE,
        seed=0,
        limits={"stroke_um": [10.0, 30.0], "velocity_um_s": 50.0},
        min_scale=0.01,
    )
    assert 10.0 < x.min() and x.max() < 30.0  # inside the stroke less the 1 um margin
    assert np.abs(np.gradient(x, DT)).max() <= 50.0 * (1 + 1e-9)
    with pytest.raises(ConfigError, match=r"limits\.position_um was renamed limits\.stroke_um"):
        make("nurbs", duration_s=1.0, rate_hz=RATE, limits={"position_um": [0.0, 60.0]})


@pytest.mark.parametrize(
    "limits, match",
    [
        (TrajectoryLimits(acceleration_um_s2=0.0), r"limits\.acceleration_um_s2 must be a positive number"),
        (TrajectoryLimits(velocity_um_s=float("inf")), r"limits\.velocity_um_s must be a finite"),
        (TrajectoryLimits(stroke_um=(0.0, 1.5)), r"less a margin of 1.0 µm at each end leaves no room"),
    ],
)
def test_invalid_limits_name_the_field(spec, limits, match):
    with pytest.raises(ConfigError, match=match):
        dataclasses.replace(spec, limits=limits).validate()
