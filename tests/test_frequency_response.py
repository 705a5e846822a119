"""Frequency response: a known linear filter, the H1 estimate, the twin, and bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import freqz, lfilter

from piezotrack.analysis.frequency_response import bandwidth_hz, estimate_h1, measure, multisine, response_at
from piezotrack.errors import ConfigError, DataError

DT = 1e-4
FC = 40.0  # Hz, corner of the test filter


@pytest.fixture
def lowpass():
    """A first-order discrete low-pass (unity DC gain) and its exact response."""
    pole = math.exp(-2 * math.pi * FC * DT)
    b, a = [1 - pole], [1, -pole]

    def exact(f_hz):
        _, h = freqz(b, a, worN=np.asarray(f_hz, float), fs=1 / DT)
        return h

    return (lambda x: lfilter(b, a, x - 30.0) + 30.0), exact


def exact_bandwidth(exact, f_low: float) -> float:
    """Where the exact magnitude falls 3 dB below its value at f_low (the definition)."""
    f = np.linspace(f_low, 200.0, 200_000)
    mag = 20 * np.log10(np.abs(exact(f)))
    return float(f[np.argmax(mag < mag[0] - 3.0)])


def test_multisine_response_matches_the_exact_filter(lowpass):
    filt, exact = lowpass
    f = np.arange(5.0, 305.0, 5.0)
    r = multisine(f, dt=DT, period_s=0.2, periods=2, amplitude_um=5.0, offset_um=30.0)
    fr = response_at(r, filt(r), DT, f, skip_s=0.2)
    h = exact(f)
    # the filter's transient from the fade-in has decayed (time constant 4 ms) after 0.2 s
    assert np.abs(fr.magnitude_db - 20 * np.log10(np.abs(h))).max() < 1e-3
    assert np.abs(fr.phase_deg - np.degrees(np.angle(h))).max() < 1e-2
    # the bandwidth from 5 Hz lines, log-interpolated, within 1 % of the exact one
    assert fr.bandwidth_hz == pytest.approx(exact_bandwidth(exact, 5.0), rel=0.01)
    assert fr.method == "multisine" and np.all(fr.coherence == 1)
    with pytest.raises(ValueError):  # results are read-only
        fr.magnitude_db[0] = 0.0


def test_h1_estimate_of_a_random_recording(lowpass):
    filt, exact = lowpass
    rng = np.random.default_rng(0)
    r = 30.0 + rng.standard_normal(100_000)
    y = filt(r) + 1e-3 * rng.standard_normal(r.size)
    fr = estimate_h1(r, y, DT, segment_s=0.1, f_min_hz=15.0, f_max_hz=300.0)
    h = exact(fr.frequency_hz)
    assert fr.frequency_hz[0] == pytest.approx(20.0) and fr.frequency_hz[-1] <= 300.0
    err_db = np.abs(fr.magnitude_db - 20 * np.log10(np.abs(h)))
    assert err_db.max() < 0.15
    assert np.abs(fr.phase_deg - np.degrees(np.angle(h))).max() < 3.0
    assert fr.bandwidth_hz == pytest.approx(exact_bandwidth(exact, 20.0), rel=0.03)
    assert fr.coherence.min() >= 0.9


def test_the_twins_pi_loop_has_a_bandwidth_of_about_40_hz():
    from piezotrack.twin import TwinPlant

    plant = TwinPlant()
    plant.reset(seed=0)
    fr = measure(plant)
    assert abs(fr.magnitude_db[0]) < 0.5  # integral action: unity gain at 2 Hz
    assert 30.0 <= fr.bandwidth_hz <= 50.0, fr.table()
    assert np.all(np.diff(fr.phase_deg[:8]) < 0)  # lag grows with frequency
    assert fr.magnitude_db[-1] < -10.0  # 150 Hz: well above the bandwidth
    assert "bandwidth" in fr.table()


def test_multisine_stays_within_half_the_speed_and_acceleration_limits():
    f = np.arange(2.0, 102.0, 2.0)
    r = multisine(
        f,
        dt=DT,
        period_s=0.5,
        periods=1,
        amplitude_um=10.0,
        offset_um=30.0,
        velocity_um_s=5000.0,
        acceleration_um_s2=1e6,
    )
    assert np.abs(np.diff(r)).max() / DT <= 2500.0 * (1 + 1e-9)
    assert np.abs(np.diff(r, 2)).max() / DT**2 <= 5e5 * (1 + 1e-9)
    assert r[0] == 30.0 and r.size == 2 * 5000  # fade-in period + one period, from rest
    free = multisine(f, dt=DT, period_s=0.5, periods=1, amplitude_um=10.0, offset_um=30.0)
    assert np.abs(free - 30.0).max() == pytest.approx(10.0)


def test_bandwidth_interpolates_and_is_nan_when_not_reached():
    f = np.array([1.0, 10.0, 100.0])
    assert bandwidth_hz(f, np.array([0.0, -1.0, -5.0])) == pytest.approx(10**1.5)
    assert math.isnan(bandwidth_hz(f, np.array([0.0, -1.0, -2.0])))
    with pytest.raises(DataError, match="increasing"):
        bandwidth_hz(f[::-1], np.zeros(3))


def test_bad_input_is_refused_with_what_would_be_right(lowpass):
    filt, _ = lowpass
    with pytest.raises(ConfigError, match="whole multiple of 1 / period_s"):
        multisine([7.0], dt=DT, period_s=0.2)
    with pytest.raises(ConfigError, match="below Nyquist"):
        multisine([6000.0], dt=DT, period_s=0.2)
    r = multisine([10.0, 20.0], dt=DT, period_s=0.1, periods=2)
    with pytest.raises(DataError, match=r"does not excite \[30.0\] Hz"):
        response_at(r, filt(r), DT, [10.0, 20.0, 30.0], skip_s=0.1)
    with pytest.raises(DataError, match="shapes"):
        response_at(r, r[:-1], DT, [10.0, 20.0])
    with pytest.raises(DataError, match="fewer than one common period"):
        response_at(r, r, DT, [10.0, 20.0], skip_s=0.25)
    bad = r.copy()
    bad[7] = np.nan
    with pytest.raises(DataError, match="actual sample 7"):
        response_at(r, bad, DT, [10.0, 20.0])
    rng = np.random.default_rng(1)
    with pytest.raises(DataError, match="coherence >= 0.9"):  # output unrelated to the input
        estimate_h1(rng.standard_normal(20_000), rng.standard_normal(20_000), DT, segment_s=0.05)
