"""Excitation specified by bandwidth and amplitude, and the lifted velocity cap."""

from __future__ import annotations

import json

import numpy as np
import pytest

from piezotrack.cli import main
from piezotrack.errors import ConfigError
from piezotrack.motion import derivatives
from piezotrack.trajectories.excitation import BandwidthRequest, bandwidth_references, excitation_specs

RATE = 10_000.0


def test_the_request_states_what_a_sine_at_the_bandwidth_needs():
    req = BandwidthRequest.of(150.0, (2.0, 5.0))
    assert req.velocity_um_s == pytest.approx(2 * np.pi * 150 * 5)
    assert req.acceleration_um_s2 == pytest.approx((2 * np.pi * 150) ** 2 * 5)
    with pytest.raises(ConfigError, match="amplitude_um must be"):
        BandwidthRequest.of(150.0, (5.0, 2.0))


def test_references_mix_slow_nurbs_and_band_limited_within_the_amplitudes():
    refs = bandwidth_references(8, 1.0, RATE, bandwidth_hz=100.0, amplitude_um=(2.0, 6.0), seed=0)
    assert len(refs) == 8
    fast = refs[4:]
    peaks = [np.abs(r - r[0]).max() for r in fast]  # each starts at its centre
    assert min(peaks) == pytest.approx(2.0, rel=1e-6) and max(peaks) == pytest.approx(6.0, rel=1e-6)
    for r in fast:
        f = np.fft.rfftfreq(r.size, 1 / RATE)
        spectrum = np.abs(np.fft.rfft(r - r.mean()))
        assert spectrum[f > 130.0].max() < 1e-2 * spectrum.max()  # the 0.1 s fade leaks only a little
        assert (-2.0 <= r).all() and (r <= 62.0).all()
    top = max(np.abs(derivatives(r, 1 / RATE)[0]).max() for r in fast)
    assert top > 0.5 * BandwidthRequest.of(100.0, (2.0, 6.0)).velocity_um_s  # the corner is reached
    same = bandwidth_references(8, 1.0, RATE, bandwidth_hz=100.0, amplitude_um=(2.0, 6.0), seed=0)
    assert all(np.array_equal(a, b) for a, b in zip(refs, same, strict=True))


def test_an_amplitude_that_does_not_fit_the_stroke_is_refused():
    with pytest.raises(ConfigError, match="largest amplitude 40 µm does not fit"):
        bandwidth_references(2, 1.0, RATE, bandwidth_hz=50.0, amplitude_um=(1.0, 40.0))


def test_3000_um_s_needs_the_plants_acceleration_limit():
    with pytest.raises(ConfigError, match="the most it reaches is 28"):
        excitation_specs(1.0, RATE, velocity_um_s=3000.0)
    specs = excitation_specs(1.0, RATE, velocity_um_s=3000.0, max_acceleration_um_s2=1e6)
    assert specs[-1].limits.acceleration_um_s2 == 1e6
    # the default speed keeps the old settings
    assert excitation_specs(1.0, RATE, max_acceleration_um_s2=1e6)[-1].limits.acceleration_um_s2 == 5e5


def test_cli_bandwidth_beyond_the_declared_limit_is_refused_naming_the_key(tmp_path, capsys):
    rc = main(
        [
            "excite",
            "--out",
            str(tmp_path / "x.npz"),
            "--references-only",
            "--count",
            "2",
            "--duration",
            "0.2",
            "--bandwidth-hz",
            "150",
            "--amplitude-um",
            "2:5",
        ]
    )
    assert rc != 0
    err = capsys.readouterr().err
    assert "limits.acceleration_um_s2" in err and "4.441e+06" in err and "--bandwidth-hz" in err


def test_cli_bandwidth_prints_what_it_needs_and_records(tmp_path, capsys):
    plant = tmp_path / "fast.toml"
    plant.write_text("[limits]\nvelocity_um_s = 50000.0\nacceleration_um_s2 = 1e8\n")
    out = tmp_path / "x.npz"
    rc = main(
        [
            "excite",
            "--out",
            str(out),
            "--count",
            "4",
            "--duration",
            "0.2",
            "--bandwidth-hz",
            "150",
            "--amplitude-um",
            "2:5",
            "--plant",
            str(plant),
        ]
    )
    assert rc == 0
    text = capsys.readouterr().out
    assert "needs |velocity| up to 4712 µm/s and |acceleration| up to 4.44e+06 µm/s^2" in text
    side = json.loads((tmp_path / "x.npz.coverage.json").read_text())
    assert side["bandwidth_hz"] == 150.0 and side["amplitude_um"] == [2.0, 5.0]


def test_cli_amplitude_without_bandwidth_and_bad_amplitude_are_refused(tmp_path, capsys):
    assert main(["excite", "--out", str(tmp_path / "x.npz"), "--references-only", "--amplitude-um", "3"]) != 0
    assert "--amplitude-um needs --bandwidth-hz" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["excite", "--out", str(tmp_path / "x.npz"), "--bandwidth-hz", "50", "--amplitude-um", "5:2"])
    assert "'5:2' is not an amplitude" in capsys.readouterr().err


def test_a_loop_magnitude_emphasises_the_band_limited_references():
    kw = dict(bandwidth_hz=100.0, amplitude_um=(3.0, 3.0), slow_fraction=0.0, seed=4)
    flat = bandwidth_references(2, 1.0, RATE, **kw)
    half = bandwidth_references(2, 1.0, RATE, loop_magnitude=lambda f: np.full(np.shape(f), 0.5), **kw)
    tiny = bandwidth_references(2, 1.0, RATE, loop_magnitude=lambda f: np.full(np.shape(f), 1e-3), **kw)
    for a, b, c in zip(flat, half, tiny, strict=True):
        span = np.ptp(a)
        assert np.ptp(b) == pytest.approx(2.0 * span, rel=1e-9)  # 1 / 0.5
        assert np.ptp(c) == pytest.approx(5.0 * span, rel=1e-9)  # capped at MAX_EMPHASIS
        assert (c >= -2.0).all() and (c <= 62.0).all()


def test_cli_bandwidth_same_seed_same_references(tmp_path):
    plant = tmp_path / "fast.toml"
    plant.write_text("[limits]\nvelocity_um_s = 50000.0\nacceleration_um_s2 = 1e8\n")
    runs = []
    for name in ("a.npz", "b.npz"):
        out = tmp_path / name
        assert (
            main(
                [
                    "excite",
                    "--out",
                    str(out),
                    "--count",
                    "2",
                    "--duration",
                    "0.2",
                    "--bandwidth-hz",
                    "100",
                    "--amplitude-um",
                    "3",
                    "--seed",
                    "3",
                    "--plant",
                    str(plant),
                ]
            )
            == 0
        )
        with np.load(out) as data:
            runs.append({k: data[k].copy() for k in data.files})
    assert runs[0].keys() == runs[1].keys()
    assert all(np.array_equal(runs[0][k], runs[1][k]) for k in runs[0])
