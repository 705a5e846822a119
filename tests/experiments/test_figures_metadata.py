"""The report figures read at a glance: units in the axis labels, Hz in the titles, the noise
floor and the settle window drawn and named, and no legend over the data area."""

from __future__ import annotations

import math

import numpy as np
import pytest
from matplotlib.figure import Figure

from piezotrack.analysis.metrics import tracking_errors
from piezotrack.experiments import paper
from piezotrack.experiments import tracking_bandwidth as tb
from piezotrack.experiments.figures import (
    NOISE_FLOOR_GID,
    SETTLE_GID,
    erms_figure,
    error_loops_figure,
    save_figure,
    tracking_errors_figure,
    training_figure,
)
from piezotrack.experiments.stages import SineTest
from piezotrack.trajectory import Trajectory

RATE_HZ = 2000.0
NOISE_UM = 0.05


@pytest.fixture(scope="module")
def sines() -> dict[float, SineTest]:
    """Made-up sine tests (no twin, no training): a PI loop that lags, a compensator that nearly does not."""
    rng = np.random.default_rng(0)
    out = {}
    for w in paper.SINE_OMEGAS_RAD_S:
        period = 2 * math.pi / w
        t = np.arange(int(round(3 * period * RATE_HZ))) / RATE_HZ
        yd = 30 + 30 * np.sin(w * t)
        runs, errors, true_errors = {}, {}, {}
        for name, lag in (("Closed-LSTM", 2e-5), ("PID", 2e-3)):
            true = 30 + 30 * np.sin(w * (t - lag))
            actual = true + rng.normal(0, NOISE_UM, t.size)
            runs[name] = Trajectory(1 / RATE_HZ, {"desired": yd, "actual": actual, "true": true})
            errors[name] = tracking_errors(yd, actual, dt=1 / RATE_HZ, skip_s=period)
            true_errors[name] = tracking_errors(yd, true, dt=1 / RATE_HZ, skip_s=period)
        out[w] = SineTest(w, runs, errors, true_errors, period, t.size)
    return out


@pytest.fixture(scope="module")
def history() -> dict:
    val = list(np.geomspace(0.5, 0.01, 12))
    return {"train_loss": [v * 1.1 for v in val], "val_loss": val, "best_epoch": 12, "output_std_um": 2.5}


@pytest.fixture(scope="module")
def bandwidth() -> tb.TrackingBandwidth:
    methods = ("PID", "PI-PISMC", "Open-LSTM", "Closed-LSTM")
    rows = []
    for test, freqs in (
        ("sine 10 um", (8, 20, 50, 75)),
        ("sine 5 um", (100, 150)),
        ("sine 2 um", (8, 20, 150)),
        ("paper sine 30 um", (0.8, 2.4, 4.8, 8.0)),
        ("band-limited 5 um", (20, 50, 100)),
    ):
        for f in freqs:
            pct = {m: 0.5 * (k + 1) * f / 10 for k, m in enumerate(reversed(methods))}
            rows.append(tb.BandwidthRow(test, float(f), f / 90.0, f > 100, pct, {m: v / 10 for m, v in pct.items()}))
    return tb.TrackingBandwidth(90.0, tuple(rows), methods, {})


def _figures(sines, history, bandwidth) -> dict[str, Figure]:
    return {
        "tracking_errors": tracking_errors_figure(sines),
        "hysteresis_loops": error_loops_figure(sines),
        "erms_vs_frequency": erms_figure(sines, paper.TABLE3, noise_rms_um=NOISE_UM, methods=("PID", "Closed-LSTM")),
        "training_curves": training_figure({"Closed-LSTM": history}),
        "tracking_bandwidth": tb.figure(bandwidth),
    }


@pytest.fixture(scope="module")
def figures(sines, history, bandwidth) -> dict[str, Figure]:
    out = _figures(sines, history, bandwidth)
    for fig in out.values():
        fig.canvas.draw()  # lay out (constrained layout) so extents are final
    return out


def _axes(fig: Figure):
    return [ax for ax in fig.axes if ax.get_visible() and ax.get_label() != "<colorbar>" and ax.lines]


def _legends(fig: Figure):
    return [*fig.legends, *(ax.get_legend() for ax in fig.axes if ax.get_legend() is not None)]


NAMES = ("tracking_errors", "hysteresis_loops", "erms_vs_frequency", "training_curves", "tracking_bandwidth")


@pytest.mark.parametrize("name", NAMES)
def test_axis_labels_carry_units(figures, name):
    for ax in _axes(figures[name]):
        for text in (ax.get_xlabel(), ax.get_ylabel()):
            if text:
                assert "(" in text and any(u in text for u in ("µm", "(s)", "Hz", "(%)", "rad/s")) or text == "epoch", (
                    name,
                    text,
                )
        assert ax.get_ylabel(), name


@pytest.mark.parametrize("name", ("tracking_errors", "hysteresis_loops", "erms_vs_frequency"))
def test_titles_in_hz_with_rad_s_beside(figures, name):
    titles = [ax.get_title() for ax in _axes(figures[name])]
    assert titles and all("Hz" in t for t in titles), titles
    if name != "erms_vs_frequency":
        assert all("rad/s" in t for t in titles), titles
        assert "7.96 Hz (50 rad/s)" in " ".join(titles)


@pytest.mark.parametrize("name", NAMES)
def test_every_legend_lies_outside_every_data_area(figures, name):
    fig = figures[name]
    legends = _legends(fig)
    assert legends, f"{name} has no legend"
    renderer = fig.canvas.get_renderer()
    for legend in legends:
        box = legend.get_window_extent(renderer)
        for ax in _axes(fig):
            area = ax.get_window_extent(renderer)
            overlap = min(box.x1, area.x1) - max(box.x0, area.x0), min(box.y1, area.y1) - max(box.y0, area.y0)
            assert not (overlap[0] > 1 and overlap[1] > 1), f"{name}: a legend covers {ax.get_title()!r}"


def test_the_noise_floor_is_drawn_at_the_plants_noise(figures):
    ax = _axes(figures["erms_vs_frequency"])[0]
    floor = [line for line in ax.lines if line.get_gid() == NOISE_FLOOR_GID]
    assert len(floor) == 1
    assert np.allclose(floor[0].get_ydata(), NOISE_UM)
    assert "noise" in floor[0].get_label() and f"{NOISE_UM:g} µm" in floor[0].get_label()
    labels = [line.get_label() for line in ax.lines]
    assert "PI loop, paper" in labels and "Closed-LSTM, paper" in labels  # the paper's values beside
    assert "Closed-LSTM, true position" in labels
    assert not any(label.startswith("PID") for label in labels)  # the baseline is named the PI loop


def test_the_settle_window_is_shaded_and_in_the_legend(figures, sines):
    fig = figures["tracking_errors"]
    left = [ax for ax in _axes(fig) if "zoom" not in ax.get_title()]
    assert len(left) == len(sines)
    for ax, test in zip(left, sines.values(), strict=True):
        marked = [a for a in (*ax.patches, *ax.lines) if a.get_gid() == SETTLE_GID]
        assert len(marked) == 2  # the shaded window and the line where scoring starts
        line = next(a for a in marked if hasattr(a, "get_xdata"))
        assert line.get_xdata()[0] == pytest.approx(test.skip_s)
    legend_text = [t.get_text() for t in fig.legends[0].get_texts()]
    assert any("settle window" in t and "not scored" in t for t in legend_text)
    assert any("scoring starts" in t for t in legend_text)
    assert "Closed-LSTM, true position" in legend_text  # its residual below the sensor noise


def test_zoom_panels_show_the_compensated_error_true_and_measured(figures):
    zooms = [ax for ax in _axes(figures["tracking_errors"]) if "zoom" in ax.get_title()]
    assert len(zooms) == 4
    for ax in zooms:
        assert sorted(line.get_label() for line in ax.lines) == ["Closed-LSTM, measured", "Closed-LSTM, true position"]


def test_training_curves_are_in_um(figures, history):
    ax = _axes(figures["training_curves"])[0]
    assert "µm" in ax.get_ylabel() and "output std" in ax.get_ylabel()
    val = next(line for line in ax.lines if line.get_label() == "Closed-LSTM, validation")
    assert np.allclose(val.get_ydata(), np.sqrt(history["val_loss"]) * history["output_std_um"])


def test_bandwidth_figure_splits_the_series(figures):
    fig = figures["tracking_bandwidth"]
    axes = _axes(fig)
    assert len(axes) >= 4
    for legend in _legends(fig):
        assert len(legend.get_texts()) <= 8  # methods and markers, not 16 method x test series


def test_figures_save(tmp_path, figures):
    for name, fig in figures.items():
        assert save_figure(fig, tmp_path / f"{name}.png").stat().st_size > 10_000
