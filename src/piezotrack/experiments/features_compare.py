"""The paper's Table 2 and Fig. 11: modelling error of the three feature sets.

Three inverse models (positions; positions and velocities; positions,
velocities and accelerations) are trained on the same twin recordings.
Fresh random NURBS references are then played through the closed loop, the
measured output is fed to each model, and the estimated reference is
compared with the one actually played (εmax, εrms, εaver; Eqs. 15–17).
"""

from __future__ import annotations

import os
import platform
from pathlib import Path

import numpy as np

from piezotrack import __version__
from piezotrack.experiments import paper
from piezotrack.experiments.figures import label, new_figure, save_figure
from piezotrack.experiments.networks_compare import feature_set_estimators, networks_markdown, twin_modelling_stage
from piezotrack.io.atomic import atomic_write_text
from piezotrack.learn.feature_evaluation import ModellingComparison, estimated_reference, modelling_on
from piezotrack.learn.training import TrainConfig
from piezotrack.twin import PlantConfig

__all__ = [
    "PAPER_TABLE2",
    "FeatureComparison",
    "compare_features",
    "estimated_reference",
    "modelling_on",
    "table2_markdown",
    "write_features_report",
]

#: The paper's Table 2: (εmax µm, εrms µm, εaver %) per feature set.
PAPER_TABLE2 = paper.TABLE2


#: What :func:`compare_features` returns (the modelling comparison of :mod:`piezotrack.learn.feature_evaluation`).
FeatureComparison = ModellingComparison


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
    """Train one model per feature set on the same data; modelling errors on fresh NURBS.

    A preset of the shared stages (:mod:`.stages`), as the reproduction's Table 2.
    """
    settings = {"count": count, "duration_s": duration_s, "epochs": epochs, "tests": tests, "seed": seed}
    return twin_modelling_stage(
        lambda stroke: feature_set_estimators(train=TrainConfig(epochs=epochs, seed=seed), stroke_um=stroke),
        settings,
        plant_config=plant_config,
        progress=progress,
        desc="feature sets",
    )


def write_features_report(result: FeatureComparison, out_dir: str | os.PathLike, *, command: str = "") -> Path:
    """Write features.md and modelling_error.png (the paper's Fig. 11)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    fig, ax = new_figure()
    t = np.arange(result.reference.shape[0]) * result.dt
    for name, trace in result.traces.items():
        ax.plot(t, trace - result.reference, label=name, lw=0.8)
    label(ax, "time (s)", "estimated - actual reference (µm)")
    save_figure(fig, out / "modelling_error.png")
    text = "\n".join(
        [
            "# Modelling error of the three feature sets (the paper's Table 2, Fig. 11)",
            "",
            f"Produced by `{command or 'piezotrack features-compare'}`, piezotrack {__version__}, "
            f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs. Settings: {result.settings}.",
            "Each model sees the measured output of fresh random NURBS references and estimates the reference "
            "that was played; the first 0.1 s of each test is skipped.",
            "",
            networks_markdown(result, PAPER_TABLE2, labels={}, what="feature set"),
            "",
            "![modelling error](modelling_error.png)",
            "",
        ]
    )
    atomic_write_text(out / "features.md", text)
    return out / "features.md"


def table2_markdown(result: FeatureComparison) -> str:
    return "\n".join(
        f"{k:12s} epsmax {e.epsmax_um:.4f} µm  epsrms {e.epsrms_um:.4f} µm  epsaver {e.epsaver_percent:.3f} %"
        for k, e in result.errors.items()
    )
