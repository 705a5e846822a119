"""The feasibility checks (paper Sec. 4.2) on the twin, their helpers and the report."""

import dataclasses
import math
import os

import numpy as np
import pytest

from piezotrack.cli import main
from piezotrack.errors import ConfigError, DataError
from piezotrack.experiments import feasibility as fz
from piezotrack.experiments.figures import new_figure, save_figure
from piezotrack.twin import PlantConfig

FIGURES = (
    "fig5_closed_loop_hysteresis.png",
    "open_loop_hysteresis.png",
    "step_response.png",
    "fig9_disturbance_rejection.png",
    "frequency_response.png",
    "fig10_repeatability.png",
)


@pytest.fixture(scope="module")
def result():
    return fz.run_feasibility(seed=0, n_repeats=8)


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("feasibility") / "report"
    assert main(["feasibility", "--out", str(out), "--repeats", "6", "--seed", "2"]) == 0
    return out


# --------------------------------------------------------------------------- the figures


def test_closed_loop_tracking_matches_the_paper(result):
    assert [s.omega_rad_s for s in result.sines] == [5.0, 15.0, 30.0, 50.0]
    for s in result.sines:
        assert s.errors.erms_um == pytest.approx(fz.PAPER["pid_erms_um"][s.omega_rad_s], rel=0.05)
        period = 2 * math.pi / s.omega_rad_s
        assert s.time_s[0] == pytest.approx(period, abs=2e-4)  # first period skipped
        assert s.time_s.size * 1e-4 == pytest.approx(3 * period, abs=2e-4)


def test_open_loop_hysteresis_width(result):
    o = result.open_loop
    assert 10.0 <= o.width_percent <= 15.0
    assert 55.0 < o.span_um < 65.0  # 0-150 V spans about the 60 µm stroke
    assert o.voltage_V.min() == pytest.approx(0.0, abs=1e-6)
    assert o.voltage_V.max() == pytest.approx(150.0, abs=1e-3)


def test_step_settles_near_the_datasheet_time(result):
    assert 0.008 <= result.step.settling_time_s <= 0.020
    assert 0.008 <= result.step.settling_time_measured_s <= 0.020


def test_disturbance_is_rejected(result):
    d = result.disturbance
    assert 0.003 < d.recovery_time_s < 0.040
    assert d.peak_deviation_true_um > 0.3  # a real deviation, several times the band
    assert d.band_um < 0.1 * d.peak_deviation_true_um
    assert d.noise_rms_um == pytest.approx(0.05 / math.sqrt(10), rel=0.25)  # 1 ms average


def test_repeatability(result):
    r = result.repeat
    assert r.actual_um.shape == (8, r.reference_um.size)
    assert 1.5e-3 <= r.stats.mean_variance_um2 <= 6e-3  # paper: about 3e-3
    assert r.stats.max_repetition_error_um < 0.5
    assert r.stats.mean_repetition_error_um < 0.3
    assert not np.array_equal(r.actual_um[0], r.actual_um[1])


def test_frequency_response_gives_the_loop_bandwidth(result):
    f = result.frequency
    assert 30.0 <= f.bandwidth_hz <= 50.0  # the PI loop of the reference twin: about 39 Hz
    assert abs(f.magnitude_db[0]) < 0.5 and f.magnitude_db[-1] < -3.0
    assert f.phase_deg[0] > -10 and f.phase_deg[f.frequency_hz <= f.bandwidth_hz][-1] < -30  # lag at the bandwidth
    assert result.in_bandwidths(f.bandwidth_hz) == pytest.approx(1.0)


def test_same_seed_same_result(result):
    again = fz.run_feasibility(seed=0, n_repeats=8, omegas_rad_s=(50.0,))
    assert again.sines[0].errors.erms_um == result.sines[-1].errors.erms_um
    assert again.step.settling_time_s == result.step.settling_time_s
    np.testing.assert_array_equal(again.repeat.actual_um, result.repeat.actual_um)


def test_result_is_frozen(result):
    with pytest.raises(dataclasses.FrozenInstanceError):
        result.seed = 3
    with pytest.raises(ValueError):
        result.repeat.actual_um[0, 0] = 1.0


def test_open_loop_plant_is_refused():
    with pytest.raises(ConfigError, match="controller.kind"):
        fz.run_feasibility(PlantConfig().replace(controller={"kind": "open"}))


def test_stages_are_reported():
    seen = []
    fz.run_feasibility(seed=1, n_repeats=2, omegas_rad_s=(50.0,), repeat_duration_s=0.5, on_stage=seen.append)
    assert tuple(seen) == fz.STAGES


def test_cli_writes_figures_summary_and_config(report):
    for name in (*FIGURES, "feasibility.md", "plant.toml"):
        assert (report / name).is_file(), name
    for name in FIGURES:
        assert (report / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not [p for p in os.listdir(report) if p.endswith(".tmp")]


def test_summary_states_figures_beside_the_paper(report):
    text = (report / "feasibility.md").read_text(encoding="utf-8")
    assert "piezotrack feasibility --out" in text and "--repeats 6" in text and "--seed 2" in text
    bw = float(text.split("dB bandwidth (multisine, reference to measured) | ")[1].split(" Hz")[0])
    assert 30.0 <= bw <= 50.0
    assert "x bandwidth)" in text and "## Frequency response" in text
    for needle in (
        "hysteresis width",
        "settling",
        "disturbance",
        "variance",
        "repetition error",
        "0.3764",
        "3.7567",
        "15 ms",
        "30 ms",
        "3e-03",
        "| check |",
    ):
        assert needle in text, needle


def test_feasibility_refuses_bad_flags(tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["feasibility", "--out", str(tmp_path), "--repeats", "1"])
    assert "--repeats" in capsys.readouterr().err  # the repeatability check needs two runs
    afile = tmp_path / "file"
    afile.write_text("x")
    assert main(["feasibility", "--out", str(afile)]) == 2
    assert "is a file" in capsys.readouterr().err


def test_save_figure_is_atomic(tmp_path, monkeypatch):
    fig, ax = new_figure()
    ax.plot([0, 1], [1, 0])
    target = tmp_path / "a.png"
    save_figure(fig, target)
    before = target.read_bytes()

    def broken(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(fig, "savefig", broken)
    with pytest.raises(RuntimeError):
        save_figure(fig, target)
    assert target.read_bytes() == before  # the old file is untouched
    assert sorted(os.listdir(tmp_path)) == ["a.png"]  # and no temporary file is left
    with pytest.raises(DataError, match=r"\.png"):
        save_figure(fig, tmp_path / "a.jpg")
