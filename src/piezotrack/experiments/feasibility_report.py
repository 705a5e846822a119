"""Figures and the Markdown summary of the feasibility checks.

:func:`feasibility_figures` draws a
:class:`~piezotrack.experiments.feasibility.FeasibilityResult` and
:func:`summary_markdown` writes its figures beside the paper's and the
datasheet's. Nothing here writes files; ``piezotrack feasibility`` does.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from matplotlib.figure import Figure

from piezotrack.analysis.frequency_response import BANDWIDTH_DROP_DB
from piezotrack.characterize import FrequencyResponseData
from piezotrack.experiments.feasibility import (
    DATASHEET,
    PAPER,
    TWIN_REFERENCE,
    DisturbanceRejection,
    FeasibilityResult,
    OpenLoopHysteresis,
    RepeatabilityTest,
    SineTracking,
    StepResponse,
)
from piezotrack.experiments.figures import COLORS, label, new_figure

__all__ = ["feasibility_figures", "summary_markdown"]

# --------------------------------------------------------------------------- figures


def feasibility_figures(result: FeasibilityResult) -> dict[str, Figure]:
    """The checks' figures by file name (``*.png``), ready for ``save_figure``."""
    return {
        "fig5_closed_loop_hysteresis.png": _fig_sines(result.sines),
        "open_loop_hysteresis.png": _fig_open_loop(result.open_loop),
        "step_response.png": _fig_step(result.step),
        "fig9_disturbance_rejection.png": _fig_disturbance(result.disturbance),
        "fig10_repeatability.png": _fig_repeat(result.repeat),
        "frequency_response.png": _fig_frequency(result.frequency),
    }


def _fig_frequency(f: FrequencyResponseData) -> Figure:
    fig, (mag, phase) = new_figure(2, 1, height_in=5.0, sharex=True)
    f.plot((mag, phase), colors=COLORS)
    label(mag, "", "magnitude (dB)", title="Closed loop, reference to measured position (multisine)")
    mag.legend(fontsize=8)
    label(phase, "frequency (Hz)", "phase (deg)")
    return fig


def _fig_sines(sines: Sequence[SineTracking]) -> Figure:
    ncols = 2 if len(sines) > 1 else 1
    nrows = math.ceil(len(sines) / ncols)
    fig, axes = new_figure(nrows, ncols, height_in=2.8 * nrows + 0.4, squeeze=False)
    paper = PAPER["pid_erms_um"]
    for ax, s in zip(axes.ravel(), sines, strict=False):
        ax.plot(s.desired_um, s.desired_um, color=COLORS[6], lw=0.8, ls="--", label="y = yd")
        ax.plot(s.desired_um, s.actual_um, color=COLORS[0], lw=0.7, label="measured")
        ref = paper.get(s.omega_rad_s)  # type: ignore[union-attr]
        extra = f"\npaper PID: {ref:.4f} µm" if ref is not None else ""
        label(
            ax,
            "desired yd (µm)",
            "actual y (µm)",
            title=f"{s.omega_rad_s:g} rad/s: erms {s.errors.erms_um:.4f} µm{extra}",
        )
        ax.set_aspect("equal", adjustable="datalim")
    for ax in axes.ravel()[len(sines) :]:
        ax.set_visible(False)
    fig.suptitle("Closed-loop hysteresis, PI on the twin (cf. paper Fig. 5)")
    return fig


def _fig_open_loop(o: OpenLoopHysteresis) -> Figure:
    fig, ax = new_figure()
    o.plot(ax, colors=COLORS)
    label(ax, "voltage (V)", "position (µm)", title="Open-loop hysteresis (controller off)")
    return fig


def _fig_step(s: StepResponse) -> Figure:
    fig, ax = new_figure()
    s.plot(ax, colors=COLORS)
    ax.set_xlim(-10, 60)
    label(ax, "time from step (ms)", "position (µm)", title=f"Reference step {s.start_um:g} → {s.end_um:g} µm")
    return fig


def _fig_disturbance(d: DisturbanceRejection) -> Figure:
    fig, (top, bottom) = new_figure(2, 1)
    d.plot((top, bottom), colors=COLORS)
    label(top, "time (s)", "position (µm)", title="(a) response with disturbance (cf. Fig. 9)")
    label(bottom, "time from disturbance (ms)", "deviation (µm)", title="(b) enlargement")
    return fig


def _fig_repeat(r: RepeatabilityTest) -> Figure:
    fig, (top, mid, bottom) = new_figure(3, 1, sharex=True, height_in=6.6)
    r.plot((top, mid, bottom), colors=COLORS)
    label(top, "", "position (µm)", title=f"Random NURBS reference, {r.stats.n_repeats} runs")
    label(mid, "", "variance (µm²)", title="(a) variance of the actual trajectory (Eq. 14)")
    bottom.axhline(
        PAPER["repetition_error_um"],
        color=COLORS[1],
        lw=1.0,
        ls="--",  # type: ignore[arg-type]
        label="paper: most below 0.3 µm",
    )
    label(bottom, "time (s)", "repetition error (µm)", title="(b) repetition error (Eq. 13)")
    return fig


# --------------------------------------------------------------------------- summary


def _ms(seconds: float) -> str:
    return f"{seconds * 1e3:.1f} ms" if math.isfinite(seconds) else "did not settle"


def summary_markdown(result: FeasibilityResult, *, command: str = "", plant_source: str = "the reference twin") -> str:
    """The figures measured, beside the paper's and the datasheet's, as Markdown.

    Parameters
    ----------
    result : FeasibilityResult
    command : str
        The command line that produced the result, quoted in the summary.
    plant_source : str
        Where the plant configuration came from (a file name).
    """
    o, s, d, r = result.open_loop, result.step, result.disturbance, result.repeat
    twin = TWIN_REFERENCE
    lines = [
        "# Closed-loop feasibility on the twin (paper Sec. 4.2)",
        "",
        f"Plant: {plant_source} (resolved configuration in `plant.toml`); seed {result.seed}.",
    ]
    if command:
        lines += ["", "Produced by:", "", "```", command, "```"]
    lines += [
        "",
        "## Summary",
        "",
        "| check | twin (measured) | paper / datasheet | TWIN.md reference | figure |",
        "|---|---|---|---|---|",
        f"| open-loop hysteresis width, 0–150 V at {o.frequency_hz:g} Hz | "
        f"{o.width_percent:.1f} % of {o.span_um:.1f} µm ({o.width_um:.2f} µm) | — | "
        f"~{twin['open_loop_width_percent']:g} % | `open_loop_hysteresis.png` |",
        f"| 2 % settling, step {s.start_um:g} → {s.end_um:g} µm | {_ms(s.settling_time_s)} "
        f"(measured output: {_ms(s.settling_time_measured_s)}) | "
        f"{DATASHEET['step_response_s'] * 1e3:g} ms (datasheet step response) | "
        f"~{twin['settling_s'] * 1e3:g} ms | `step_response.png` |",
        f"| recovery after a {d.disturbance:g} {d.unit} disturbance | {_ms(d.recovery_time_s)} "
        f"(peak {d.peak_deviation_um:.2f} µm) | ~{PAPER['recovery_s'] * 1e3:g} ms (Fig. 9) | "
        f"~{twin['recovery_s'] * 1e3:g} ms | `fig9_disturbance_rejection.png` |",
        f"| mean variance, {r.stats.n_repeats} repeats (Eq. 14) | "
        f"{r.stats.mean_variance_um2:.2e} µm² | ~{PAPER['variance_um2']:.0e} µm² (Fig. 10a) | "
        f"~{twin['variance_um2']:.1e} µm² | `fig10_repeatability.png` |",
        f"| repetition error (Eq. 13): max / 99th pct / mean | "
        f"{r.stats.max_repetition_error_um:.2f} / {r.p99_repetition_error_um:.2f} / "
        f"{r.stats.mean_repetition_error_um:.2f} µm | mostly < {PAPER['repetition_error_um']:g} µm "
        f"(Fig. 10b) | ~{twin['repetition_error_um']:.2f} µm | `fig10_repeatability.png` |",
    ]
    bw = result.frequency.bandwidth_hz
    lines.append(
        f"| closed-loop -{BANDWIDTH_DROP_DB:g} dB bandwidth (multisine, reference to measured) | "
        + (f"{bw:.1f} Hz" if math.isfinite(bw) else "not reached")
        + " | — | — | `frequency_response.png` |"
    )
    for sine in result.sines:
        w = sine.omega_rad_s
        paper = PAPER["pid_erms_um"].get(w)  # type: ignore[union-attr]
        ref = twin["pi_erms_um"].get(w)  # type: ignore[union-attr]
        dev = f" ({100 * (sine.errors.erms_um / paper - 1):+.1f} %)" if paper else ""
        f_hz = w / (2 * math.pi)
        lines.append(
            f"| PI erms, 30 + 30 sin({w:g} t) µm ({f_hz:.2f} Hz, {result.in_bandwidths(f_hz):.3f} x bandwidth) | "
            f"{sine.errors.erms_um:.4f} µm{dev} | "
            f"{paper if paper is not None else '—'} µm (Table 3, PID) | "
            f"{ref if ref is not None else '—'} µm | `fig5_closed_loop_hysteresis.png` |"
        )
    lines += [
        "",
        "## How each figure is measured",
        "",
        f"- **PI erms** (Eq. 19): measured output against `30 + 30 sin(w t)` µm at "
        f"{result.config.sampling.rate_hz:g} Hz, the first period skipped, the next three "
        "evaluated; the plot shows actual against desired (paper Fig. 5).",
        f"- **Open-loop hysteresis width**: controller off, voltage "
        f"`75 - 75 cos(2 pi {o.frequency_hz:g} t)` V from rest, last of three cycles; the "
        "largest vertical distance between the descending and ascending branch of the true "
        f"position against voltage (widest at {o.width_at_V:.0f} V), over the position span.",
        f"- **Settling**: the time after the step from which the true position stays within "
        f"±{100 * s.band_fraction:g} % of the step height "
        f"(±{s.band_fraction * abs(s.end_um - s.start_um):.2f} µm) of the target.",
        f"- **Disturbance recovery**: a {d.disturbance:g} {d.unit} step added to the controller output "
        f"at t = {d.t_onset_s:g} s while holding {d.hold_um:g} µm. The measured deviation is "
        f"smoothed by a centred {d.filter_s * 1e3:g} ms moving average; its noise level "
        f"({d.noise_rms_um:.4f} µm rms) is taken over the second before the step. Recovery is "
        f"the time from the step until the filtered deviation, after its peak, is back within "
        f"{d.band_factor:g}× that level (±{d.band_um:.3f} µm) and stays there for "
        f"{d.hold_s * 1e3:g} ms. Peak deviation of the true position: "
        f"{d.peak_deviation_true_um:.2f} µm.",
        f"- **Repeatability**: one random NURBS reference (Eq. 11), "
        f"{r.time_s.size * result.config.dt:g} s, played {r.stats.n_repeats} times with "
        "different sensor noise; variance (Eq. 14, 1/n) and repetition error (Eq. 13, max − "
        "min) of the measured output at each sample. The largest repetition error over a "
        "trajectory is an extreme value of the sensor noise "
        f"({result.config.sensor.noise_rms_um:g} µm rms per sample) and grows with the number "
        'of samples; the paper\'s "most repetition errors below 0.3 µm" is better compared '
        "with the 99th percentile.",
        "- **Frequency response**: a multisine (Schroeder phases, "
        f"{result.frequency.frequency_hz.size} lines from {result.frequency.frequency_hz[0]:g} to "
        f"{result.frequency.frequency_hz[-1]:g} Hz, within half the declared speed and acceleration) "
        "around mid-stroke; magnitude and phase of measured over reference at each line, "
        "bandwidth where the magnitude first falls "
        f"{BANDWIDTH_DROP_DB:g} dB below its value at the lowest line.",
        "",
        "## Frequency response",
        "",
        result.frequency.table(),
        "",
    ]
    return "\n".join(lines)
