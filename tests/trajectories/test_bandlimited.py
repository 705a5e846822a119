"""Band-limited random trajectories and the motion a bandwidth needs."""

from __future__ import annotations

import numpy as np
import pytest

from piezotrack.errors import ConfigError
from piezotrack.motion import derivatives
from piezotrack.trajectories import make
from piezotrack.trajectories.bandlimited import bandlimited, motion_bound

RATE = 10_000.0


@pytest.mark.parametrize(("band", "low"), [(100.0, None), (150.0, 105.0), (20.0, 5.0)])
def test_no_energy_above_the_band_and_the_amplitude_is_exact(band, low):
    x = bandlimited(2.0, RATE, bandwidth_hz=band, low_hz=low, offset_um=30.0, amplitude_um=7.0, ramp_s=0.0, seed=1)
    assert np.abs(x - 30.0).max() == pytest.approx(7.0, rel=1e-12)
    spectrum = np.abs(np.fft.rfft(x - x.mean()))
    f = np.fft.rfftfreq(x.size, 1 / RATE)
    assert spectrum[f > band * 1.001].max() < 1e-9 * spectrum.max()
    if low is not None:
        assert spectrum[(f > 0.5) & (f < 0.99 * low)].max() < 1e-9 * spectrum.max()


def test_velocity_and_acceleration_stay_within_the_bound_of_a_sine_at_the_band_edge():
    x = bandlimited(2.0, RATE, bandwidth_hz=100.0, low_hz=70.0, amplitude_um=5.0, seed=3)
    v, a = derivatives(x, 1 / RATE)
    v_max, a_max = motion_bound(100.0, 5.0)
    assert np.abs(v).max() <= v_max
    assert np.abs(a).max() <= a_max * 1.05  # the fade adds a little
    assert np.abs(v).max() > 0.3 * v_max  # and it does move fast


def test_starts_and_ends_at_rest_at_the_offset_and_is_reproducible():
    x = bandlimited(1.0, RATE, bandwidth_hz=50.0, offset_um=20.0, amplitude_um=3.0, seed=5)
    assert x[0] == pytest.approx(20.0) and x[-1] == pytest.approx(20.0, abs=1e-3)
    np.testing.assert_array_equal(
        x,
        make("bandlimited", duration_s=1.0, rate_hz=RATE, bandwidth_hz=50.0, offset_um=20.0, amplitude_um=3.0, seed=5),
    )
    assert not np.array_equal(x, bandlimited(1.0, RATE, bandwidth_hz=50.0, offset_um=20.0, amplitude_um=3.0, seed=6))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"bandwidth_hz": 6000.0}, "bandwidth_hz must lie in \\(0, 5000\\) Hz"),
        ({"bandwidth_hz": 50.0, "low_hz": 60.0}, "low_hz must lie in \\(0, bandwidth_hz = 50\\]"),
        ({"amplitude_um": -1.0}, "amplitude_um must be a positive number"),
        ({"ramp_s": 0.8}, "ramp_s must lie in \\[0, duration_s / 2 = 0.5\\]"),
    ],
)
def test_bad_settings_are_refused_naming_them(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        bandlimited(1.0, RATE, **kwargs)


def test_emphasis_scales_the_spectrum_after_the_amplitude_is_set():
    flat = bandlimited(1.0, RATE, bandwidth_hz=80.0, offset_um=0.0, amplitude_um=4.0, ramp_s=0.0, seed=2)
    loud = bandlimited(
        1.0,
        RATE,
        bandwidth_hz=80.0,
        offset_um=0.0,
        amplitude_um=4.0,
        ramp_s=0.0,
        seed=2,
        emphasis=lambda f: np.full(f.shape, 3.0),
    )
    np.testing.assert_allclose(loud, 3.0 * flat, atol=1e-12)
    tilted = bandlimited(
        1.0, RATE, bandwidth_hz=80.0, offset_um=0.0, amplitude_um=4.0, ramp_s=0.0, seed=2, emphasis=lambda f: f / 80.0
    )
    f = np.fft.rfftfreq(flat.size, 1 / RATE)
    ratio = np.abs(np.fft.rfft(tilted)) / np.maximum(np.abs(np.fft.rfft(flat)), 1e-30)
    inside = (f >= 10.0) & (f <= 80.0)
    np.testing.assert_allclose(ratio[inside], f[inside] / 80.0, rtol=1e-9)
    with pytest.raises(ConfigError, match="emphasis must map frequencies"):
        bandlimited(1.0, RATE, bandwidth_hz=80.0, emphasis=lambda f: -np.ones_like(f))
