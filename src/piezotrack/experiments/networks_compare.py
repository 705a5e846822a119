"""The paper's Fig. 13: modelling error of NARX, GRU and LSTM inverse models.

The three networks (the paper's Fig. 12: NARX 30-30-30-20 tanh; GRU and
LSTM 2 x 64 with dropout 0.2 and a fully connected output) are trained as
Closed-LSTM estimators (:class:`~piezotrack.learn.closed_lstm.ClosedLSTM`
with ``network=...``) on the same closed-loop twin recordings, with the same
features (positions and velocities) and the same target. Fresh random NURBS
references are then played through the closed loop; each model sees the
measured output and estimates the reference that was played
(:func:`~piezotrack.learn.feature_evaluation.estimated_reference`), and
the estimate is compared with the played reference (εmax, εrms, εaver;
Eqs. 15–17) after the first ``skip_s`` of each test.

:func:`~piezotrack.learn.feature_evaluation.evaluate_modelling` does the
comparison for any fitted estimators; :func:`compare_networks` is a preset of
the shared stages (:mod:`.stages`): it records the data, trains the three and
evaluates them, as the reproduction does for Table 2 and Fig. 13.

Examples
--------
>>> result = compare_networks(count=3, duration_s=0.6, tests=1, epochs=1, hidden=4,
...                           features=FeatureSpec("pos+vel", 2, 2, 10), seq_len=40,
...                           progress=False, threads=1)
>>> sorted(result.errors)
['gru', 'lstm', 'narx']
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from piezotrack.experiments import paper, stages
from piezotrack.experiments.figures import label, new_figure
from piezotrack.learn.closed_lstm import ClosedLSTM
from piezotrack.learn.feature_evaluation import ModellingComparison, evaluate_modelling
from piezotrack.learn.features import FEATURE_SETS, FeatureSpec
from piezotrack.learn.training import TrainConfig
from piezotrack.methods import fit_method
from piezotrack.trajectories.excitation import record_excitation
from piezotrack.twin import PlantConfig, TwinPlant

__all__ = [
    "NETWORK_LABELS",
    "PAPER_FIG13",
    "ModellingComparison",
    "compare_networks",
    "evaluate_modelling",
    "feature_set_estimators",
    "modelling_figure",
    "network_estimator",
    "network_estimators",
    "networks_markdown",
    "twin_modelling_stage",
]

#: The networks in the order of the paper's Fig. 13 and their names there.
NETWORK_LABELS: Mapping[str, str] = {"narx": "NARX", "gru": "GRU", "lstm": "LSTM"}

#: The paper's Sec. 4.4 figures: (εmax µm, εrms µm) per network.
PAPER_FIG13: Mapping[str, tuple[float, float]] = paper.FIG13


def network_estimator(
    network: str,
    *,
    features: FeatureSpec | None = None,
    hidden: int = 64,
    train: TrainConfig | None = None,
    stroke_um: tuple[float, float] | None = None,
) -> ClosedLSTM:
    """An unfitted Closed-LSTM estimator with ``network`` inside (the paper's Fig. 12 shapes)."""
    return ClosedLSTM(
        network=network,
        features=features or FeatureSpec(),
        hidden=hidden,
        train=train or TrainConfig(),
        stroke_um=stroke_um,
    )


def network_estimators(networks: Iterable[str], **options: Any) -> dict[str, ClosedLSTM]:
    """One unfitted estimator per network name (Fig. 13), each :func:`network_estimator` with ``options``."""
    return {name: network_estimator(name, **options) for name in networks}


def feature_set_estimators(features: FeatureSpec | None = None, **options: Any) -> dict[str, ClosedLSTM]:
    """One unfitted LSTM estimator per feature set of Table 2, otherwise as ``features`` and ``options``."""
    base = features or FeatureSpec()
    return {
        fs: network_estimator("lstm", features=dataclasses.replace(base, features=fs), **options) for fs in FEATURE_SETS
    }


def compare_networks(
    *,
    networks: Sequence[str] = tuple(NETWORK_LABELS),
    count: int = 24,
    duration_s: float = 3.0,
    epochs: int = 20,
    tests: int = 4,
    seed: int = 0,
    velocity_um_s: float = 1600.0,
    hidden: int = 64,
    features: FeatureSpec | None = None,
    seq_len: int = 200,
    threads: int | None = None,
    plant_config: PlantConfig | None = None,
    progress: bool = True,
) -> ModellingComparison:
    """Record the twin, train each network on the same data, compare modelling errors.

    Parameters
    ----------
    networks : sequence of {"narx", "gru", "lstm"}
    count, duration_s : int, float
        Training recordings: random NURBS excitation (:mod:`piezotrack.trajectories.excitation`).
    epochs : int
        Maximum epochs of each network (the same for all).
    tests : int
        Fresh random NURBS test recordings (seed ``seed + 1000``).
    seed : int
        Seeds the excitation, the twin's noise and the training.
    velocity_um_s : float
        Fastest excitation speed (99th percentile of |v|), µm/s.
    hidden : int
        Width of the GRU and LSTM layers (the NARX keeps the paper's 30-30-30-20).
    features : FeatureSpec, optional
        The same for all networks (default: positions and velocities).
    seq_len, threads : int, int or None
        Passed to :class:`~piezotrack.learn.training.TrainConfig`.
    plant_config : PlantConfig, optional
    progress : bool
    """
    config = TrainConfig(epochs=epochs, seed=seed, seq_len=seq_len, burn_in=min(20, seq_len // 4), threads=threads)
    settings = {
        "count": count,
        "duration_s": duration_s,
        "epochs": epochs,
        "tests": tests,
        "seed": seed,
        "velocity_um_s": velocity_um_s,
        "hidden": hidden,
    }
    return twin_modelling_stage(
        lambda stroke: network_estimators(networks, features=features, hidden=hidden, train=config, stroke_um=stroke),
        settings,
        plant_config=plant_config,
        progress=progress,
        desc="networks",
    )


def twin_modelling_stage(
    estimators: Callable[[tuple[float, float]], Mapping[str, ClosedLSTM]],
    settings: Mapping[str, Any],
    *,
    plant_config: PlantConfig | None = None,
    progress: bool = True,
    desc: str = "models",
) -> ModellingComparison:
    """Record the twin, fit every estimator on the same recordings, compare modelling errors.

    ``settings`` (kept in the result) gives the recordings: ``count`` training and ``tests`` test
    recordings of ``duration_s`` (seeds ``seed`` and ``seed + 1000``) of random NURBS excitation, up
    to ``velocity_um_s`` where given, on a twin reset to ``seed``; ``estimators(stroke_um)`` makes the
    unfitted estimators for the twin's stroke.
    """
    count, duration_s, tests, seed = (settings[k] for k in ("count", "duration_s", "tests", "seed"))
    velocity_um_s = settings.get("velocity_um_s")
    plant = TwinPlant(plant_config)
    plant.reset(seed)
    train = record_excitation(plant, count, duration_s, seed=seed, velocity_um_s=velocity_um_s, batch=None)
    test = record_excitation(
        plant, tests, duration_s, seed=seed + 1000, velocity_um_s=velocity_um_s, names="test", batch=None
    )
    return stages.modelling_stage(
        estimators(plant.limits.stroke_um),
        test,
        lambda _, est: fit_method(est, recordings=train, progress=progress),
        settings=settings,
        progress=progress,
        desc=desc,
    )


def networks_markdown(
    result: ModellingComparison,
    paper: Mapping[str, tuple[float, ...]] = PAPER_FIG13,
    labels: Mapping[str, str] = NETWORK_LABELS,
    *,
    what: str = "network",
) -> str:
    """A pipe table of the measured modelling errors beside the paper's.

    The paper's εmax and εrms stand beside every row, and its εaver too where
    ``paper`` gives it for every model (Table 2 does, Fig. 13 does not). The
    first column is headed ``what`` and names each model by ``labels``.
    """
    with_eaver = bool(paper) and all(len(p) > 2 for p in paper.values())
    head = f"| {what} | epsmax (µm) | epsrms (µm) | epsaver (%) | paper epsmax (µm) | paper epsrms (µm) |"
    rows = [head + (" paper epsaver (%) |" if with_eaver else ""), "|---" * (7 if with_eaver else 6) + "|"]
    for name, e in result.errors.items():
        p = paper.get(name, (float("nan"),) * 3)
        rows.append(
            f"| {labels.get(name, name)} | {e.epsmax_um:.4f} | {e.epsrms_um:.4f} | "
            f"{e.epsaver_percent:.3f} | {p[0]:g} | {p[1]:g} |" + (f" {p[2]:g} |" if with_eaver else "")
        )
    return "\n".join(rows)


def modelling_figure(
    result: ModellingComparison,
    labels: Mapping[str, str] | None = None,
    title: str = "Modelling error of the inverse networks (cf. paper Fig. 13)",
) -> Figure:
    """(a) the first test's reference and measured output, (b) each model's modelling error."""
    labels = labels or NETWORK_LABELS
    fig, (top, bottom) = new_figure(2, 1, sharex=True, height_in=5.4)
    t = np.arange(result.reference.shape[0]) * result.dt
    top.plot(t, result.reference, color="k", lw=0.9, label="reference yr (played)")
    top.plot(t, result.actual, lw=0.6, label="measured output y")
    label(top, "", "position (µm)", title="(a) random NURBS test trajectory")
    for name, trace in result.traces.items():
        e = result.errors[name]
        bottom.plot(t, trace - result.reference, lw=0.7, label=f"{labels.get(name, name)}: epsrms {e.epsrms_um:.3f} µm")
    bottom.axvline(result.skip_s, color="k", lw=0.6, ls=":")
    k = int(round(result.skip_s / result.dt))
    worst = max(
        (float(np.max(np.abs(tr[k:] - result.reference[k:]))) for tr in result.traces.values() if tr.shape[0] > k),
        default=0.0,
    )
    if worst > 0:  # the warm-up before skip_s is left out of the scale
        bottom.set_ylim(-1.15 * worst, 1.15 * worst)
    label(bottom, "time (s)", "estimated - played reference (µm)", title="(b) modelling error")
    fig.suptitle(title)
    return fig
