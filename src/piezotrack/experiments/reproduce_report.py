"""The reproduction's report: figures, Markdown and HTML, ``config.json``.

:func:`write_report` turns a :class:`~piezotrack.experiments.reproduce_setup.Reproduction`
into ``report.md``, ``report.html``, the PNG figures, ``plant.toml`` and
``config.json``; :func:`summary_text` gives the tables for the terminal.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from piezotrack import __version__
from piezotrack.experiments import paper, stages
from piezotrack.experiments.feasibility_report import feasibility_figures, summary_markdown
from piezotrack.experiments.figures import (
    display_name,
    erms_figure,
    error_loops_figure,
    finish_figure,
    label,
    legend_right,
    method_color,
    new_figure,
    save_figure,
    tracking_errors_figure,
    training_figure,
)
from piezotrack.experiments.model_cache import _jsonable
from piezotrack.experiments.networks_compare import NETWORK_LABELS, modelling_figure, networks_markdown
from piezotrack.experiments.plant_scale import StrokeScale, tuned_pismc_gains
from piezotrack.experiments.report_html import write_html
from piezotrack.experiments.reproduce_bandwidth import FIGURE as BANDWIDTH_FIGURE
from piezotrack.experiments.reproduce_bandwidth import bandwidth_markdown
from piezotrack.experiments.reproduce_ordering import ordering_text
from piezotrack.experiments.reproduce_setup import (
    FEATURE_LABELS,
    FIG13_TEST,
    METHODS_TABLE3,
    PAPER_TABLE3,
    PAPER_TABLE4,
    TABLE4_SECOND,
    TABLE4_TEST,
    IlcTest,
    ReproduceSettings,
    Reproduction,
    SineTest,
    TrainingSize,
)
from piezotrack.experiments.seed_stats import METRICS, MODELLING_METRICS
from piezotrack.experiments.stages import TAIL_S
from piezotrack.experiments.tracking_bandwidth import figure as bandwidth_figure
from piezotrack.experiments.tracking_bandwidth import table_markdown as bandwidth_table
from piezotrack.io.atomic import atomic_write_text
from piezotrack.learn.features import FeatureSpec
from piezotrack.twin.config import show

# --------------------------------------------------------------------------- figures


def _method_color(name: str) -> str:
    """One colour per method across every figure (the demo's too)."""
    return method_color(name)


def _fig_loops(sines: Mapping[float, SineTest]) -> Figure:
    return error_loops_figure(sines, columns=((stages.PID,), ("PI-PISMC", "Open-LSTM"), ("Closed-LSTM",)))


def _fig_errors(sines: Mapping[float, SineTest]) -> Figure:
    return tracking_errors_figure(sines, methods=[m for m in METHODS_TABLE3 if m in next(iter(sines.values())).runs])


def _fig_frequency(sines: Mapping[float, SineTest], comparable: bool = True, noise_rms_um: float = 0.05) -> Figure:
    return erms_figure(
        sines,
        PAPER_TABLE3,
        noise_rms_um=noise_rms_um,
        methods=METHODS_TABLE3,
        paper_label="paper" if comparable else "paper's rig",
    )


def _fig_ilc(test: IlcTest) -> Figure:
    fig, (top, bottom) = new_figure(2, 1, sharex=True, height_in=5.6)
    d = test.desired
    end = next(iter(test.runs.values())).n - int(round(TAIL_S / d.dt))
    top.plot(d.time[:end], d["desired"][:end], color="k", lw=0.9, label="desired (random NURBS)")
    label(top, "", "position (µm)", title="(a) desired trajectory", legend=False)
    for name, run in reversed(list(test.runs.items())):  # PID first, behind
        bottom.plot(
            run.time[:end],
            (run["actual"] - run["desired"])[:end],
            lw=0.6,
            label=display_name(name),
            color=_method_color(name),
        )
    bottom.axvline(test.skip_s, color="k", lw=0.6, ls=":", label="scoring starts (before: not scored)")
    label(bottom, "time (s)", "y - yd (µm)", title="(b) tracking error", legend=False)
    return finish_figure(
        fig, [top, bottom], "ILC, Closed-LSTM and the PI loop on random NURBS (cf. paper Fig. 17)", ncol=3
    )


def _fig_trials(test: IlcTest) -> Figure:
    fig, ax = new_figure()
    for name, history in test.history.items():
        ax.plot(np.arange(1, len(history) + 1), history, "o-", color=_method_color(name), label=display_name(name))
    closed = test.errors["Closed-LSTM"].erms_um
    ax.axhline(
        closed,
        color=_method_color("Closed-LSTM"),
        ls="--",
        label=f"Closed-LSTM, one run, not retrained ({closed:.3f} µm)",
    )
    ax.set_yscale("log")
    label(ax, "trial", "erms (µm, whole trajectory)", title="ILC erms per trial", legend=False)
    legend_right(ax)
    return fig


def _fig_training(result: Reproduction) -> Figure:
    histories = {
        name: est.history_ or {} for name, est in (("Closed-LSTM", result.closed), ("Open-LSTM", result.open_lstm))
    }
    return training_figure({name: h for name, h in histories.items() if h.get("val_loss")})


# --------------------------------------------------------------------------- report


def _demote(markdown: str) -> str:
    """Every heading one level down (a sub-report inside this one)."""
    return "\n".join("#" + line if line.startswith("#") else line for line in markdown.splitlines())


def _f(x: float, digits: int = 4) -> str:
    return "—" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{digits}f}"


def _fig13_spread(result: Reproduction) -> list[str]:
    """Fig. 13's networks over the seeds (nothing for one seed)."""
    seeds = result.spread.seeds
    if len(seeds) < 2:
        return []
    rows = [
        f"Over the {len(seeds)} seeds ({', '.join(map(str, seeds))}), mean (min–max):",
        "",
        "| network | epsmax (µm) | epsrms (µm) | epsaver (%) |",
        "|---|---|---|---|",
    ]
    for name in result.fig13.errors:
        cells = [
            result.spread.spread(FIG13_TEST, name, m).cell(d) for m, d in zip(MODELLING_METRICS, (4, 4, 3), strict=True)
        ]
        rows.append(f"| {NETWORK_LABELS.get(name, name)} | " + " | ".join(cells) + " |")
    return [*rows, ""]


def _table3(result: Reproduction) -> str:
    return stages.table3_markdown(
        result.sines, METHODS_TABLE3, spread=result.spread, paper_label=result.scale.paper_label()
    )


def _learned_cells(result: Reproduction, test: str, method: str, digits: tuple[int, ...]) -> list[str]:
    """``method``'s emax, erms and the two eaver on ``test``, each ``mean (min–max)`` over the seeds."""
    return [result.spread.spread(test, method, k).cell(d) for k, d in zip(METRICS[:4], digits, strict=True)]


def _table4(result: Reproduction) -> str:
    test = result.ilc
    p_ = result.scale.paper_label()
    rows = [
        "| method | runs of the plant on this trajectory | emax (µm) | erms (µm) | eaver (%), ratio of means | "
        f"eaver (%), Eq. 20 literal | {p_} emax | {p_} erms | {p_} eaver |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, e in test.errors.items():
        key = "RBF-ILC" if name.startswith("RBF-ILC") else name
        p = PAPER_TABLE4.get(key)
        paper = f"{p[0]:.4f} | {p[1]:.4f} | {p[2]:.4f}" if p else "— | — | —"
        if result.spread.has(TABLE4_TEST, name):
            cells = _learned_cells(result, TABLE4_TEST, name, (4, 4, 3, 3))
        else:
            cells = [_f(e.emax_um), _f(e.erms_um), _f(e.eaver_ratio_of_means_percent, 3), _f(e.eaver_percent, 3)]
        rows.append(f"| {name} | {test.trials[name]} | " + " | ".join(cells) + f" | {paper} |")
    return "\n".join(rows)


def _trials_table(test: IlcTest) -> str:
    names = list(test.history)
    n = max(len(h) for h in test.history.values())
    rows = ["| trial | " + " | ".join(f"{m} erms (µm)" for m in names) + " |", "|---|" + "---|" * len(names)]
    for j in range(n):
        cells = [_f(float(test.history[m][j])) if j < len(test.history[m]) else "—" for m in names]
        rows.append(f"| {j + 1} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def _table4_text(result: Reproduction) -> list[str]:
    test = result.ilc
    s = result.settings
    ilc_name = f"ILC ({s.ilc_trials} trials)"
    rbf_name = f"RBF-ILC ({s.rbf_trials} trials)"
    e = test.errors
    closed = result.spread.spread(TABLE4_TEST, "Closed-LSTM", "erms_um").mean
    ilc, pid, rbf = (e[ilc_name].erms_um, e["PID"].erms_um, e[rbf_name].erms_um)
    kind = "at or below" if ilc <= closed else "above"
    many = len(result.spread.seeds) > 1
    mean = f" mean over the {len(result.spread.seeds)} seeds" if many else ""
    second = result.spread.spread(TABLE4_SECOND, "Closed-LSTM", "erms_um").cell()
    lines = [
        f"The well-tuned ILC after {s.ilc_trials} trials is {kind} Closed-LSTM ({ilc:.4f} vs "
        f"{closed:.4f} µm erms{mean}); Closed-LSTM is {pid / closed:.1f}x below PID ({pid:.4f} µm) and the "
        f"paper's RBF-ILC after {s.rbf_trials} trials reaches {rbf:.4f} µm.",
        "",
        f"Trials and trajectories: the RBF-ILC ran {s.rbf_trials} trials and the ILC {s.ilc_trials} trials "
        f"on `{test.desired.name}` itself (each one's last-trial reference is replayed for the table); "
        "Closed-LSTM ran once, with the model trained on the excitation recordings, **not retrained** "
        f"for this trajectory; PID ran once. What an ILC learns belongs to its trajectory: asked to track "
        f"a second random NURBS trajectory (`{test.second_name}`), the fitted ILC refuses"
        + (f' ("{test.ilc_refusal.split(":")[0]}")' if test.ilc_refusal else "")
        + f" and would need {s.ilc_trials} new trials, its first being plain PID. Closed-LSTM on that "
        f"trajectory, without retraining: erms {second} µm{' (mean (min–max) over the seeds)' if many else ''} "
        f"(PID {test.second_errors['PID'].erms_um:.4f} µm).",
    ]
    return lines


def _cache_table(result: Reproduction) -> str:
    rows = [
        "| model | cache key | status | training time in this run (s) | epochs run (best) | best validation loss |",
        "|---|---|---|---|---|---|",
    ]
    for c in result.cache:
        status = {
            "trained": "trained in this run",
            "reused": f"**reused** from `cache/{c.shared_with}` (trained in {c.train_s:.0f} s earlier)",
            "shared": f"the same model as `{c.shared_with}` (same key, trained once)",
        }[c.status]
        seconds = c.train_s if c.status == "trained" else 0.0
        rows.append(
            f"| `{c.label}` | `{c.key}` | {status} | {seconds:.0f} | {c.epochs} ({c.best_epoch}) | "
            f"{c.best_val_loss:.3g} |"
        )
    return "\n".join(rows)


def _settings_table(s: ReproduceSettings) -> str:
    rows = ["| setting | value |", "|---|---|"]
    for f in dataclasses.fields(s):
        value = getattr(s, f.name)
        if f.name == "n_seeds" and value == 1:
            continue  # one seed: the layout of a run before --seeds
        if isinstance(value, TrainingSize):
            value = f"{value.count} recordings x {value.duration_s:g} s, up to {value.epochs} epochs"
        elif isinstance(value, FeatureSpec):
            value = (
                f"{value.features}, window ({value.past}, {value.future}) model steps, decimation {value.decimation}"
            )
        rows.append(f"| `{f.name}` | {value} |")
    return "\n".join(rows)


FIGURES = {
    "fig11_feature_sets.png": "Modelling error of the feature sets on a fresh random NURBS test (cf. paper Fig. 11).",
    "fig13_networks.png": "NARX, GRU and LSTM: (a) the NURBS test trajectory, (b) modelling error (cf. paper Fig. 13).",
    "fig14_hysteresis_loops.png": "Hysteresis loops after the first period, as the tracking error y - yd against "
    "the desired position yd (cf. paper Fig. 14); the PI loop (PID), the two other baselines and Closed-LSTM "
    "(measured and true position) each on their own scale.",
    "fig15_tracking_errors.png": "Tracking error over time, every method (cf. paper Fig. 15): the shaded first "
    "period is the settle window that scoring skips; right, Closed-LSTM over the scored window, measured and true.",
    "fig16_erms_vs_frequency.png": "erms against frequency in Hz (rad/s on top), twin (solid) beside the paper's "
    "(x, dotted), with the sensor's noise floor (dash-dotted) (cf. paper Fig. 16).",
    "fig17_ilc_comparison.png": "ILC, Closed-LSTM and the PI loop (PID) on the Table 4 trajectory (cf. paper Fig. 17).",
    "ilc_trials.png": "ILC erms per trial against Closed-LSTM's single run.",
    "training_curves.png": "Training and validation rms error per epoch of the Closed-LSTM and Open-LSTM, µm "
    "(the square root of the loss on normalised targets times the target's standard deviation).",
}


def _figures(result: Reproduction, out: Path) -> None:
    for name, fig in feasibility_figures(result.feasibility).items():
        save_figure(fig, out / name)
    save_figure(
        modelling_figure(
            result.table2, labels=FEATURE_LABELS, title="Modelling error of the feature sets (cf. paper Fig. 11)"
        ),
        out / "fig11_feature_sets.png",
    )
    save_figure(modelling_figure(result.fig13), out / "fig13_networks.png")
    save_figure(_fig_loops(result.sines), out / "fig14_hysteresis_loops.png")
    save_figure(_fig_errors(result.sines), out / "fig15_tracking_errors.png")
    save_figure(
        _fig_frequency(result.sines, result.scale.comparable, result.plant_config.sensor.noise_rms_um),
        out / "fig16_erms_vs_frequency.png",
    )
    save_figure(_fig_ilc(result.ilc), out / "fig17_ilc_comparison.png")
    save_figure(_fig_trials(result.ilc), out / "ilc_trials.png")
    save_figure(_fig_training(result), out / "training_curves.png")
    if result.bandwidth.first is not None:
        save_figure(bandwidth_figure(result.bandwidth.first), out / BANDWIDTH_FIGURE)


def _img(name: str) -> list[str]:
    return [f"![{name[:-4]}]({name})", "", FIGURES[name], ""]


def _plant_source(scale: StrokeScale) -> str:
    """The plant in words for the feasibility section: the preset's name, or a custom plant."""
    if scale.preset == "reference":
        return "the reference twin"
    return f"the preset `{scale.preset}`" if scale.preset else "a custom plant"


def _seed_list(result: Reproduction) -> str:
    return ", ".join(map(str, result.spread.seeds))


def _over_seeds(result: Reproduction, text: str) -> str:
    """``text`` when the learned methods were trained from several seeds, else nothing."""
    return text if len(result.spread.seeds) > 1 else ""


def _variant(s: ReproduceSettings) -> str:
    if s.quick:
        return (
            f"the **quick variant** (`{s.variant}`: smaller data sets and fewer epochs than the full "
            "reproduction, so its learned models are weaker; run without `--quick` for the full one)"
        )
    return f"the `{s.variant}` variant"


def _pismc_gains(result: Reproduction) -> str:
    """The PI-PISMC gains in words when the plant has its own tuned ones, else nothing."""
    if not tuned_pismc_gains(result.plant_config):
        return ""
    p = result.pismc
    return (
        f" with the plant's own tuned gains (controller.smc_lambda_per_s = {p.smc_lambda_per_s:g} 1/s, "
        f"smc_gain_V = {p.smc_gain_V:g} V, smc_boundary_um = {p.smc_boundary_um:g} µm)"
    )


def _intro_markdown(result: Reproduction, command: str, total_s: float | None) -> list[str]:
    """The title, the run in one paragraph, the plant's scaling and the seeds', quick variant's and run's notes."""
    s = result.settings
    m = result.machine
    seeds = result.spread.seeds
    rate_khz = result.plant_config.sampling.rate_hz / 1e3
    parts = [
        "# The seed paper's Section 4, reproduced on the piezotrack twin",
        "",
        f"Produced by `{command or 'piezotrack reproduce'}`: {_variant(s)}. piezotrack {__version__}, "
        f"started {result.started}, on {m['processor']} ({m['cpus']} CPUs, load average at the start "
        f"{m['load_average_1_5_15min']}), {m['platform']}, Python {m['python']}, torch {m['torch']}."
        + (f" Wall time: {total_s:.0f} s." if total_s is not None else ""),
        "",
        f"Every experiment runs on the digital twin (PI loop at {rate_khz:g} kHz, sensor noise "
        f"{result.plant_config.sensor.noise_rms_um:g} µm rms), not on "
        "the paper's rig; the paper's numbers stand beside the measured ones for comparison, not as "
        "targets. Errors are of the measured (noisy) output unless a column says *true position*.",
        "",
        result.scale.describe(),
        "",
    ]
    if len(seeds) > 1:
        parts += [
            f"> **{len(seeds)} seeds.** Every learned method (Fig. 13's networks, Open-LSTM, Closed-LSTM) was "
            f"trained {len(seeds)} times, from seeds {_seed_list(result)} (each seed the training seed and the seed "
            "of its own recordings); the tables show its figures as **mean (min–max) over the seeds**. The "
            "deterministic baselines (PID, PI-PISMC, ILC) ran once. Table 2 and the figures show the first "
            f"seed's ({seeds[0]}) models and runs.",
            "",
        ]
    if s.quick:
        parts += [
            "> **Quick variant.** The models here were trained on less data for fewer epochs "
            "than the full reproduction; expect larger learned-model errors.",
            "",
        ]
    if result.notes:
        parts += ["**Notes from the run:**", ""] + [f"- {n}" for n in result.notes] + [""]
    return parts


def _run_markdown(result: Reproduction) -> list[str]:
    """The section on the run: its settings, seeds, cached models and time per stage."""
    s = result.settings
    reused = [c.label for c in result.cache if c.status == "reused"]
    trained = [c.label for c in result.cache if c.status == "trained"]
    return [
        "## Run: configuration, seeds, models",
        "",
        _settings_table(s),
        "",
        "Seeds: "
        + "; ".join(f"{k} {v}" for k, v in s.seeds().items())
        + "."
        + _over_seeds(
            result,
            f" The learned methods are trained from seeds {_seed_list(result)} (data seeds the same, the open-loop "
            "recordings' seed + 500).",
        ),
        "",
        f"Trained networks are cached in `cache/`, named by a hash of their settings, their data's sizes "
        f"and seed, the twin configuration and the package version. This run trained "
        f"{len(trained)} and reused {len(reused)} from the cache"
        + (f" ({', '.join(f'`{r}`' for r in reused)})" if reused else "")
        + ".",
        "",
        _cache_table(result),
        "",
        "Time per stage: " + "; ".join(f"{k} {v:.0f} s" for k, v in result.timings_s.items()) + ".",
        "",
        "The twin's configuration is in `plant.toml`; everything above, with the machine, in `config.json`.",
        "",
    ]


#: The feasibility section's figures: (alt text, file, caption).
_FEASIBILITY_FIGURES: tuple[tuple[str, str, str], ...] = (
    ("fig5", "fig5_closed_loop_hysteresis.png", "Closed-loop hysteresis under PI (cf. paper Fig. 5)."),
    ("fig9", "fig9_disturbance_rejection.png", "Disturbance rejection (cf. paper Fig. 9)."),
    ("fig10", "fig10_repeatability.png", "Repeatability (cf. paper Fig. 10)."),
    ("open loop", "open_loop_hysteresis.png", "Open-loop hysteresis (controller off)."),
    ("step", "step_response.png", "Closed-loop step response."),
)


def _feasibility_markdown(result: Reproduction, command: str) -> list[str]:
    """The feasibility checks' section, one heading level down, with its figures."""
    summary = summary_markdown(
        result.feasibility, command=command or "piezotrack reproduce", plant_source=_plant_source(result.scale)
    )
    parts = [_demote(summary), ""]
    for alt, name, caption in _FEASIBILITY_FIGURES:
        parts += [f"![{alt}]({name})", "", caption, ""]
    return parts


def _modelling_markdown(result: Reproduction) -> list[str]:
    """Table 2 (the feature sets) and Fig. 13 (NARX, GRU, LSTM)."""
    s = result.settings
    return [
        "## Table 2: modelling error of the feature sets (Sec. 4.3)",
        "",
        f"Three LSTMs (positions; + velocities; + velocities and accelerations) trained on the same "
        f"{s.comparison.count} closed-loop recordings of {s.comparison.duration_s:g} s for up to "
        f"{s.comparison.epochs} epochs; each sees the measured output of {s.modelling_tests} fresh random NURBS "
        f"references and estimates the reference played; the first {result.table2.skip_s:g} s of each "
        "test is left out.",
        "",
        networks_markdown(result.table2, paper=paper.TABLE2, labels=FEATURE_LABELS, what="feature set"),
        "",
        *_img("fig11_feature_sets.png"),
        "## Fig. 13: NARX, GRU and LSTM (Sec. 4.4)",
        "",
        "The paper's Fig. 12 networks (NARX 30-30-30-20 tanh; GRU and LSTM 2 x "
        f"{s.hidden} with dropout 0.2) on the same recordings, features (positions and velocities), "
        "targets and epochs as Table 2, on the same test references.",
        "",
        networks_markdown(result.fig13),
        "",
        *_fig13_spread(result),
        *_img("fig13_networks.png"),
    ]


def _table3_markdown(result: Reproduction) -> list[str]:
    """Table 3: the four methods on the sines, the ordering verdict and Figs. 14–16."""
    s = result.settings
    scale = result.scale
    closed = result.closed.model_
    sine = "30 + 30 sin(w t) µm" if scale.identity else f"{scale.sine_text()}, the paper's 30 + 30 sin(w t) µm scaled"
    return [
        f"## Table 3: tracking of {sine} (Sec. 4.6.1)",
        "",
        "Two average relative errors: *ratio of means*, sum|e| / sum|yd|, is the one that agrees with the "
        "paper's eaver column (its PID and baseline rows follow from its erms that way); *Eq. 20 literal*, "
        "mean(|e| / |yd|), is the equation as printed, which the samples near 0 µm dominate.",
        "",
        f"PID: the twin's PI loop alone. PI-PISMC: inverse Prandtl-Ishlinskii feed-forward identified in "
        f"open loop ({s.pismc_cycles} cycles of a 0–150 V sine), PI sliding-mode feedback{_pismc_gains(result)}. "
        f"Open-LSTM: an LSTM inverse of the open-loop twin trained on {s.open_loop.count} open-loop recordings of "
        f"random NURBS voltages ({s.open_loop.duration_s:g} s each, up to {s.open_slew_V_s:g} V/s, up to "
        f"{s.open_loop.epochs} epochs), its voltage added as feed-forward to the unchanged PI loop. "
        f"Closed-LSTM: the inverse of the closed loop trained on {s.closed.count} closed-loop recordings of "
        f"{s.closed.duration_s:g} s (up to {s.closed.epochs} epochs; envelope |v| <= "
        f"{closed.envelope.velocity_um_s:.0f} µm/s), rewriting the reference. Errors over periods 2..{s.periods} "
        f"(the first is skipped), the desired sine running {TAIL_S * 1e3:g} ms past them."
        + _over_seeds(
            result,
            f" Open-LSTM and Closed-LSTM: mean (min–max) over {len(result.spread.seeds)} seeds "
            f"({_seed_list(result)}), all tested with the same twin noise; the figures below show the first "
            "seed's runs.",
        ),
        "",
        _table3(result),
        "",
        *ordering_text(result),
        "",
        *_img("fig14_hysteresis_loops.png"),
        *_img("fig15_tracking_errors.png"),
        *_img("fig16_erms_vs_frequency.png"),
    ]


def _table4_markdown(result: Reproduction) -> list[str]:
    """Table 4: the ILCs, Closed-LSTM and PID on a NURBS trajectory, the ILC trials and Fig. 17."""
    s = result.settings
    lo, hi = result.scale.working_range_um
    return [
        "## Table 4: ILC, Closed-LSTM and PID on a random NURBS trajectory (Sec. 4.6.2)",
        "",
        f"Desired trajectory: one random NURBS trajectory of {s.nurbs_duration_s:g} s in {lo:g}–{hi:g} µm "
        f"whose 99th percentile of |v| is {s.nurbs_velocity_um_s * result.scale.factor:g} µm/s (a speed at which "
        f"PID's erms is near the paper's Table 4 PID figure; {s.nurbs_duration_s:g} s also keeps the paper's "
        "RBF-ILC learning rate 1.1e-4 inside its stability bound). RBF-ILC: the paper's Eq. 21 (13 x 13 Gaussian "
        "centres over position and velocity). ILC: a standard ILC with phase lead and a zero-phase low-pass, the "
        f"strong reference. Errors after the first {result.ilc.skip_s:g} s, before the {TAIL_S * 1e3:g} ms tail. "
        "The paper's ILC row is its RBF-ILC."
        + _over_seeds(
            result, f" Closed-LSTM: mean (min–max) over {len(result.spread.seeds)} seeds ({_seed_list(result)})."
        ),
        "",
        _table4(result),
        "",
        *_table4_text(result),
        "",
        "ILC erms per trial (measured output over the whole trajectory):",
        "",
        _trials_table(result.ilc),
        "",
        *_img("fig17_ilc_comparison.png"),
        *_img("ilc_trials.png"),
    ]


def report_markdown(result: Reproduction, *, command: str = "", total_s: float | None = None) -> str:
    """The whole report as Markdown (figures referred to by file name)."""
    parts = [
        *_intro_markdown(result, command, total_s),
        *_run_markdown(result),
        *_feasibility_markdown(result, command),
        *_modelling_markdown(result),
        *_table3_markdown(result),
        *_table4_markdown(result),
        *bandwidth_markdown(result.bandwidth, result.settings),
        "## Training",
        "",
        *_img("training_curves.png"),
    ]
    return "\n".join(parts)


def write_report(
    result: Reproduction, out_dir: str | os.PathLike, *, command: str = "", total_s: float | None = None
) -> Path:
    """Write report.md, report.html, the figures, plant.toml and config.json; returns report.md's path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    _figures(result, out)
    atomic_write_text(out / "plant.toml", show(result.plant_config))
    config = {
        "package_version": __version__,
        "command": command,
        "started": result.started,
        "settings": _jsonable(result.settings),
        "seeds": result.settings.seeds(),
        "learned_seeds": list(result.spread.seeds),
        "stroke": _jsonable(result.scale),
        "per_seed": result.spread.records(),
        "plant": _jsonable(result.plant_config.to_dict()),
        "machine": result.machine,
        "timings_s": result.timings_s,
        "total_s": total_s,
        "models": [dataclasses.asdict(c) for c in result.cache],
        "table3": {
            str(w): {m: e.as_dict(ratio_of_means=True) for m, e in t.errors.items()} for w, t in result.sines.items()
        },
        "table4": {m: e.as_dict(ratio_of_means=True) for m, e in result.ilc.errors.items()},
        "ilc_erms_per_trial": {m: [float(x) for x in h] for m, h in result.ilc.history.items()},
        "table2": {k: e.as_dict(ratio_of_means=True) for k, e in result.table2.errors.items()},
        "fig13": {k: e.as_dict(ratio_of_means=True) for k, e in result.fig13.errors.items()},
        "tracking_bandwidth": result.bandwidth.as_dict(),
        "notes": result.notes,
    }
    atomic_write_text(out / "config.json", json.dumps(config, indent=1, default=str))
    atomic_write_text(out / "report.md", report_markdown(result, command=command, total_s=total_s))
    write_html(out / "report.md")
    return out / "report.md"


def table3_text(result: Reproduction) -> str:
    """Table 3 and the ordering verdict, for the terminal."""
    return "\n".join([_table3(result), "", *ordering_text(result)])


def summary_text(result: Reproduction) -> str:
    """Tables 2, Fig. 13, 3 and 4 (and tracking against frequency, when run) as Markdown, for the terminal."""
    first = result.bandwidth.first
    return "\n\n".join(
        [
            networks_markdown(result.table2, paper=paper.TABLE2, labels=FEATURE_LABELS, what="feature set"),
            networks_markdown(result.fig13),
            table3_text(result),
            _table4(result),
            _trials_table(result.ilc),
            *([] if first is None else [bandwidth_table(first)]),
        ]
    )
