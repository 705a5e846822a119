"""Tests of the test trajectory families and the registry."""

import math

import numpy as np
import pytest
from scipy import signal

import piezotrack.io
from piezotrack.errors import ConfigError
from piezotrack.trajectories import FAMILIES, make
from piezotrack.trajectories.families import chirp, from_file, multisine, sample_times, sine, steps, triangle
from piezotrack.trajectory import Trajectory

RATE = 10000.0
DT = 1.0 / RATE


def test_sample_times():
    t = sample_times(0.5, RATE)
    assert t.shape == (5000,) and t[0] == 0.0 and t[-1] == pytest.approx(0.4999)
    with pytest.raises(ConfigError):
        sample_times(0.0, RATE)
    with pytest.raises(ConfigError, match="at least 2"):
        sample_times(1e-5, RATE)


def test_sine_is_the_papers_formula():
    x = sine(2.0, RATE, omega_rad_s=50.0)
    t = np.arange(20000) / RATE
    np.testing.assert_allclose(x, 30 + 30 * np.sin(50 * t), rtol=0, atol=1e-12)
    assert x[0] == 30.0
    assert x.min() >= 0.0 and x.max() <= 60.0
    assert x.max() == pytest.approx(60.0, abs=1e-6) and x.min() == pytest.approx(0.0, abs=1e-6)


def test_sine_phase_and_offset():
    x = sine(1.0, RATE, offset_um=20.0, amplitude_um=5.0, phase_rad=-np.pi / 2)
    assert x[0] == pytest.approx(15.0)  # starts at the bottom


@pytest.fixture
def raster():
    return {"offset_um": 30.0, "amplitude_um": 20.0, "period_s": 0.5, "smoothing_s": 0.01}


def test_triangle_sharp_values():
    x = triangle(1.0, RATE, offset_um=30.0, amplitude_um=20.0, period_s=0.5, smoothing_s=0.0)
    assert x[0] == 10.0 and x[1250] == pytest.approx(30.0) and x[2500] == pytest.approx(50.0)
    assert x[5000 - 1] == pytest.approx(10.0 + 40.0 / 2500)
    assert x.min() == 10.0 and x.max() == 50.0


def test_triangle_period_range_and_speed(raster):
    x = triangle(2.0, RATE, **raster)
    n_period = int(raster["period_s"] * RATE)
    np.testing.assert_allclose(x[n_period:], x[:-n_period], atol=1e-9)  # periodic
    rounding = (4 * 20.0 / 0.5) * 0.01 * math.sqrt(2 / math.pi)
    assert x.min() == pytest.approx(10.0 + rounding, rel=1e-6)
    assert x.max() == pytest.approx(50.0 - rounding, rel=1e-6)
    v = np.gradient(x, DT)
    # On the middle of a ramp the speed is the sharp triangle's, 4 A / P.
    assert v[1250] == pytest.approx(160.0, rel=1e-6)
    assert v[3750] == pytest.approx(-160.0, rel=1e-6)
    a = np.gradient(v, DT)
    peak = 2 * 160.0 / (0.01 * math.sqrt(2 * math.pi))
    assert np.abs(a).max() == pytest.approx(peak, rel=1e-3)
    assert abs(v[0]) < 0.01 * 160.0  # starts at rest (one-sided difference at the edge)


def test_triangle_rejects_bad_smoothing(raster):
    with pytest.raises(ConfigError, match="smoothing_s"):
        triangle(1.0, RATE, **{**raster, "smoothing_s": 0.1})


def test_multisine_range_seed_and_spectrum():
    kw = {"frequencies_hz": (2.0, 5.0, 11.0), "offset_um": 30.0, "amplitude_um": 20.0}
    x = multisine(2.0, RATE, seed=1, **kw)
    assert x.min() == pytest.approx(10.0) and x.max() == pytest.approx(50.0)
    np.testing.assert_array_equal(x, multisine(2.0, RATE, seed=1, **kw))
    assert not np.allclose(x, multisine(2.0, RATE, seed=2, **kw))
    spectrum = np.abs(np.fft.rfft(x - x.mean()))
    freqs = np.fft.rfftfreq(x.size, DT)
    top3 = sorted(freqs[np.argsort(spectrum)[-3:]])
    assert top3 == pytest.approx([2.0, 5.0, 11.0])


def test_multisine_rejects_bad_frequencies():
    with pytest.raises(ConfigError, match="Nyquist"):
        multisine(1.0, 100.0, frequencies_hz=(60.0,))
    with pytest.raises(ConfigError, match="amplitudes"):
        multisine(1.0, RATE, frequencies_hz=(1.0, 2.0), amplitudes=(1.0,))


def test_chirp_instantaneous_frequency():
    f0, f1, duration = 2.0, 20.0, 4.0
    x = chirp(duration, RATE, offset_um=30.0, amplitude_um=20.0, f0_hz=f0, f1_hz=f1)
    assert x[0] == 30.0 and x[1] > x[0]
    assert x.min() >= 10.0 and x.max() <= 50.0
    phase = np.unwrap(np.angle(signal.hilbert(x - 30.0)))
    f_inst = np.gradient(phase, DT) / (2 * np.pi)
    t = np.arange(x.size) * DT
    for ti in (0.4, 3.6):  # away from the Hilbert transform's edge effects
        i = int(ti * RATE)
        assert f_inst[i] == pytest.approx(f0 + (f1 - f0) * ti / duration, rel=0.05)
    # Rising frequency: more zero crossings in the last second than in the first.
    crossings = np.flatnonzero(np.diff(np.sign(x - 30.0)) != 0)
    assert np.sum(t[crossings] > 3.0) > 3 * np.sum(t[crossings] < 1.0)


def test_steps_reach_their_levels_smoothly():
    levels = (10.0, 40.0, 25.0)
    x = steps(2.0, RATE, levels_um=levels, dwell_s=0.5, smoothing_s=0.005)
    mids = [2500, 7500, 12500, 17500]
    np.testing.assert_allclose(x[mids], [10.0, 40.0, 25.0, 10.0], atol=1e-9)
    assert x[5000] == pytest.approx(25.0)  # halfway through the first jump
    v = np.gradient(x, DT)
    peak = 30.0 / (0.005 * math.sqrt(2 * math.pi))
    assert np.abs(v).max() == pytest.approx(peak, rel=1e-3)
    assert np.abs(np.diff(x)).max() < peak * DT * 1.001  # no jumps between samples
    assert abs(v[0]) < 1e-9  # starts at rest


def test_steps_random_levels_are_seeded_and_in_range():
    x = steps(5.0, RATE, low_um=20.0, high_um=30.0, seed=4)
    assert x.min() >= 20.0 and x.max() <= 30.0
    np.testing.assert_array_equal(x, steps(5.0, RATE, low_um=20.0, high_um=30.0, seed=4))
    assert not np.allclose(x, steps(5.0, RATE, low_um=20.0, high_um=30.0, seed=5))


def test_registry_names_and_make():
    assert set(FAMILIES) == {"sine", "triangle", "multisine", "chirp", "steps", "nurbs", "bandlimited"}
    np.testing.assert_array_equal(
        make("sine", duration_s=1.0, rate_hz=RATE, omega_rad_s=15.0), sine(1.0, RATE, omega_rad_s=15.0)
    )
    assert make("nurbs", duration_s=1.0, rate_hz=1000.0, seed=0).shape == (1000,)


def test_make_unknown_name_lists_the_known_ones():
    with pytest.raises(ConfigError, match="known: bandlimited, chirp, multisine, nurbs, sine, steps, triangle"):
        make("sawtooth", duration_s=1.0)


@pytest.mark.parametrize(
    "name, kwargs",
    [
        ("sine", {"duration_s": 1.0, "frequency": 3.0}),
        ("steps", {"duration_s": 1.0, "level": 3.0}),
        ("chirp", {"rate_hz": 1000.0}),  # duration_s missing
        ("nurbs", {"duration_s": 1.0, "spacing": (0.1, 0.2)}),
        ("nurbs", {"duration_s": 1.0, "limits": {"speed": 1.0}}),
    ],
)
def test_make_rejects_unknown_or_missing_arguments(name, kwargs):
    with pytest.raises(ConfigError):
        make(name, **kwargs)


def test_from_file_delegates_to_the_reader(monkeypatch, tmp_path):
    calls = []

    def fake_read(path, *, mapping=None, expected_rate_hz=None, rate_tol=1e-3, required=()):
        calls.append((path, mapping, expected_rate_hz, rate_tol, required))
        return Trajectory(1e-3, {"desired": np.arange(100.0), "actual": np.zeros(100)})

    monkeypatch.setattr(piezotrack.io, "read_trajectory", fake_read, raising=False)
    path = tmp_path / "x.csv"
    x = from_file(path, 1000.0, mapping={"yd": "desired"})
    np.testing.assert_array_equal(x, np.arange(100.0))
    x[0] = 5.0  # a writable copy
    assert calls == [(path, {"yd": "desired"}, 1000.0, 1e-3, ("desired",))]
    assert from_file(path, duration_s=0.05).shape == (50,)
    with pytest.raises(ConfigError, match="holds 0.1 s"):
        from_file(path, duration_s=1.0)


def test_from_file_reads_a_csv(tmp_path):
    t = np.arange(50) / RATE
    desired = 30 + 10 * np.sin(2 * np.pi * 5 * t)
    path = tmp_path / "d.csv"
    rows = "\n".join(f"{a:.17g},{b:.17g}" for a, b in zip(t, desired, strict=True))
    path.write_text("time_s,desired_um\n" + rows + "\n")
    np.testing.assert_allclose(from_file(path, RATE), desired)
