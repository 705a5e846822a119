"""The paper's Fig. 13: modelling error of NARX, GRU and LSTM inverse models.

The three networks (the paper's Fig. 12: NARX 30-30-30-20 tanh; GRU and
LSTM 2 x 64 with dropout 0.2 and a fully connected output) are trained as
Closed-LSTM estimators (:class:`~piezotrack.learn.closed_lstm.ClosedLSTM`
with ``network=...``) on the same closed-loop twin recordings, with the same
features (positions and velocities) and the same target. Fresh random NURBS
references are then played through the closed loop; each model sees the
measured output and estimates the reference that was played
(:func:`~piezotrack.experiments.features_compare.estimated_reference`), and
the estimate is compared with the played reference (εmax, εrms, εaver;
Eqs. 15–17) after the first ``skip_s`` of each test.

:func:`evaluate_modelling` does the comparison for any fitted estimators
(the reproduction uses it for Table 2 as well); :func:`compare_networks`
records the data, trains the three and evaluates them.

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
import time
from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.figure import Figure
from tqdm.auto import tqdm

from piezotrack.excitation import excitation_references, record
from piezotrack.experiments.features_compare import modelling_on
from piezotrack.experiments.figures import label, new_figure
from piezotrack.learn.closed_lstm import ClosedLSTM
from piezotrack.learn.features import FeatureSpec, decimate
from piezotrack.learn.training import TrainConfig
from piezotrack.metrics import ModellingErrors
from piezotrack.trajectory import Trajectory
from piezotrack.twin import PlantConfig, TwinPlant

__all__ = [
    "NETWORK_LABELS",
    "PAPER_FIG13",
    "ModellingComparison",
    "compare_networks",
    "evaluate_modelling",
    "modelling_figure",
    "network_estimator",
    "networks_markdown",
]

#: The networks in the order of the paper's Fig. 13 and their names there.
NETWORK_LABELS: Mapping[str, str] = {"narx": "NARX", "gru": "GRU", "lstm": "LSTM"}

#: The paper's Sec. 4.4 figures: (εmax µm, εrms µm) per network.
PAPER_FIG13: Mapping[str, tuple[float, float]] = {
    "narx": (0.35, 0.071),
    "gru": (0.60, 0.093),
    "lstm": (0.24, 0.057),
}


@dataclasses.dataclass(frozen=True, eq=False)
class ModellingComparison:
    """Modelling errors of several inverse models on the same test recordings.

    Attributes
    ----------
    errors : dict of str to ModellingErrors
        Over all tests (each after its first ``skip_s``), by model name.
    traces : dict of str to ndarray of shape (T,), µm
        Each model's estimated reference of the first test, model rate.
    reference : ndarray of shape (T,), µm
        The reference played in the first test, model rate.
    actual : ndarray of shape (T,), µm
        The measured output of the first test, model rate.
    dt : float
        Model sample time, s.
    skip_s : float
        Start of each test left out, s.
    settings : dict
        Sizes and seeds.
    train_s : dict of str to float
        Training time per model, s (0 for one loaded from a cache).
    """

    errors: dict[str, ModellingErrors]
    traces: dict[str, np.ndarray]
    reference: np.ndarray
    actual: np.ndarray
    dt: float
    skip_s: float
    settings: dict
    train_s: dict[str, float]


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


def evaluate_modelling(
    estimators: Mapping[str, ClosedLSTM],
    tests: Sequence[Trajectory],
    *,
    skip_s: float = 0.1,
    settings: dict | None = None,
    train_s: Mapping[str, float] | None = None,
) -> ModellingComparison:
    """Modelling errors of fitted estimators on closed-loop test recordings.

    Parameters
    ----------
    estimators : mapping of str to fitted ClosedLSTM
    tests : sequence of Trajectory
        Closed-loop recordings with ``reference`` and measured ``actual``.
    skip_s : float
        Start of each test left out (the model's state warms up), s.
    settings, train_s
        Stored in the result as they are.
    """
    if not tests:
        raise ValueError("evaluate_modelling needs at least one test recording")
    errors, traces = {}, {}
    for name, est in estimators.items():
        errors[name], traces[name] = modelling_on(est, tests, skip_s=skip_s)
    first = next(iter(estimators.values()))
    d = first.model_.spec.decimation
    return ModellingComparison(
        errors=errors,
        traces=traces,
        reference=decimate(tests[0]["reference"], d),
        actual=decimate(tests[0]["actual"], d),
        dt=tests[0].dt * d,
        skip_s=float(skip_s),
        settings=dict(settings or {}),
        train_s=dict(train_s or {}),
    )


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
        Training recordings: random NURBS excitation (:mod:`piezotrack.excitation`).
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
    plant = TwinPlant(plant_config)
    plant.reset(seed)
    rate = 1 / plant.dt
    train = record(plant, excitation_references(count, duration_s, rate, seed=seed, velocity_um_s=velocity_um_s))
    test = record(
        plant,
        excitation_references(tests, duration_s, rate, seed=seed + 1000, velocity_um_s=velocity_um_s),
        names="test",
    )
    config = TrainConfig(epochs=epochs, seed=seed, seq_len=seq_len, burn_in=min(20, seq_len // 4), threads=threads)
    estimators, train_s = {}, {}
    for name in tqdm(networks, desc="networks", disable=not progress, leave=False):
        est = network_estimator(name, features=features, hidden=hidden, train=config, stroke_um=plant.limits.stroke_um)
        start = time.perf_counter()
        estimators[name] = est.fit(train, progress=progress)
        train_s[name] = time.perf_counter() - start
    settings = {
        "count": count,
        "duration_s": duration_s,
        "epochs": epochs,
        "tests": tests,
        "seed": seed,
        "velocity_um_s": velocity_um_s,
        "hidden": hidden,
    }
    return evaluate_modelling(estimators, test, settings=settings, train_s=train_s)


def networks_markdown(
    result: ModellingComparison,
    paper: Mapping[str, tuple[float, ...]] = PAPER_FIG13,
    labels: Mapping[str, str] = NETWORK_LABELS,
) -> str:
    """A pipe table of the measured errors beside the paper's (εmax, εrms)."""
    rows = [
        "| network | epsmax (um) | epsrms (um) | epsaver (%) | paper epsmax (um) | paper epsrms (um) |",
        "|---|---|---|---|---|---|",
    ]
    for name, e in result.errors.items():
        p = paper.get(name, (float("nan"), float("nan")))
        rows.append(
            f"| {labels.get(name, name)} | {e.epsmax_um:.4f} | {e.epsrms_um:.4f} | "
            f"{e.epsaver_percent:.3f} | {p[0]:g} | {p[1]:g} |"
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
