"""The main job on the twin: excite, record, train Closed-LSTM, compensate, compare.

:func:`run_demo` returns a :class:`DemoResult`; :func:`write_demo_report`
writes the Markdown report, the PNG figures, the model and the resolved
configuration. The sine tests follow the paper's Table 3: 30 + 30 sin(w t)
µm at w = 5, 15, 30, 50 rad/s, four periods, the first skipped.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import platform
import time
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from piezotrack import __version__
from piezotrack.analysis.metrics import TrackingErrors
from piezotrack.deploy.bench import machine_info
from piezotrack.experiments import paper, stages
from piezotrack.experiments.demo_settings import FULL, QUICK, DemoSettings
from piezotrack.experiments.figures import (
    erms_figure,
    error_loops_figure,
    save_figure,
    tracking_errors_figure,
    training_figure,
)
from piezotrack.experiments.plant_scale import excitation_options, scale_position, stroke_scale
from piezotrack.experiments.report_html import write_html
from piezotrack.experiments.seed_stats import SeedRow, SeedTable, error_rows, sine_key, sine_rows
from piezotrack.experiments.stages import TAIL_S, sine_desired
from piezotrack.io.atomic import atomic_write_text
from piezotrack.learn.closed_lstm import ClosedLSTM
from piezotrack.learn.model_file import save_model
from piezotrack.learn.training import TrainConfig
from piezotrack.methods import fit_method
from piezotrack.trajectories import families
from piezotrack.trajectories.coverage import coverage
from piezotrack.trajectories.excitation import record_excitation
from piezotrack.trajectory import Trajectory
from piezotrack.twin import PlantConfig, TwinPlant

__all__ = [
    "OMEGAS",
    "PAPER_TABLE3",
    "QUICK",
    "TAIL_S",
    "Comparison",
    "DemoResult",
    "DemoSettings",
    "compare",
    "family_desired",
    "run_demo",
    "erms_ratios",
    "sine_desired",
    "summary_line",
    "table3_markdown",
    "table_text",
    "write_demo_report",
]

log = logging.getLogger(__name__)

OMEGAS = paper.SINE_OMEGAS_RAD_S

#: The paper's Table 3 (emax µm, erms µm, eaver %); the demo reproduces its PID and Closed-LSTM rows.
PAPER_TABLE3 = paper.TABLE3


def family_desired(rate_hz: float, seed: int, config: PlantConfig | None = None) -> list[Trajectory]:
    """The other test families, at speeds like the 15–50 rad/s sines (on 0–60 µm, or mapped to
    ``config``'s stroke by :func:`~piezotrack.experiments.plant_scale.scale_position`)."""
    cases = {
        "triangle (raster, 0.2 s period)": families.triangle(
            2.0, rate_hz, amplitude_um=25, period_s=0.2, smoothing_s=0.005
        ),
        "multi-sine 0.5-8 Hz": families.multisine(
            2.0, rate_hz, frequencies_hz=(0.5, 1, 2, 4, 8), amplitude_um=25, seed=seed
        ),
        "chirp 0.5-8 Hz": families.chirp(2.0, rate_hz, amplitude_um=25, f0_hz=0.5, f1_hz=8),
        "smoothed steps": families.steps(2.0, rate_hz, dwell_s=0.25, low_um=5, high_um=55, smoothing_s=0.01, seed=seed),
    }
    if config is not None:
        cases = {name: scale_position(y, config) for name, y in cases.items()}
    return [Trajectory(1 / rate_hz, {"desired": y}, name=name) for name, y in cases.items()]


@dataclasses.dataclass(frozen=True)
class Comparison:
    """PID and Closed-LSTM on one desired trajectory (measured and true position)."""

    name: str
    pid: Trajectory
    lstm: Trajectory
    skip_s: float
    pid_errors: TrackingErrors
    lstm_errors: TrackingErrors
    pid_true: TrackingErrors
    lstm_true: TrackingErrors


@dataclasses.dataclass(frozen=True)
class DemoResult:
    """What :func:`run_demo` measured.

    ``estimator``, ``sines``, ``families``, ``coverage`` and ``table3`` are the
    first seed's; ``spread`` holds Closed-LSTM's figures for every seed of
    :meth:`DemoSettings.learned_seeds` (the sines by :func:`~.seed_stats.sine_key`,
    the families by name).
    """

    settings: DemoSettings
    plant_config: PlantConfig
    estimator: ClosedLSTM
    sines: dict[float, Comparison]
    families: list[Comparison]
    timings_s: dict[str, float]
    coverage: dict[str, float]
    table3: dict[float, stages.SineTest]
    spread: SeedTable


def compare(
    plant: TwinPlant, estimator: ClosedLSTM, desired: Trajectory, skip_s: float, *, allow_extrapolation: bool = False
) -> Comparison:
    """Run a desired trajectory with plain PID and with Closed-LSTM on the same plant."""
    pid = stages.score(None, plant, desired, skip_s=skip_s)
    lstm = stages.score(estimator, plant, desired, skip_s=skip_s, allow_extrapolation=allow_extrapolation)
    return Comparison(
        desired.name, pid.run, lstm.run, skip_s, pid.errors, lstm.errors, pid.true_errors, lstm.true_errors
    )


def _from_sine_test(test: stages.SineTest) -> Comparison:
    pid, lstm = stages.PID, "Closed-LSTM"
    return Comparison(
        test.runs[pid].name,
        test.runs[pid],
        test.runs[lstm],
        test.skip_s,
        test.errors[pid],
        test.errors[lstm],
        test.true_errors[pid],
        test.true_errors[lstm],
    )


#: The :class:`DemoSettings` fields that are :class:`ClosedLSTM` arguments of the same name.
_NETWORK_SETTINGS = ("network", "hidden", "features", "input_filter_hz", "skip")


def _one_seed(
    settings: DemoSettings, config: PlantConfig, seed: int, *, progress: bool
) -> tuple[ClosedLSTM, dict[float, stages.SineTest], list[Comparison], dict[str, float], dict[str, float]]:
    """One run of the CLI default flow from ``seed``: excite, record, train, test."""
    rate = config.sampling.rate_hz
    timings = {}
    start = time.perf_counter()
    plant = TwinPlant(config)
    plant.reset(seed)
    velocity = settings.velocity_um_s * stroke_scale(config).speed_factor
    recordings = record_excitation(
        plant, settings.count, settings.duration_s, seed=seed, velocity_um_s=velocity, **excitation_options(config)
    )
    timings["excite_s"] = time.perf_counter() - start
    cov = coverage([r["reference"] for r in recordings], 1 / rate)
    start = time.perf_counter()
    network = {name: getattr(settings, name) for name in _NETWORK_SETTINGS}
    estimator = ClosedLSTM(
        **network, train=TrainConfig(epochs=settings.epochs, seed=seed), stroke_um=plant.limits.stroke_um
    )
    fit_method(estimator, recordings=recordings, progress=progress)
    timings["train_s"] = time.perf_counter() - start
    start = time.perf_counter()
    desired = family_desired(rate, seed, config)
    bar = tqdm(total=len(OMEGAS) + len(desired), desc="tracking tests", unit="test", disable=not progress)
    tests = {}
    for w in OMEGAS:  # one at a time, for the bar; the plant's noise stream goes on as in one call
        tests.update(
            stages.sine_tests(
                plant,
                {"Closed-LSTM": estimator},
                periods=settings.periods,
                omegas=(w,),
                allow_extrapolation=settings.allow_extrapolation,
                config=config,
            )
        )
        bar.update()
    fams = []
    for d in desired:
        fams.append(compare(plant, estimator, d, 0.1, allow_extrapolation=settings.allow_extrapolation))
        bar.update()
    bar.close()
    timings["tests_s"] = time.perf_counter() - start
    return estimator, tests, fams, timings, {k: float(v) for k, v in cov.as_dict().items()}


def run_demo(
    settings: DemoSettings = FULL, plant_config: PlantConfig | None = None, *, progress: bool = True
) -> DemoResult:
    """Excite and record the twin, train Closed-LSTM, compare it with PID.

    With ``settings.n_seeds`` > 1 the whole flow runs once per seed of
    :meth:`DemoSettings.learned_seeds` (each seed that run's excitation, noise
    and training seed); the result keeps the first seed's run and every
    seed's Closed-LSTM figures in ``spread``. PID's figures are the first seed's.
    """
    config = plant_config or PlantConfig()
    seeds = settings.learned_seeds()
    rows: list[SeedRow] = []
    runs = {}
    for k in seeds:
        runs[k] = _one_seed(settings, config, k, progress=progress)
        _, tests, fams, _, _ = runs[k]
        rows += sine_rows(k, tests, ["Closed-LSTM"])
        for c in fams:
            rows += error_rows(k, c.name, "Closed-LSTM", c.lstm_errors, c.lstm_true)
    estimator, tests, fams, timings, cov = runs[seeds[0]]
    if len(seeds) > 1:
        timings = {
            **timings,
            "train_s_all_seeds": sum(runs[k][3]["train_s"] for k in seeds),
            "all_seeds_s": sum(sum(runs[k][3].values()) for k in seeds),
        }
    sines = {w: _from_sine_test(test) for w, test in tests.items()}
    return DemoResult(settings, config, estimator, sines, fams, timings, cov, tests, SeedTable(seeds, tuple(rows)))


def table3_markdown(result: DemoResult) -> str:
    """The paper's Table 3 rows for PID and Closed-LSTM beside the measured ones."""
    return stages.table3_markdown(
        result.table3,
        (stages.PID, "Closed-LSTM"),
        unit="µm",
        spread=result.spread,
        paper_label=stroke_scale(result.plant_config).paper_label(),
    )


def families_markdown(result: DemoResult) -> str:
    lines = [
        "| desired trajectory | PI loop erms (µm) | Closed-LSTM erms (µm) | ratio | Closed-LSTM erms, true (µm) |",
        "|---|---|---|---|---|",
    ]
    for c in result.families:
        erms = result.spread.spread(c.name, "Closed-LSTM", "erms_um")
        true = result.spread.spread(c.name, "Closed-LSTM", "true_erms_um")
        ratio = c.pid_errors.erms_um / erms.mean
        lines.append(f"| {c.name} | {c.pid_errors.erms_um:.4f} | {erms.cell()} | {ratio:.1f}x | {true.cell()} |")
    return "\n".join(lines)


def _figures(result: DemoResult, out: Path) -> dict[str, str]:
    """Write the demo's four figures into ``out``; their captions by name."""
    noise = result.plant_config.sensor.noise_rms_um
    paper_label = "paper" if stroke_scale(result.plant_config).identity else "paper's rig"
    figures = {
        "tracking_errors": (
            tracking_errors_figure(result.table3),
            "Tracking error over time (cf. the paper's Fig. 15). Left: the PI loop and Closed-LSTM as measured, "
            "and Closed-LSTM's true position; the shaded first period is the settle window that scoring skips "
            "(the twin starts from rest with virgin hysteresis). Right: Closed-LSTM over the scored window, "
            f"measured (with the sensor's {noise:g} µm rms noise) and true.",
        ),
        "hysteresis_loops": (
            error_loops_figure(result.table3),
            "Hysteresis as the tracking error against the desired position, after the first period "
            "(cf. the paper's Fig. 14 with y = yd subtracted); each method on its own scale.",
        ),
        "erms_vs_frequency": (
            erms_figure(
                result.table3,
                PAPER_TABLE3,
                noise_rms_um=noise,
                methods=(stages.PID, "Closed-LSTM"),
                paper_label=paper_label,
            ),
            f"erms against frequency, measured, beside the {paper_label}'s (cf. the paper's Fig. 16); the "
            f"dash-dotted line is the twin's sensor noise ({noise:g} µm rms, from the plant configuration), "
            "which the measured erms cannot go below.",
        ),
        "training_curves": (
            training_figure({"Closed-LSTM": result.estimator.history_}),
            "Training and validation rms error of the network's output per epoch, µm (the square root of the "
            "loss on normalised targets times the target's standard deviation); the circle marks the epoch kept.",
        ),
    }
    for name, (fig, _) in figures.items():
        save_figure(fig, out / f"{name}.png")
    return {name: caption for name, (_, caption) in figures.items()}


def erms_ratios(result: DemoResult) -> dict[float, float]:
    """The PI loop's measured erms over Closed-LSTM's (the mean over seeds), per sine w (rad/s)."""
    return {
        w: c.pid_errors.erms_um / result.spread.spread(sine_key(w), "Closed-LSTM", "erms_um").mean
        for w, c in result.sines.items()
    }


def _times(x: float) -> str:
    return f"{x:.2g}" if x < 10 else f"{x:.0f}"


def summary_line(result: DemoResult) -> str:
    """One line: how much lower Closed-LSTM's erms is than the plain PI loop's, over the sines (measured)."""
    r = erms_ratios(result)
    ws = sorted(r)
    where = f"(sines {ws[0] / (2 * np.pi):.1f}-{ws[-1] / (2 * np.pi):.1f} Hz, measured output)"
    lo, hi = min(r.values()), max(r.values())
    if lo >= 1:
        span = _times(lo) if _times(lo) == _times(hi) else f"{_times(lo)}-{_times(hi)}"
        return f"Closed-LSTM: {span}x lower erms than the plain PI loop {where}."
    lower = [w for w in ws if r[w] >= 1]
    return (
        f"Closed-LSTM: lower erms than the plain PI loop at {len(lower)} of {len(ws)} sines"
        + (f" (up to {_times(hi)}x lower)" if lower else "")
        + f", higher at the others (up to {_times(1 / lo)}x higher) {where}."
    )


def table_text(result: DemoResult) -> str:
    """The sine tests as a plain-text table under 100 columns: measured erms, ratio, the paper's beside."""
    many = len(result.spread.seeds) > 1
    paper_label = "paper" if stroke_scale(result.plant_config).identity else "rig"
    head = (
        f"{'f (Hz)':>7} {'w (rad/s)':>9} | {'PI loop':>8} {'Closed-LSTM':>11} {'true pos.':>9} "
        f"{'ratio':>6} | {paper_label + ' PI':>8} {paper_label + ' C-LSTM':>11}"
    )
    lines = [
        "erms (µm) of the sines, after the first period"
        + (f", Closed-LSTM mean of {len(result.spread.seeds)} seeds" if many else ""),
        head,
        "-" * len(head),
    ]
    ratios = erms_ratios(result)
    for w, c in result.sines.items():
        erms = result.spread.spread(sine_key(w), "Closed-LSTM", "erms_um").mean
        true = result.spread.spread(sine_key(w), "Closed-LSTM", "true_erms_um").mean
        p = PAPER_TABLE3[w]
        lines.append(
            f"{w / (2 * np.pi):>7.2f} {w:>9g} | {c.pid_errors.erms_um:>8.4f} {erms:>11.4f} {true:>9.4f} "
            f"{ratios[w]:>5.1f}x | {p['PID'][1]:>8.4f} {p['Closed-LSTM'][1]:>11.4f}"
        )
    return "\n".join(lines)


def write_demo_report(result: DemoResult, out_dir: str | os.PathLike, *, command: str = "") -> Path:
    """Write report.md, report.html (the same, images embedded), the figures, model.ptk and config.json
    into ``out_dir``; returns the path of report.md."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    save_model(out / "model.ptk", result.estimator.model_)
    figures = _figures(result, out)
    s = result.settings
    h = result.estimator.history_
    env = result.estimator.model_.envelope
    seeds = result.spread.seeds
    many = len(seeds) > 1
    scale = stroke_scale(result.plant_config)
    sine = "30 + 30 sin(w t) µm" if scale.identity else f"{scale.sine_text()}, the paper's 30 + 30 scaled"

    def mean_erms(w: float) -> float:
        return result.spread.spread(sine_key(w), "Closed-LSTM", "erms_um").mean

    ratio = mean_erms(50) / mean_erms(5)
    paper_ratio = PAPER_TABLE3[50]["Closed-LSTM"][1] / PAPER_TABLE3[5]["Closed-LSTM"][1]
    config = {
        "package_version": __version__,
        "demo": dataclasses.asdict(s),
        "plant": result.plant_config.to_dict(),
        "model": {k: v for k, v in result.estimator.model_.meta.items() if k != "history"},
        "timings_s": result.timings_s,
        "seeds": list(seeds),
        "per_seed": result.spread.records(),
        "machine": {"platform": platform.platform(), **machine_info()},
    }
    atomic_write_text(out / "config.json", json.dumps(config, indent=1, default=str))
    variant = "**quick variant** (smaller data set and fewer epochs)" if s.quick else "full variant"
    spec = result.estimator.model_.spec
    parts = [
        "# piezotrack demo: Closed-LSTM on the digital twin",
        "",
        f"Produced by `{command or 'piezotrack demo'}` ({variant}), piezotrack {__version__}, "
        f"on {machine_info()['cpu']} with {os.cpu_count()} CPUs.",
        "",
        f"**{summary_line(result)}**",
        "",
        f"Excitation: {s.count} random NURBS references of {s.duration_s:g} s, speeds up to "
        f"{s.velocity_um_s:g} µm/s (99th percentile of the fastest), recorded on the twin in "
        f"{result.timings_s['excite_s']:.1f} s. Covered: position {result.coverage['position_min_um']:.1f}.."
        f"{result.coverage['position_max_um']:.1f} µm, max |v| {result.coverage['velocity_max_um_s']:.0f} µm/s.",
        f"Training: {s.network}, features {spec.features}, window ({spec.past}, {spec.future}) "
        f"model steps at {1 / result.estimator.model_.model_dt:g} Hz, target {spec.target}, "
        f"{spec.interpolation} interpolation; "
        f"{len(h['val_loss'])} epochs (best {h['best_epoch']}) in {result.timings_s['train_s']:.0f} s. "
        f"Envelope: |v| <= {env.velocity_um_s:.0f} µm/s, |a| <= {env.acceleration_um_s2:.3g} µm/s^2.",
        "",
        f"## Table 3: tracking of {sine}",
        "",
        scale.describe(),
        "",
        f"Measured output (with the twin's {result.plant_config.sensor.noise_rms_um:g} µm rms sensor noise), "
        "after the first period, over "
        f"{s.periods - 1} periods; the paper's numbers beside. The desired sine continues {TAIL_S * 1e3:g} ms "
        "past the evaluated interval (so the preview does not see it stop at full speed). The PID rows are "
        "the plain PI loop (the twin's own feedback, the paper's name for it).",
        "",
        table3_markdown(result),
        "",
        *(
            [
                f"Closed-LSTM: mean (min–max) over {len(seeds)} seeds ({', '.join(map(str, seeds))}), each its own "
                "excitation, noise and training seed (the CLI default flow run once per seed); PID, the figures, "
                f"`model.ptk` and the notes above are the first seed's ({seeds[0]}).",
                "",
            ]
            if many
            else []
        ),
        f"Closed-LSTM erms at 50 rad/s is {ratio:.2f}x its erms at 5 rad/s"
        + (" (of the means)" if many else "")
        + f" (the paper: {paper_ratio:.1f}x).",
        "",
        "## Other trajectory families (no retraining)",
        "",
        families_markdown(result),
        "",
        "## Figures",
        "",
    ]
    for name, caption in figures.items():
        parts += [f"![{name}]({name}.png)", "", caption, ""]
    parts += [
        "The resolved configuration (plant, features, training, timings) is in `config.json`; "
        "the trained model in `model.ptk`.",
        "",
    ]
    atomic_write_text(out / "report.md", "\n".join(parts))
    write_html(out / "report.md")
    return out / "report.md"
