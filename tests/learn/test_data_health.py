"""The data-health detectors on constructed signals: each finds its pathology and nothing on clean data."""

from __future__ import annotations

import numpy as np
import pytest

from piezotrack.baselines.prandtl_ishlinskii import play
from piezotrack.learn.data_health import (
    SATURATION_DILATE,
    assess_recording,
    detect_leading_transient,
    detect_orientation,
    detect_quantisation,
    detect_saturation,
    detect_step_reference,
    motion_envelope,
)
from piezotrack.trajectory import Trajectory


@pytest.fixture
def rng():
    return np.random.default_rng(3)


# --- quantisation -----------------------------------------------------------------------


def test_quantisation_finds_an_encoder_step(rng):
    x = 2.0 * np.sin(np.linspace(0, 30, 20000)) + rng.normal(0, 0.01, 20000)
    q = detect_quantisation(np.round(x / 0.004) * 0.004, name="actual")
    assert q.found and q.step == pytest.approx(0.004, rel=1e-6)
    assert q.levels < 1100 and q.count > 1000 and q.mask.shape == x.shape
    assert "0.004" in q.description and "actual" in q.description


def test_quantisation_finds_a_grid_with_an_offset_and_skipped_levels(rng):
    levels = 0.37 + 0.25 * rng.integers(0, 40, 5000) * 2  # every other level of a 0.25 grid, offset
    q = detect_quantisation(levels)
    assert q.found and q.step == pytest.approx(0.5, rel=1e-6)


def test_quantisation_not_found_on_a_continuous_signal(rng):
    q = detect_quantisation(np.sin(np.linspace(0, 30, 20000)) + rng.normal(0, 0.01, 20000))
    assert not q.found and q.step == 0.0 and q.count == 0 and not q.mask.any()


def test_quantisation_not_found_where_every_value_differs_even_on_a_fine_grid():
    # positions written with 4 decimals but never repeating: a fine grid, not a quantised sensor
    x = np.round(50 + 50 * np.sin(np.linspace(0, 7, 20000)), 4)
    q = detect_quantisation(x)
    assert not q.found and q.levels > 10000


# --- a saturated closed loop --------------------------------------------------------------


def servo(reference: np.ndarray, dt: float, speed_limit: float) -> np.ndarray:
    """A first-order loop whose speed saturates at ``speed_limit``."""
    y = np.zeros_like(reference)
    for k in range(1, y.size):
        v = np.clip(20.0 * (reference[k - 1] - y[k - 1]), -speed_limit, speed_limit)
        y[k] = y[k - 1] + v * dt
    return y


def square(n: int, dt: float, amplitude: float, period_s: float) -> np.ndarray:
    t = np.arange(n) * dt
    return amplitude * (np.floor(2 * t / period_s) % 2)


def test_saturation_found_where_a_square_wave_drives_the_loop_at_its_speed_limit():
    dt = 0.01
    r = square(1000, dt, 10.0, 4.0)  # 10 mm steps every 2 s
    y = servo(r, dt, speed_limit=10.0)  # at most 10 mm/s: 1 s per step
    s = detect_saturation(Trajectory(dt, {"reference": r, "actual": y}, name="servo"))
    assert s.found and s.speed_limit == pytest.approx(10.0, rel=1e-6)
    ramp = np.abs(np.gradient(y, dt)) > 9.9
    assert s.mask[ramp].mean() > 0.9  # the ramps are in the mask
    assert s.speed_samples > 100 and s.count >= s.speed_samples
    assert not s.mask[-1]  # settled at the end
    assert "speed limit" in s.description and "left out of training" in s.description


def test_saturation_mask_is_dilated_by_five_samples():
    dt = 0.01
    r = square(1200, dt, 10.0, 12.0)
    y = servo(r, dt, speed_limit=5.0)
    s = detect_saturation(Trajectory(dt, {"reference": r, "actual": y}))
    raw = np.flatnonzero(s.mask)
    core = np.flatnonzero(np.abs(np.gradient(y, dt)) >= 0.9 * s.speed_limit)
    assert raw[0] <= core[0] - SATURATION_DILATE + 1


def test_saturation_not_found_on_a_linear_loop_following_a_sine():
    dt = 0.01
    t = np.arange(2000) * dt
    r = 5 + 3 * np.sin(2 * np.pi * 0.2 * t)
    y = servo(r, dt, speed_limit=1e9)
    s = detect_saturation(Trajectory(dt, {"reference": r, "actual": y}))
    assert not s.found and s.count == 0


def test_saturation_found_where_the_voltage_sits_at_its_rail():
    dt = 1e-3
    t = np.arange(4000) * dt
    r = 30 + 20 * np.sin(2 * np.pi * t)
    v = np.clip(120 * np.sin(2 * np.pi * t), -30, 100)
    s = detect_saturation(Trajectory(dt, {"reference": r, "actual": r, "voltage": v}))
    assert s.found and s.rail_samples > 100
    assert s.mask[np.argmax(v)] and not s.mask[np.argmax(v) + 250]


# --- step references and the envelope ------------------------------------------------------


def test_step_reference_found_and_the_envelope_comes_from_the_actual_motion():
    dt = 0.01
    r = square(1000, dt, 10.0, 4.0)
    y = servo(r, dt, speed_limit=10.0)
    rec = Trajectory(dt, {"reference": r, "actual": y})
    steps = detect_step_reference(rec)
    assert steps.found and steps.count == 4 and steps.largest_jump == pytest.approx(10.0)
    env = motion_envelope([rec])
    assert env.source == "actual"
    assert env.rate_limit_um_s == pytest.approx(10.0, rel=0.05)  # not 10 mm / 10 ms = 1000 mm/s
    assert env.envelope.stroke_um == (0.0, 10.0)


def test_no_steps_on_a_smooth_reference_and_the_envelope_is_the_references():
    dt = 0.01
    t = np.arange(1000) * dt
    r = 3 * np.sin(2 * np.pi * 0.5 * t)
    rec = Trajectory(dt, {"reference": r, "actual": r})
    assert not detect_step_reference(rec).found
    env = motion_envelope([rec])
    assert env.source == "reference"
    assert env.rate_limit_um_s == pytest.approx(3 * np.pi, rel=0.02)


# --- leading rest and steps (open loop) ------------------------------------------------------


def lab_voltage(dt: float, rng, *, rest_s=3.3, step_V=-87.0, step_s=0.12, n_s=7.0) -> np.ndarray:
    n = int(round(n_s / dt))
    t = np.arange(n) * dt
    u = np.zeros(n)
    i0, i1 = int(round(rest_s / dt)), int(round((rest_s + step_s) / dt))
    u[i0:i1] = step_V
    u[i1:] = 150 * np.sin(2 * np.pi * (t[i1:] - t[i1]) + np.arcsin(step_V / 150))
    return u + rng.normal(0, 0.05, n)


def ringing_output(u: np.ndarray, dt: float) -> np.ndarray:
    """A second-order mode (300 Hz, damping 0.03) driven by 0.3 um/V of u: rings after a step."""
    w, z = 2 * np.pi * 300, 0.03
    y = np.zeros_like(u)
    v = 0.0
    for k in range(1, u.size):
        a = w * w * (0.3 * u[k - 1] - y[k - 1]) - 2 * z * w * v
        v += a * dt
        y[k] = y[k - 1] + v * dt
    return y


def test_leading_rest_and_step_with_ringing_are_found(rng):
    dt = 2e-4
    u = lab_voltage(dt, rng)
    lt = detect_leading_transient(u, dt, y=ringing_output(u, dt))
    assert lt.found and lt.rest_end * dt == pytest.approx(3.3, abs=0.005)
    assert len(lt.steps) == 1 and lt.steps[0][1] == pytest.approx(-87.0, abs=0.5)
    assert lt.ringing
    assert lt.start * dt == pytest.approx(3.42, abs=0.01)
    assert lt.mask[: lt.start].all() and not lt.mask[lt.start :].any()
    assert lt.description.startswith("0.00-3.42 s: rest, then a -87 V step with ringing")


def test_a_rest_alone_is_found_and_a_step_without_ringing_says_so(rng):
    dt = 2e-4
    u = lab_voltage(dt, rng, step_V=-87.0)
    lt = detect_leading_transient(u, dt, y=0.3 * u)  # no dynamics: no ringing
    assert lt.found and not lt.ringing and "with ringing" not in lt.description
    u = lab_voltage(dt, rng, step_s=0.0, step_V=0.0)
    lt = detect_leading_transient(u, dt)
    assert lt.found and lt.steps == () and lt.description == "0.00-3.30 s: rest"


def test_no_leading_transient_on_a_sine_from_the_start(rng):
    dt = 2e-4
    t = np.arange(20000) * dt
    lt = detect_leading_transient(150 * np.sin(2 * np.pi * t) + rng.normal(0, 0.05, t.size), dt)
    assert not lt.found and lt.start == 0 and not lt.mask.any()


# --- orientation ----------------------------------------------------------------------------


@pytest.fixture
def hysteresis():
    t = np.linspace(0, 3, 9000)
    u = 75 - 75 * np.cos(2 * np.pi * t)
    y = play(u, [0.0, 30.0, 60.0]) @ [0.3, 0.1, 0.05]
    return u, y


def test_a_piezo_loop_is_counter_clockwise(hysteresis):
    u, y = hysteresis
    o = detect_orientation(u, y)
    assert o.orientation == "counter-clockwise" and not o.found and o.relative_area > 0
    assert o.lag_samples > 0  # the output lags


def test_a_loop_of_swapped_columns_is_clockwise_and_found(hysteresis):
    u, y = hysteresis
    o = detect_orientation(y, u)
    assert o.found and o.orientation == "clockwise" and o.mask.all()
    assert "swapped columns" in o.description and "leading" in o.description


def test_an_output_leading_its_input_is_found():
    t = np.linspace(0, 4, 8000)
    u = 100 * np.sin(2 * np.pi * t)
    o = detect_orientation(u, 0.3 * np.sin(2 * np.pi * t + 0.3))
    assert o.found and o.orientation == "clockwise"


def test_an_inverted_sign_is_found(hysteresis):
    u, y = hysteresis
    o = detect_orientation(u, -y)
    assert o.found and o.gain_sign == -1.0 and "inverted sign" in o.description


def test_a_static_gain_has_no_loop(hysteresis):
    u, _ = hysteresis
    o = detect_orientation(u, 0.4 * u)
    assert o.orientation == "none" and not o.found


# --- the whole recording --------------------------------------------------------------------


def test_assess_an_open_loop_recording(rng):
    dt = 2e-4
    u = lab_voltage(dt, rng)
    rec = Trajectory(dt, {"voltage": u, "actual": ringing_output(u, dt)}, name="stack")
    report = assess_recording(rec)
    assert report.saturation is None and report.step_reference is None
    assert report.leading.found and report.orientation is not None
    assert report.exclude_mask.sum() == report.leading.start
    assert any("rest" in d for d in report.descriptions)
    assert str(report).startswith("stack: ")


def test_assess_a_saturated_closed_loop():
    dt = 0.01
    r = square(1000, dt, 10.0, 4.0)
    y = np.round(servo(r, dt, speed_limit=10.0), 3)  # a 1 um encoder on a mm axis
    report = assess_recording(Trajectory(dt, {"reference": r, "actual": y}))
    kinds = {type(f).__name__ for f in report.findings}
    assert kinds == {"Saturation", "StepReference", "Quantisation"}
    assert report.leading is None and report.orientation is None
    # left out: the saturated samples and every step response until the loop has settled
    assert np.array_equal(report.exclude_mask, report.saturation.mask | report.step_reference.transient)
    assert report.exclude_mask.sum() >= report.saturation.count
    # each 10-unit step takes 1 s at the speed limit and settles within 0.3 s more: the last 0.5 s of every
    # 2 s half-period is settled motion, kept for training (but the 5 samples dilated before the next jump);
    # the first 0.9 s after each jump is not
    phase = (np.arange(r.size) * dt) % 2.0
    assert not report.exclude_mask[(phase > 1.5) & (phase < 1.9)].any()
    assert report.exclude_mask[(phase > 0.0) & (phase < 0.9) & (np.arange(r.size) > 200)].all()  # from the first jump


def test_an_uncorrelated_output_has_no_loop_and_no_sign(rng):
    u = 75 - 75 * np.cos(np.linspace(0, 6 * np.pi, 6000))
    o = detect_orientation(u, rng.normal(0, 1, u.size))
    assert o.orientation == "none" and not o.found and "barely correlate" in o.description


def test_a_fast_smooth_reference_that_outruns_its_loop_is_no_step():
    """A 200 Hz band-limited reference changes more per sample than the lagging, attenuated position,
    sample after sample; only isolated changes are jumps (the fast-tracking excitation was read as steps)."""
    dt = 1e-4
    t = np.arange(20000) * dt
    r = 30 + 5 * np.sin(2 * np.pi * 150 * t) + 3 * np.sin(2 * np.pi * 190 * t + 1.0)
    y = 30 + 0.3 * 5 * np.sin(2 * np.pi * 150 * t - 1.2) + 0.3 * 3 * np.sin(2 * np.pi * 190 * t - 0.4)
    found = detect_step_reference(Trajectory(dt, {"reference": r, "actual": y}))
    assert np.abs(np.diff(r)).max() > 2 * np.abs(np.diff(y)).max()  # it does outrun the loop
    assert not found.found, found.description
    r_step = r.copy()
    r_step[10000:] += 20.0  # one real jump on top
    assert detect_step_reference(Trajectory(dt, {"reference": r_step, "actual": y})).count == 1
