"""The paper's Table 2 and Fig. 11: modelling error of the three feature sets.

Three inverse models (positions; positions and velocities; positions,
velocities and accelerations) are trained on the same twin recordings.
Fresh random NURBS references are then played through the closed loop, the
measured output is fed to each model, and the estimated reference is
compared with the one actually played (εmax, εrms, εaver; Eqs. 15–17).
"""

from __future__ import annotations

import dataclasses
import os
import platform
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from piezotrack import __version__, paper
from piezotrack.excitation import excitation_references, record
from piezotrack.experiments.figures import label, new_figure, save_figure
from piezotrack.io.atomic import atomic_write_text
from piezotrack.learn.closed_lstm import ClosedLSTM
from piezotrack.learn.features import FEATURE_SETS, FeatureSpec, decimate
from piezotrack.learn.training import TrainConfig, model_rate_input
from piezotrack.metrics import ModellingErrors, modelling_errors
from piezotrack.trajectory import Trajectory
from piezotrack.twin import PlantConfig, TwinPlant

#: The paper's Table 2: (εmax µm, εrms µm, εaver %) per feature set.
PAPER_TABLE2 = paper.TABLE2


@dataclasses.dataclass(frozen=True)
class FeatureComparison:
    errors: dict[str, ModellingErrors]
    traces: dict[str, np.ndarray]
    reference: np.ndarray
    dt: float
    settings: dict


def estimated_reference(estimator: ClosedLSTM, actual: np.ndarray) -> np.ndarray:
    """The model's estimate (model rate) of the reference that produced a measured trajectory."""
    model = estimator.model_
    y_m = model_rate_input(actual, model.loop_dt, model.spec, model.meta.get("input_filter_hz"))
    return y_m + model.correction_at_model_rate(y_m)


def modelling_on(estimator: ClosedLSTM, tests: Sequence[Trajectory], *, skip_s: float = 0.1
                 ) -> tuple[ModellingErrors, np.ndarray]:
    """Modelling errors of a fitted estimator on closed-loop test recordings.

    The start of each test (``skip_s``, the state warming up) is left out.
    Returns the errors over all tests and the first test's estimated
    reference (model rate, µm).
    """
    d = estimator.model_.spec.decimation
    skip = int(round(skip_s / (tests[0].dt * d)))
    hats = [estimated_reference(estimator, rec["actual"]) for rec in tests]
    refs = [decimate(rec["reference"], d) for rec in tests]
    errors = modelling_errors(np.concatenate([h[skip:] for h in hats]), np.concatenate([r[skip:] for r in refs]))
    return errors, hats[0]


def compare_features(
    *,
    count: int = 24,
    duration_s: float = 3.0,
    epochs: int = 20,
    tests: int = 4,
    seed: int = 0,
    plant_config: PlantConfig | None = None,
    progress: bool = True,
) -> FeatureComparison:
    """Train one model per feature set on the same data; modelling errors on fresh NURBS."""
    plant = TwinPlant(plant_config)
    plant.reset(seed)
    rate = 1 / plant.dt
    train = record(plant, excitation_references(count, duration_s, rate, seed=seed))
    test = record(plant, excitation_references(tests, duration_s, rate, seed=seed + 1000), names="test")
    errors, traces = {}, {}
    for features in tqdm(FEATURE_SETS, desc="feature sets", disable=not progress):
        est = ClosedLSTM(
            features=FeatureSpec(features),
            train=TrainConfig(epochs=epochs, seed=seed),
            stroke_um=plant.limits.stroke_um,
        ).fit(train, progress=progress)
        errors[features], traces[features] = modelling_on(est, test, skip_s=0.1)
    settings = {"count": count, "duration_s": duration_s, "epochs": epochs, "tests": tests, "seed": seed}
    d = est.model_.spec.decimation
    return FeatureComparison(errors, traces, decimate(test[0]["reference"], d), plant.dt * d, settings)


def write_features_report(result: FeatureComparison, out_dir: str | os.PathLike, *, command: str = "") -> Path:
    """Write features.md and modelling_error.png (the paper's Fig. 11)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    fig, ax = new_figure()
    t = np.arange(result.reference.shape[0]) * result.dt
    for name, trace in result.traces.items():
        ax.plot(t, trace - result.reference, label=name, lw=0.8)
    label(ax, "time (s)", "estimated - actual reference (um)")
    save_figure(fig, out / "modelling_error.png")
    rows = [
        "| feature set | epsmax (um) | epsrms (um) | epsaver (%) | paper epsmax | paper epsrms | paper epsaver |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, e in result.errors.items():
        p = PAPER_TABLE2[name]
        rows.append(
            f"| {name} | {e.epsmax_um:.4f} | {e.epsrms_um:.4f} | {e.epsaver_percent:.3f} | {p[0]} | {p[1]} | {p[2]} |"
        )
    text = "\n".join(
        [
            "# Modelling error of the three feature sets (the paper's Table 2, Fig. 11)",
            "",
            f"Produced by `{command or 'piezotrack features-compare'}`, piezotrack {__version__}, "
            f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs. Settings: {result.settings}.",
            "Each model sees the measured output of fresh random NURBS references and estimates the reference "
            "that was played; the first 0.1 s of each test is skipped.",
            "",
            *rows,
            "",
            "![modelling error](modelling_error.png)",
            "",
        ]
    )
    atomic_write_text(out / "features.md", text)
    return out / "features.md"


def table2_markdown(result: FeatureComparison) -> str:
    return "\n".join(
        f"{k:12s} epsmax {e.epsmax_um:.4f} um  epsrms {e.epsrms_um:.4f} um  epsaver {e.epsaver_percent:.3f} %"
        for k, e in result.errors.items()
    )
