"""The one range-of-motion type and the one derivative function."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from piezotrack.errors import ConfigError, DataError, RangeError
from piezotrack.learn.model import Envelope
from piezotrack.motion import MotionRange, RangeFinding, derivatives, step_rates
from piezotrack.plant import PlantLimits
from piezotrack.trajectories.coverage import coverage
from piezotrack.trajectories.nurbs import NurbsSpec, TrajectoryLimits
from piezotrack.twin import PlantConfig, TwinPlant

DT = 1e-4


def test_derivatives_are_exact_for_a_parabola_inside_and_one_sided_at_the_ends():
    t = np.arange(50) * DT
    x = 3.0 + 2.0 * t + 0.5 * 400.0 * t**2  # v = 2 + 400 t, a = 400
    v, a = derivatives(x, DT)
    np.testing.assert_allclose(v[1:-1], 2.0 + 400.0 * t[1:-1], rtol=1e-9)
    np.testing.assert_allclose(a[2:-2], 400.0, rtol=1e-6)
    assert v[0] == pytest.approx((x[1] - x[0]) / DT)


def test_derivatives_work_per_row_and_give_zeros_without_motion():
    rows = np.stack([np.arange(5.0), 2 * np.arange(5.0)])
    v, _ = derivatives(rows, 1.0)
    np.testing.assert_allclose(v, [[1.0] * 5, [2.0] * 5])
    v1, a1 = derivatives(np.array([7.0]), DT)
    assert v1.tolist() == [0.0] and a1.tolist() == [0.0]


def test_every_range_type_is_the_one_type():
    assert Envelope is MotionRange
    assert isinstance(PlantLimits(), MotionRange)
    assert isinstance(TrajectoryLimits(), MotionRange)
    assert isinstance(NurbsSpec(duration_s=1.0).limits, MotionRange)
    assert isinstance(TwinPlant().limits, MotionRange)
    assert PlantConfig().limits.motion == MotionRange((-5.0, 65.0), 5000.0, 1e6)
    assert TwinPlant().limits.motion == PlantConfig().limits.motion
    assert TwinPlant().limits.voltage_V == (-30.0, 150.0)


def test_coverage_and_envelope_measure_alike():
    rng = np.random.default_rng(0)
    signals = [np.cumsum(rng.normal(size=300)) for _ in range(3)]
    assert coverage(signals, DT).motion == MotionRange.covering(signals, DT)
    one = MotionRange.of(signals[1], DT)
    speed, acc = step_rates(signals[1], DT)
    assert one == MotionRange((signals[1].min(), signals[1].max()), speed.max(), acc.max())
    assert MotionRange.covering(signals, DT).covers(one) and not one.covers(MotionRange.covering(signals, DT))


def test_findings_name_quantity_worst_sample_value_bound_and_count():
    r = MotionRange((0.0, 10.0), 1000.0, 1e12)
    x = np.full(100, 5.0)
    x[40] = 12.0  # 2 um above the stroke, and a 7 um spike: 7e4 um/s sample to sample either side
    found = r.findings(x, DT)
    assert [f.quantity for f in found] == ["position", "velocity"]
    pos, vel = found
    assert (pos.sample, pos.value, pos.limit, pos.count, pos.unit) == (40, 12.0, 10.0, 1, "µm")
    assert vel.sample in (39, 40, 41) and vel.value == pytest.approx(7.0 / DT) and vel.count == 3
    assert pos.time_s == pytest.approx(40 * DT) and pos.excess == pytest.approx(2.0)
    assert "position reaches 12 µm at sample 40" in str(pos)
    assert r.findings(x, DT, quantities=("velocity",)) == (vel,)
    assert r.findings(np.full(10, 5.0), DT) == ()


def test_tolerance_widens_every_bound_by_its_fraction():
    r = MotionRange((0.0, 10.0), 100.0, 1e6)
    w = r.widened(0.1)
    assert w.stroke_um == pytest.approx((-1.0, 11.0)) and type(w) is MotionRange
    assert (w.velocity_um_s, w.acceleration_um_s2) == pytest.approx((110.0, 1.1e6))
    x = np.linspace(0.0, 10.5, 5000)  # 10.5 um: outside, but inside 10 % of the span
    assert [f.quantity for f in r.findings(x, DT)] == ["position"]
    assert r.findings(x, DT, tolerance=0.1) == ()


def test_require_raises_a_range_error_carrying_the_findings():
    r = MotionRange((0.0, 60.0), 100.0, 1e9)
    x = np.linspace(0.0, 1.0, 20)  # 1 um in 1.9 ms: 526 um/s
    with pytest.raises(
        RangeError,
        match=r"^ramp leaves the range of motion: \|velocity\| reaches 526.3 µm/s"
        r".*; slow it down$",
    ) as caught:
        r.require(x, DT, what="ramp", advice="slow it down")
    err = caught.value
    assert isinstance(err, DataError) and isinstance(err, ValueError)
    assert (err.quantity, err.unit) == ("velocity", "µm/s")
    assert err.value == pytest.approx(1.0 / 19 / DT) and err.limit == 100.0
    assert len(err.findings) == 1 and isinstance(err.findings[0], RangeFinding)
    assert err.findings[0].count == 20 and 0 <= err.sample < 20  # a constant speed: every sample
    r.require(x, DT, quantities=("position",))  # position alone is inside


def test_unknown_quantity_is_refused_with_the_known_ones():
    with pytest.raises(ConfigError, match="unknown quantity 'speed'; choose from position, velocity"):
        MotionRange((0, 1), 1, 1).findings(np.zeros(3), DT, quantities=("speed",))


@pytest.mark.parametrize(
    "field, value, match",
    [
        ("stroke_um", (5.0, 1.0), r"limits\.stroke_um must be finite with lowest < highest"),
        ("stroke_um", 3.0, r"limits\.stroke_um must be a pair"),
        ("velocity_um_s", 0.0, r"limits\.velocity_um_s must be a positive number"),
        ("acceleration_um_s2", float("nan"), r"limits\.acceleration_um_s2 must be a positive number"),
    ],
)
def test_validate_names_the_field(field, value, match):
    bad = dataclasses.replace(MotionRange((0.0, 1.0), 1.0, 1.0), **{field: value})
    with pytest.raises(ConfigError, match=match):
        bad.validate()


def test_an_empty_range_is_refused():
    with pytest.raises(RangeError, match="at least one sample"):
        MotionRange.of(np.array([]), DT)
    with pytest.raises(RangeError, match="at least one trajectory"):
        MotionRange.covering([], DT)
