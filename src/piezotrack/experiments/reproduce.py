"""Every experiment of the seed paper's Section 4 on the twin, in one report.

:func:`reproduce` runs, in order,

1. the closed-loop feasibility checks (Sec. 4.2, Figs. 5, 9, 10;
   :mod:`piezotrack.experiments.feasibility`);
2. Table 2 and Fig. 11: the three feature sets
   (:mod:`piezotrack.experiments.features_compare`);
3. Fig. 13: NARX, GRU and LSTM (:mod:`piezotrack.experiments.networks_compare`),
   on the same recordings as Table 2;
4. Table 3 and Figs. 14–16: PID, PI-PISMC, Open-LSTM and Closed-LSTM on
   ``30 + 30 sin(w t)`` µm at 5, 15, 30 and 50 rad/s;
5. Table 4 and Fig. 17: the paper's RBF-ILC and a well-tuned standard ILC
   (five trials each), Closed-LSTM and PID on one random NURBS desired
   trajectory, ILC erms per trial, and a second NURBS trajectory that
   Closed-LSTM tracks without retraining,

and writes ``report.md``, a self-contained ``report.html``, the PNG figures,
``plant.toml`` and ``config.json`` (settings, seeds, package version,
machine, timings, models) into one folder. Trained networks are cached in
``DIR/cache/``, one model file per network named by a hash of everything
that determines it (the estimator's settings, the data's sizes and seed, the
twin's configuration, the package version), so a rerun loads them instead
of training; the report says which were reused.

Settings come as a :class:`ReproduceSettings`; :data:`FULL` (at most an hour
on a 2-core CPU) and :data:`QUICK` (at most ten minutes, smaller data) are
the command line's two variants.
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import logging
import math
import os
import platform
import sys
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch
from matplotlib.figure import Figure
from tqdm.auto import tqdm

from piezotrack import __version__
from piezotrack.baselines.ilc import ILC, RBFILC
from piezotrack.baselines.open_lstm import OpenLSTM
from piezotrack.baselines.pismc import PIPISMC
from piezotrack.errors import ConfigError, DataError, EnvelopeError
from piezotrack.excitation import excitation_references, record
from piezotrack.experiments import feasibility
from piezotrack.experiments.demo import PAPER_TABLE3 as _DEMO_TABLE3
from piezotrack.experiments.demo import TAIL_S, sine_desired
from piezotrack.experiments.features_compare import PAPER_TABLE2
from piezotrack.experiments.figures import COLORS, label, new_figure, save_figure
from piezotrack.experiments.html_report import write_html
from piezotrack.experiments.model_cache import CacheEntry, ModelCache, _jsonable
from piezotrack.experiments.networks_compare import (
    NETWORK_LABELS,
    ModellingComparison,
    evaluate_modelling,
    modelling_figure,
    network_estimator,
    networks_markdown,
)
from piezotrack.io.atomic import atomic_write_text
from piezotrack.learn.closed_lstm import ClosedLSTM
from piezotrack.learn.features import FEATURE_SETS, FeatureSpec
from piezotrack.learn.training import TrainConfig
from piezotrack.metrics import TrackingErrors, tracking_errors
from piezotrack.trajectories import NurbsSpec, TrajectoryLimits, random_nurbs
from piezotrack.trajectories.nurbs import spec_for_velocity
from piezotrack.trajectory import Trajectory
from piezotrack.twin import PlantConfig, TwinPlant
from piezotrack.twin.config import show

__all__ = [
    "FULL",
    "METHODS_TABLE3",
    "PAPER_TABLE3",
    "PAPER_TABLE4",
    "QUICK",
    "ModelCache",
    "ReproduceSettings",
    "Reproduction",
    "TrainingSize",
    "reproduce",
    "run_reproduction",
    "write_report",
]

log = logging.getLogger(__name__)

OMEGAS: tuple[float, ...] = (5.0, 15.0, 30.0, 50.0)

#: Table 3's methods, best first as in the paper.
METHODS_TABLE3: tuple[str, ...] = ("Closed-LSTM", "Open-LSTM", "PI-PISMC", "PID")

#: The paper's full Table 3: (emax µm, erms µm, eaver %) by w (rad/s) and method.
PAPER_TABLE3: Mapping[float, Mapping[str, tuple[float, float, float]]] = {
    5.0: {"Open-LSTM": (0.2599, 0.0599, 0.18), "PI-PISMC": (0.2130, 0.0631, 0.19)},
    15.0: {"Open-LSTM": (0.4066, 0.1766, 0.58), "PI-PISMC": (0.6680, 0.2911, 0.94)},
    30.0: {"Open-LSTM": (0.8143, 0.3983, 1.39), "PI-PISMC": (1.5483, 0.7765, 2.49)},
    50.0: {"Open-LSTM": (1.4239, 0.7599, 2.69), "PI-PISMC": (2.2705, 1.3307, 4.04)},
}
PAPER_TABLE3 = {
    w: {**{m: tuple(v) for m, v in _DEMO_TABLE3[int(w)].items()}, **rows} for w, rows in PAPER_TABLE3.items()
}

#: The paper's Table 4 (emax µm, erms µm, eaver %); its ILC is the RBF-ILC of Eq. 21.
PAPER_TABLE4: Mapping[str, tuple[float, float, float]] = {
    "Closed-LSTM": (0.1582, 0.0539, 0.0220),
    "RBF-ILC": (0.0947, 0.0303, 0.0110),
    "PID": (2.8396, 0.8045, 2.7900),
}

FEATURE_LABELS: Mapping[str, str] = {"pos": "Pos", "pos+vel": "Pos+Vel", "pos+vel+acc": "Pos+Vel+Acc"}


# --------------------------------------------------------------------------- settings


@dataclasses.dataclass(frozen=True)
class TrainingSize:
    """One training data set and its training: ``count`` recordings of ``duration_s`` s, ``epochs``."""

    count: int
    duration_s: float
    epochs: int


@dataclasses.dataclass(frozen=True)
class ReproduceSettings:
    """Sizes and seeds of a reproduction.

    Parameters
    ----------
    seed : int
        Every seed of the run is derived from it (see :meth:`seeds`).
    closed : TrainingSize
        Closed-loop excitation and training of the Closed-LSTM of Tables 3 and 4.
    open_loop : TrainingSize
        Open-loop excitation and training of the Open-LSTM.
    comparison : TrainingSize
        Closed-loop excitation and training of the Table 2 and Fig. 13 models
        (all five on the same recordings and for the same epochs).
    velocity_um_s : float
        Fastest closed-loop excitation speed (99th percentile of |v|), µm/s.
    open_slew_V_s : float
        Fastest open-loop excitation slew rate (99th percentile), V/s.
    hidden : int
        Width of the LSTM and GRU layers (the paper: 64).
    features : FeatureSpec
        Window and model rate of every network (its feature set is varied for Table 2).
    seq_len : int
        Training chunk length, model steps.
    modelling_tests : int
        Fresh random NURBS test recordings of Table 2 and Fig. 13.
    periods : int
        Periods of each sine of Table 3 (the first skipped).
    ilc_trials, rbf_trials : int
        Trials of the standard ILC and of the RBF-ILC on the Table 4 trajectory.
    nurbs_duration_s, nurbs_velocity_um_s : float
        Length and speed (99th percentile of |v|) of the random NURBS desired
        trajectories of Table 4.
    repeats, repeat_duration_s : int, float
        The repeatability check (Fig. 10).
    pismc_cycles : int
        Cycles of PI-PISMC's open-loop identification drive.
    threads : int or None
        Torch threads for training (None: every core).
    variant : str
        Its name in the report ("full", "quick", ...).
    quick : bool
        The report says it is the quick variant.
    """

    seed: int = 0
    closed: TrainingSize = TrainingSize(48, 4.0, 60)
    open_loop: TrainingSize = TrainingSize(32, 4.0, 30)
    comparison: TrainingSize = TrainingSize(24, 3.0, 20)
    velocity_um_s: float = 1600.0
    open_slew_V_s: float = 4000.0
    hidden: int = 64
    features: FeatureSpec = FeatureSpec()
    seq_len: int = 200
    modelling_tests: int = 4
    periods: int = 4
    ilc_trials: int = 5
    rbf_trials: int = 5
    nurbs_duration_s: float = 2.0
    nurbs_velocity_um_s: float = 600.0
    repeats: int = 20
    repeat_duration_s: float = 2.0
    pismc_cycles: int = 6
    threads: int | None = None
    variant: str = "full"
    quick: bool = False

    def validate(self) -> ReproduceSettings:
        for name in ("closed", "open_loop", "comparison"):
            size = getattr(self, name)
            if size.count < 2 or size.duration_s <= 0 or size.epochs < 1:
                raise ConfigError(f"{name}: needs count >= 2, duration_s > 0 and epochs >= 1, got {size}")
        for name in ("modelling_tests", "ilc_trials", "rbf_trials", "periods"):
            if int(getattr(self, name)) < 1:
                raise ConfigError(f"{name} must be >= 1, got {getattr(self, name)!r}")
        if self.periods < 2:
            raise ConfigError(f"periods must be >= 2 (the first is skipped), got {self.periods}")
        if int(self.seed) != self.seed or self.seed < 0:
            raise ConfigError(f"seed must be a whole number >= 0, got {self.seed!r}")
        self.features.validate()
        return self

    def seeds(self) -> dict[str, int]:
        """Every seed of the run, derived from ``seed``."""
        s = int(self.seed)
        return {
            "feasibility": s,
            "closed-loop excitation and its twin noise": s,
            "training (weights, shuffling, dropout)": s,
            "modelling test references": s + 1000,
            "open-loop excitation and its twin noise": s + 500,
            "PI-PISMC identification and PISMC twin": s + 3,
            "tracking tests' twin noise": s + 1,
            "Table 4 NURBS desired trajectory": s + 2000,
            "second NURBS desired trajectory": s + 2001,
        }


#: The full reproduction (at most an hour on a 2-core CPU).
FULL = ReproduceSettings()

#: The quick variant (at most ten minutes on a 2-core CPU): smaller data, fewer epochs.
QUICK = ReproduceSettings(
    closed=TrainingSize(20, 3.0, 15),
    open_loop=TrainingSize(12, 3.0, 12),
    comparison=TrainingSize(8, 2.0, 8),
    modelling_tests=2,
    variant="quick",
    quick=True,
)


# --------------------------------------------------------------------------- results


@dataclasses.dataclass(frozen=True, eq=False)
class SineTest:
    """Table 3 at one frequency: every method's run and errors.

    ``errors`` are of the measured output, ``true_errors`` of the true
    position, both against the desired sine after the first period (``skip_s``)
    and before the tail (:data:`~piezotrack.experiments.demo.TAIL_S`).
    """

    omega_rad_s: float
    runs: dict[str, Trajectory]
    errors: dict[str, TrackingErrors]
    true_errors: dict[str, TrackingErrors]
    skip_s: float
    end: int


@dataclasses.dataclass(frozen=True, eq=False)
class IlcTest:
    """Table 4: the methods on one random NURBS desired trajectory.

    Attributes
    ----------
    desired : Trajectory
    runs : dict of str to Trajectory
        The evaluated run of each method (for an ILC: its last trial's
        reference, replayed).
    errors : dict of str to TrackingErrors
        Measured output, after ``skip_s`` and before the tail.
    trials : dict of str to int
        Runs of the plant on this trajectory each method needed.
    history : dict of str to ndarray
        Erms (µm, whole trajectory) per trial of each ILC.
    second_name : str
    second_errors : dict of str to TrackingErrors
        On a second NURBS trajectory: Closed-LSTM without retraining, PID.
    ilc_refusal : str
        What an ILC fitted on the first trajectory says when asked to track the second.
    """

    desired: Trajectory
    runs: dict[str, Trajectory]
    errors: dict[str, TrackingErrors]
    trials: dict[str, int]
    history: dict[str, np.ndarray]
    skip_s: float
    second_name: str
    second_errors: dict[str, TrackingErrors]
    ilc_refusal: str


@dataclasses.dataclass(frozen=True, eq=False)
class Reproduction:
    """Everything :func:`run_reproduction` measured."""

    settings: ReproduceSettings
    plant_config: PlantConfig
    feasibility: feasibility.FeasibilityResult
    table2: ModellingComparison
    fig13: ModellingComparison
    closed: ClosedLSTM
    open_lstm: OpenLSTM
    pismc: PIPISMC
    sines: dict[float, SineTest]
    ilc: IlcTest
    cache: list[CacheEntry]
    timings_s: dict[str, float]
    notes: list[str]
    started: str
    machine: dict[str, Any]


# --------------------------------------------------------------------------- running


def machine_info() -> dict[str, Any]:
    """Platform, processor, CPUs, load, Python/torch/numpy versions."""
    try:
        load = [round(x, 2) for x in os.getloadavg()]
    except (OSError, AttributeError):  # pragma: no cover - not on every platform
        load = None
    return {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "load_average_1_5_15min": load,
        "python": sys.version.split()[0],
        "torch": torch.__version__,
        "torch_threads": torch.get_num_threads(),
        "numpy": np.__version__,
    }


def _track(method: Any, plant: TwinPlant, desired: Trajectory, notes: list[str], what: str) -> Trajectory:
    """``method.track`` inside its training envelope, or extrapolating with a note in the report."""
    try:
        return method.track(plant, desired)
    except EnvelopeError as exc:
        where = str(exc).split("envelope: ", 1)[-1].split(". Retrain", 1)[0]
        notes.append(f"{what}: outside its training envelope, compensated anyway (extrapolating): {where}.")
        return method.track(plant, desired, allow_extrapolation=True)


def _recorder(
    config: PlantConfig, size: TrainingSize, seed: int, velocity_um_s: float
) -> Callable[[], list[Trajectory]]:
    """A function recording the closed-loop excitation once, when first called."""
    memo: list[list[Trajectory]] = []

    def recordings() -> list[Trajectory]:
        if not memo:
            plant = TwinPlant(config)
            plant.reset(seed)
            refs = excitation_references(
                size.count, size.duration_s, 1 / plant.dt, seed=seed, velocity_um_s=velocity_um_s
            )
            out: list[Trajectory] = []
            for i in range(0, len(refs), 8):
                out += record(plant, refs[i : i + 8])
            memo.append([dataclasses.replace(r, name=f"excite{i}") for i, r in enumerate(out)])
        return memo[0]

    return recordings


def _train_config(s: ReproduceSettings, epochs: int) -> TrainConfig:
    return TrainConfig(
        epochs=epochs, seed=s.seed, seq_len=s.seq_len, burn_in=min(20, s.seq_len // 4), threads=s.threads
    )


def _data(kind: str, size: TrainingSize, seed: int, velocity: float) -> dict[str, Any]:
    return {"kind": kind, "count": size.count, "duration_s": size.duration_s, "seed": seed, "velocity": velocity}


def _modelling_tests(config: PlantConfig, s: ReproduceSettings) -> list[Trajectory]:
    plant = TwinPlant(config)
    plant.reset(s.seeds()["modelling test references"])
    refs = excitation_references(
        s.modelling_tests,
        s.comparison.duration_s,
        1 / plant.dt,
        seed=s.seeds()["modelling test references"],
        velocity_um_s=s.velocity_um_s,
    )
    return record(plant, refs, names="test")


def _sine_tests(
    config: PlantConfig, s: ReproduceSettings, methods: Mapping[str, Any], notes: list[str]
) -> dict[float, SineTest]:
    plant = TwinPlant(config)
    plant.reset(s.seeds()["tracking tests' twin noise"])
    rate = 1 / plant.dt
    out = {}
    for w in OMEGAS:
        desired = sine_desired(w, rate, s.periods)
        yd = desired["desired"]
        runs = {"PID": plant.run(yd).with_signals(desired=yd)}
        for name, method in methods.items():
            runs[name] = _track(method, plant, desired, notes, f"{name} at {w:g} rad/s")
        end = yd.size - int(round(TAIL_S / plant.dt))
        skip = 2 * np.pi / w
        runs = {m: runs[m] for m in METHODS_TABLE3 if m in runs}
        errors = {
            sig: {m: tracking_errors(yd[:end], r[sig][:end], dt=plant.dt, skip_s=skip) for m, r in runs.items()}
            for sig in ("actual", "true")
        }
        out[w] = SineTest(w, runs, errors["actual"], errors["true"], skip, end)
    return out


def nurbs_desired(config: PlantConfig, s: ReproduceSettings, seed: int, name: str) -> Trajectory:
    """A random NURBS desired trajectory in 0–60 µm at ``s.nurbs_velocity_um_s``, plus the tail."""
    base = NurbsSpec(
        duration_s=s.nurbs_duration_s + TAIL_S,
        rate_hz=config.sampling.rate_hz,
        mean_um=30.0,
        std_um=12.0,
        limits=TrajectoryLimits(position_um=(0.0, 60.0)),
    )
    spec = spec_for_velocity(s.nurbs_velocity_um_s, base)
    return Trajectory(config.dt, {"desired": random_nurbs(spec, seed=seed)[0]}, name=name)


def _ilc_test(config: PlantConfig, s: ReproduceSettings, closed: ClosedLSTM, notes: list[str]) -> IlcTest:
    seeds = s.seeds()
    desired = nurbs_desired(config, s, seeds["Table 4 NURBS desired trajectory"], "NURBS 1")
    second = nurbs_desired(config, s, seeds["second NURBS desired trajectory"], "NURBS 2")
    plant = TwinPlant(config)
    plant.reset(seeds["tracking tests' twin noise"] + 10)
    yd = desired["desired"]
    end = yd.size - int(round(TAIL_S / plant.dt))
    skip_s = 0.1

    def err(run: Trajectory, target: np.ndarray) -> TrackingErrors:
        return tracking_errors(target[:end], run["actual"][:end], dt=plant.dt, skip_s=skip_s)

    rbf = RBFILC(trials=s.rbf_trials).fit(plant, desired)
    ilc = ILC(trials=s.ilc_trials).fit(plant, desired)
    runs = {
        f"RBF-ILC ({s.rbf_trials} trials)": rbf.track(plant, desired),
        f"ILC ({s.ilc_trials} trials)": ilc.track(plant, desired),
        "Closed-LSTM": _track(closed, plant, desired, notes, "Closed-LSTM on NURBS 1"),
        "PID": plant.run(yd).with_signals(desired=yd),
    }
    trials = {
        f"RBF-ILC ({s.rbf_trials} trials)": s.rbf_trials,
        f"ILC ({s.ilc_trials} trials)": s.ilc_trials,
        "Closed-LSTM": 1,
        "PID": 1,
    }
    try:
        ilc.track(plant, second)
        refusal = ""
    except DataError as exc:
        refusal = str(exc)
    yd2 = second["desired"]
    end2 = yd2.size - int(round(TAIL_S / plant.dt))
    second_runs = {
        "Closed-LSTM": _track(closed, plant, second, notes, "Closed-LSTM on NURBS 2"),
        "PID": plant.run(yd2).with_signals(desired=yd2),
    }
    second_errors = {
        m: tracking_errors(yd2[:end2], r["actual"][:end2], dt=plant.dt, skip_s=skip_s) for m, r in second_runs.items()
    }
    return IlcTest(
        desired,
        runs,
        {m: err(r, yd) for m, r in runs.items()},
        trials,
        {f"RBF-ILC ({s.rbf_trials} trials)": rbf.history_, f"ILC ({s.ilc_trials} trials)": ilc.history_},
        skip_s,
        second.name,
        second_errors,
        refusal,
    )


STAGES: tuple[str, ...] = (
    "feasibility (Figs. 5, 9, 10)",
    "Table 2 models",
    "Fig. 13 models",
    "Closed-LSTM",
    "Open-LSTM",
    "PI-PISMC",
    "Table 3 sines",
    "Table 4 ILC",
)


def run_reproduction(
    settings: ReproduceSettings = FULL,
    cache_dir: str | os.PathLike = "cache",
    *,
    plant_config: PlantConfig | None = None,
    progress: bool = True,
) -> Reproduction:
    """Run every experiment (see the module notes); trained networks go through ``cache_dir``."""
    s = settings.validate()
    config = plant_config or PlantConfig()
    if config.controller.kind != "pi":
        raise ConfigError(
            "controller.kind: the reproduction runs the paper's PI closed loop; set it to "
            f"'pi', got {config.controller.kind!r}"
        )
    started = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    machine = machine_info()
    cache = ModelCache(cache_dir, config)
    seeds = s.seeds()
    timings: dict[str, float] = {}
    notes: list[str] = []
    bar = tqdm(total=len(STAGES), desc="reproduce", unit="stage", disable=not progress)

    def stage(name: str, started_at: float) -> None:
        timings[name] = time.perf_counter() - started_at
        bar.update()
        bar.set_postfix_str(name)

    t = time.perf_counter()
    feas = feasibility.run_feasibility(
        config, seed=seeds["feasibility"], n_repeats=s.repeats, repeat_duration_s=s.repeat_duration_s
    )
    stage(STAGES[0], t)

    t = time.perf_counter()
    comparison_data = _data("closed-loop NURBS excitation", s.comparison, s.seed, s.velocity_um_s)
    comparison_recordings = _recorder(config, s.comparison, s.seed, s.velocity_um_s)
    tests = _modelling_tests(config, s)
    train = _train_config(s, s.comparison.epochs)
    stroke = TwinPlant(config).limits.stroke_um
    table2_models = {}
    for fs in FEATURE_SETS:
        est = network_estimator(
            "lstm",
            features=dataclasses.replace(s.features, features=fs),
            hidden=s.hidden,
            train=train,
            stroke_um=stroke,
        )
        table2_models[fs] = cache.fit(
            f"table2-lstm-{fs}", est, comparison_data, comparison_recordings, progress=progress
        )
    table2 = evaluate_modelling(table2_models, tests, settings=comparison_data)
    stage(STAGES[1], t)

    t = time.perf_counter()
    fig13_models = {}
    for name in NETWORK_LABELS:
        est = network_estimator(
            name,
            features=dataclasses.replace(s.features, features="pos+vel"),
            hidden=s.hidden,
            train=train,
            stroke_um=stroke,
        )
        fig13_models[name] = cache.fit(f"fig13-{name}", est, comparison_data, comparison_recordings, progress=progress)
    fig13 = evaluate_modelling(fig13_models, tests, settings=comparison_data)
    stage(STAGES[2], t)

    t = time.perf_counter()
    closed_data = _data("closed-loop NURBS excitation", s.closed, s.seed, s.velocity_um_s)
    closed = cache.fit(
        "closed-lstm",
        network_estimator(
            "lstm",
            features=dataclasses.replace(s.features, features="pos+vel"),
            hidden=s.hidden,
            train=_train_config(s, s.closed.epochs),
            stroke_um=stroke,
        ),
        closed_data,
        _recorder(config, s.closed, s.seed, s.velocity_um_s),
        progress=progress,
    )
    stage(STAGES[3], t)

    t = time.perf_counter()
    open_seed = seeds["open-loop excitation and its twin noise"]
    open_est = OpenLSTM(
        features=dataclasses.replace(s.features, features="pos+vel"),
        hidden=s.hidden,
        train=_train_config(s, s.open_loop.epochs),
        count=s.open_loop.count,
        duration_s=s.open_loop.duration_s,
        slew_V_s=s.open_slew_V_s,
        seed=open_seed,
    )
    open_lstm = cache.fit(
        "open-lstm", open_est, {"kind": "open-loop NURBS voltages"}, lambda: TwinPlant(config), progress=progress
    )
    stage(STAGES[4], t)

    t = time.perf_counter()
    pismc = PIPISMC(identification_cycles=s.pismc_cycles, seed=seeds["PI-PISMC identification and PISMC twin"]).fit(
        TwinPlant(config)
    )
    stage(STAGES[5], t)

    t = time.perf_counter()
    sines = _sine_tests(config, s, {"PI-PISMC": pismc, "Open-LSTM": open_lstm, "Closed-LSTM": closed}, notes)
    stage(STAGES[6], t)

    t = time.perf_counter()
    ilc = _ilc_test(config, s, closed, notes)
    stage(STAGES[7], t)
    bar.close()
    return Reproduction(
        s,
        config,
        feas,
        table2,
        fig13,
        closed,
        open_lstm,
        pismc,
        sines,
        ilc,
        list(cache.entries),
        timings,
        notes,
        started,
        machine,
    )


# --------------------------------------------------------------------------- figures


def _method_color(name: str) -> str:
    """One colour per method across every figure."""
    if name in METHODS_TABLE3:
        return COLORS[METHODS_TABLE3.index(name)]
    if name.startswith("RBF-ILC"):
        return COLORS[4]
    if name.startswith("ILC"):
        return COLORS[5]
    return COLORS[6]


def _fig_loops(sines: Mapping[float, SineTest]) -> Figure:
    fig, axes = new_figure(2, 2, height_in=6.4)
    for j, (ax, (w, test)) in enumerate(zip(axes.ravel(), sines.items(), strict=False)):
        for name, run in reversed(list(test.runs.items())):  # PID first, behind the others
            k = int(round(test.skip_s / run.dt))
            yd = run["desired"][k : test.end]
            ax.plot(yd, run["actual"][k : test.end] - yd, lw=0.6, label=name, color=_method_color(name))
        label(ax, "desired yd (µm)", "y - yd (µm)", title=f"{w:g} rad/s", legend=j == 0)
    fig.suptitle("Tracking error against desired position (cf. paper Fig. 14, y = yd subtracted)")
    return fig


def _fig_errors(sines: Mapping[float, SineTest]) -> Figure:
    fig, axes = new_figure(2, 2, height_in=6.4)
    for j, (ax, (w, test)) in enumerate(zip(axes.ravel(), sines.items(), strict=False)):
        for name, run in reversed(list(test.runs.items())):
            ax.plot(
                run.time[: test.end],
                (run["actual"] - run["desired"])[: test.end],
                lw=0.6,
                label=name,
                color=_method_color(name),
            )
        ax.axvline(test.skip_s, color="k", lw=0.6, ls=":")
        label(ax, "time (s)", "y - yd (µm)", title=f"{w:g} rad/s", legend=j == 0)
    fig.suptitle("Tracking error (cf. paper Fig. 15); the dotted line ends the skipped first period")
    return fig


def _fig_frequency(sines: Mapping[float, SineTest]) -> Figure:
    fig, ax = new_figure(height_in=4.2)
    ws = list(sines)
    for name in METHODS_TABLE3:
        c = _method_color(name)
        ax.plot(ws, [sines[w].errors[name].erms_um for w in ws], "o-", color=c, label=f"{name} (twin)")
        ax.plot(ws, [PAPER_TABLE3[w][name][1] for w in ws], "x:", color=c, label=f"{name} (paper)")
    ax.set_yscale("log")
    label(ax, "w (rad/s)", "erms (µm)", title="erms against frequency (cf. paper Fig. 16)", legend=False)
    ax.legend(ncol=4, loc="upper center", bbox_to_anchor=(0.5, -0.16), fontsize=7)
    return fig


def _fig_ilc(test: IlcTest) -> Figure:
    fig, (top, bottom) = new_figure(2, 1, sharex=True, height_in=5.6)
    d = test.desired
    end = next(iter(test.runs.values())).n - int(round(TAIL_S / d.dt))
    top.plot(d.time[:end], d["desired"][:end], color="k", lw=0.9, label="desired (random NURBS)")
    label(top, "", "position (µm)", title="(a) desired trajectory")
    for name, run in reversed(list(test.runs.items())):  # PID first, behind
        bottom.plot(
            run.time[:end], (run["actual"] - run["desired"])[:end], lw=0.6, label=name, color=_method_color(name)
        )
    bottom.axvline(test.skip_s, color="k", lw=0.6, ls=":")
    label(bottom, "time (s)", "y - yd (µm)", title="(b) tracking error")
    fig.suptitle("ILC, Closed-LSTM and PID on a random NURBS trajectory (cf. paper Fig. 17)")
    return fig


def _fig_trials(test: IlcTest) -> Figure:
    fig, ax = new_figure()
    for name, history in test.history.items():
        ax.plot(np.arange(1, len(history) + 1), history, "o-", color=_method_color(name), label=name)
    closed = test.errors["Closed-LSTM"].erms_um
    ax.axhline(
        closed,
        color=_method_color("Closed-LSTM"),
        ls="--",
        label=f"Closed-LSTM, one run, not retrained ({closed:.3f} µm)",
    )
    ax.set_yscale("log")
    label(ax, "trial", "erms (µm, whole trajectory)", title="ILC erms per trial")
    return fig


def _fig_training(result: Reproduction) -> Figure:
    fig, ax = new_figure()
    for i, (name, est) in enumerate((("Closed-LSTM", result.closed), ("Open-LSTM", result.open_lstm))):
        h = est.history_ or {}
        if h.get("val_loss"):
            x = np.arange(1, len(h["val_loss"]) + 1)
            ax.plot(x, h["train_loss"], color=COLORS[i], label=f"{name} training")
            ax.plot(x, h["val_loss"], color=COLORS[i], ls="--", label=f"{name} validation")
    ax.set_yscale("log")
    label(ax, "epoch", "normalised squared error (Eq. 12)", title="Training curves")
    return fig


# --------------------------------------------------------------------------- report


def _demote(markdown: str) -> str:
    """Every heading one level down (a sub-report inside this one)."""
    return "\n".join("#" + line if line.startswith("#") else line for line in markdown.splitlines())


def _f(x: float, digits: int = 4) -> str:
    return "—" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{digits}f}"


def ordering(sines: Mapping[float, SineTest]) -> dict[float, tuple[list[str], bool]]:
    """Per frequency: methods sorted by measured erms, and whether the paper's order holds."""
    out = {}
    for w, test in sines.items():
        order = sorted(test.errors, key=lambda m: test.errors[m].erms_um)
        out[w] = (order, order == list(METHODS_TABLE3))
    return out


def _table3(result: Reproduction) -> str:
    rows = [
        "| w (rad/s) | method | emax (µm) | erms (µm) | eaver (%) | erms, true position (µm) | "
        "paper emax | paper erms | paper eaver |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for w, test in result.sines.items():
        for m in METHODS_TABLE3:
            e, tr, p = test.errors[m], test.true_errors[m], PAPER_TABLE3[w][m]
            rows.append(
                f"| {w:g} | {m} | {_f(e.emax_um)} | {_f(e.erms_um)} | {_f(e.eaver_percent, 2)} | "
                f"{_f(tr.erms_um)} | {p[0]:.4f} | {p[1]:.4f} | {p[2]:.2f} |"
            )
    return "\n".join(rows)


def _ordering_text(result: Reproduction) -> list[str]:
    orders = ordering(result.sines)
    rows = [
        "| w (rad/s) | measured order, lowest erms first | paper's order (Closed-LSTM < Open-LSTM < "
        "PI-PISMC < PID) holds |",
        "|---|---|---|",
    ]
    for w, (order, holds) in orders.items():
        rows.append(f"| {w:g} | {' < '.join(order)} | {'yes' if holds else '**no**'} |")
    held = [w for w, (_, ok) in orders.items() if ok]
    if len(held) == len(orders):
        verdict = "The paper's ordering holds at every frequency."
    else:
        failed = ", ".join(f"{w:g}" for w in orders if w not in held)
        verdict = (
            f"**The paper's ordering does not hold at every frequency** (it fails at {failed} rad/s); "
            "the measured order is in the table. Nothing was tuned to force it."
        )
    growth = []
    for m in METHODS_TABLE3:
        lo, hi = result.sines[OMEGAS[0]].errors[m].erms_um, result.sines[OMEGAS[-1]].errors[m].erms_um
        p = PAPER_TABLE3[OMEGAS[-1]][m][1] / PAPER_TABLE3[OMEGAS[0]][m][1]
        growth.append(f"{m} {hi / lo:.1f}x (paper {p:.1f}x)")
    return [
        *rows,
        "",
        verdict,
        "",
        f"Growth of erms from {OMEGAS[0]:g} to {OMEGAS[-1]:g} rad/s: " + "; ".join(growth) + ".",
    ]


def _table4(test: IlcTest) -> str:
    rows = [
        "| method | runs of the plant on this trajectory | emax (µm) | erms (µm) | eaver (%) | "
        "paper emax | paper erms | paper eaver |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, e in test.errors.items():
        key = "RBF-ILC" if name.startswith("RBF-ILC") else name
        p = PAPER_TABLE4.get(key)
        paper = f"{p[0]:.4f} | {p[1]:.4f} | {p[2]:.4f}" if p else "— | — | —"
        rows.append(
            f"| {name} | {test.trials[name]} | {_f(e.emax_um)} | {_f(e.erms_um)} | {_f(e.eaver_percent, 3)} | {paper} |"
        )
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
    closed, ilc, pid, rbf = (e["Closed-LSTM"].erms_um, e[ilc_name].erms_um, e["PID"].erms_um, e[rbf_name].erms_um)
    kind = "at or below" if ilc <= closed else "above"
    lines = [
        f"The well-tuned ILC after {s.ilc_trials} trials is {kind} Closed-LSTM ({ilc:.4f} vs "
        f"{closed:.4f} µm erms); Closed-LSTM is {pid / closed:.1f}x below PID ({pid:.4f} µm) and the "
        f"paper's RBF-ILC after {s.rbf_trials} trials reaches {rbf:.4f} µm.",
        "",
        f"Trials and trajectories: the RBF-ILC ran {s.rbf_trials} trials and the ILC {s.ilc_trials} trials "
        f"on `{test.desired.name}` itself (each one's last-trial reference is replayed for the table); "
        "Closed-LSTM ran once, with the model trained on the excitation recordings, **not retrained** "
        f"for this trajectory; PID ran once. What an ILC learns belongs to its trajectory: asked to track "
        f"a second random NURBS trajectory (`{test.second_name}`), the fitted ILC refuses"
        + (f' ("{test.ilc_refusal.split(":")[0]}")' if test.ilc_refusal else "")
        + f" and would need {s.ilc_trials} new trials, its first being plain PID. Closed-LSTM on that "
        f"trajectory, without retraining: erms {test.second_errors['Closed-LSTM'].erms_um:.4f} µm "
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
    "the desired position yd, every method (cf. paper Fig. 14).",
    "fig15_tracking_errors.png": "Tracking error over time, every method (cf. paper Fig. 15).",
    "fig16_erms_vs_frequency.png": "erms against frequency, twin (solid) and paper (dotted) (cf. paper Fig. 16).",
    "fig17_ilc_comparison.png": "ILC, Closed-LSTM and PID on the Table 4 trajectory (cf. paper Fig. 17).",
    "ilc_trials.png": "ILC erms per trial against Closed-LSTM's single run.",
    "training_curves.png": "Training and validation loss of the Closed-LSTM and Open-LSTM.",
}


def _figures(result: Reproduction, out: Path) -> None:
    for name, fig in feasibility.feasibility_figures(result.feasibility).items():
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
    save_figure(_fig_frequency(result.sines), out / "fig16_erms_vs_frequency.png")
    save_figure(_fig_ilc(result.ilc), out / "fig17_ilc_comparison.png")
    save_figure(_fig_trials(result.ilc), out / "ilc_trials.png")
    save_figure(_fig_training(result), out / "training_curves.png")


def _img(name: str) -> list[str]:
    return [f"![{name[:-4]}]({name})", "", FIGURES[name], ""]


def report_markdown(result: Reproduction, *, command: str = "", total_s: float | None = None) -> str:
    """The whole report as Markdown (figures referred to by file name)."""
    s = result.settings
    m = result.machine
    reused = [c.label for c in result.cache if c.status == "reused"]
    trained = [c.label for c in result.cache if c.status == "trained"]
    variant = (
        f"the **quick variant** (`{s.variant}`: smaller data sets and fewer epochs than the full "
        "reproduction, so its learned models are weaker; run without `--quick` for the full one)"
        if s.quick
        else f"the `{s.variant}` variant"
    )
    closed = result.closed.model_
    parts = [
        "# The seed paper's Section 4, reproduced on the piezotrack twin",
        "",
        f"Produced by `{command or 'piezotrack reproduce'}`: {variant}. piezotrack {__version__}, "
        f"started {result.started}, on {m['processor']} ({m['cpus']} CPUs, load average at the start "
        f"{m['load_average_1_5_15min']}), {m['platform']}, Python {m['python']}, torch {m['torch']}."
        + (f" Wall time: {total_s:.0f} s." if total_s is not None else ""),
        "",
        "Every experiment runs on the digital twin (PI loop at 10 kHz, sensor noise 0.05 µm rms), not on "
        "the paper's rig; the paper's numbers stand beside the measured ones for comparison, not as "
        "targets. Errors are of the measured (noisy) output unless a column says *true position*.",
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
    parts += [
        "## Run: configuration, seeds, models",
        "",
        _settings_table(s),
        "",
        "Seeds: " + "; ".join(f"{k} {v}" for k, v in s.seeds().items()) + ".",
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
        _demote(feasibility.summary_markdown(result.feasibility, command=command or "piezotrack reproduce")),
        "",
        "![fig5](fig5_closed_loop_hysteresis.png)",
        "",
        "Closed-loop hysteresis under PI (cf. paper Fig. 5).",
        "",
        "![fig9](fig9_disturbance_rejection.png)",
        "",
        "Disturbance rejection (cf. paper Fig. 9).",
        "",
        "![fig10](fig10_repeatability.png)",
        "",
        "Repeatability (cf. paper Fig. 10).",
        "",
        "![open loop](open_loop_hysteresis.png)",
        "",
        "Open-loop hysteresis (controller off).",
        "",
        "![step](step_response.png)",
        "",
        "Closed-loop step response.",
        "",
        "## Table 2: modelling error of the feature sets (Sec. 4.3)",
        "",
        f"Three LSTMs (positions; + velocities; + velocities and accelerations) trained on the same "
        f"{s.comparison.count} closed-loop recordings of {s.comparison.duration_s:g} s for up to "
        f"{s.comparison.epochs} epochs; each sees the measured output of {s.modelling_tests} fresh random NURBS "
        f"references and estimates the reference played; the first {result.table2.skip_s:g} s of each "
        "test is left out.",
        "",
        networks_markdown(result.table2, paper={k: v for k, v in PAPER_TABLE2.items()}, labels=FEATURE_LABELS).replace(
            "| network |", "| feature set |"
        ),
        "",
        "The paper's εaver for Table 2: "
        + ", ".join(f"{FEATURE_LABELS[k]} {v[2]} %" for k, v in PAPER_TABLE2.items())
        + ".",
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
        *_img("fig13_networks.png"),
        "## Table 3: tracking of 30 + 30 sin(w t) µm (Sec. 4.6.1)",
        "",
        f"PID: the twin's PI loop alone. PI-PISMC: inverse Prandtl-Ishlinskii feed-forward identified in "
        f"open loop ({s.pismc_cycles} cycles of a 0–150 V sine), PI sliding-mode feedback. Open-LSTM: an LSTM "
        f"inverse of the open-loop twin trained on {s.open_loop.count} open-loop recordings of random NURBS "
        f"voltages ({s.open_loop.duration_s:g} s each, up to {s.open_slew_V_s:g} V/s, up to "
        f"{s.open_loop.epochs} epochs), its voltage added as feed-forward to the unchanged PI loop. "
        f"Closed-LSTM: the inverse of the closed loop trained on {s.closed.count} closed-loop recordings of "
        f"{s.closed.duration_s:g} s (up to {s.closed.epochs} epochs; envelope |v| <= "
        f"{closed.envelope.velocity_um_s:.0f} µm/s), rewriting the reference. Errors over periods 2..{s.periods} "
        f"(the first is skipped), the desired sine running {TAIL_S * 1e3:g} ms past them.",
        "",
        _table3(result),
        "",
        *_ordering_text(result),
        "",
        *_img("fig14_hysteresis_loops.png"),
        *_img("fig15_tracking_errors.png"),
        *_img("fig16_erms_vs_frequency.png"),
        "## Table 4: ILC, Closed-LSTM and PID on a random NURBS trajectory (Sec. 4.6.2)",
        "",
        f"Desired trajectory: one random NURBS trajectory of {s.nurbs_duration_s:g} s in 0–60 µm whose "
        f"99th percentile of |v| is {s.nurbs_velocity_um_s:g} µm/s (a speed at which PID's erms is near the "
        f"paper's Table 4 PID figure; {s.nurbs_duration_s:g} s also keeps the paper's RBF-ILC learning rate "
        "1.1e-4 inside its stability bound). RBF-ILC: the paper's Eq. 21 (13 x 13 Gaussian centres over "
        "position and velocity). ILC: a standard ILC with phase lead and a zero-phase low-pass, the strong "
        f"reference. Errors after the first {result.ilc.skip_s:g} s, before the {TAIL_S * 1e3:g} ms tail. The "
        "paper's ILC row is its RBF-ILC.",
        "",
        _table4(result.ilc),
        "",
        *_table4_text(result),
        "",
        "ILC erms per trial (measured output over the whole trajectory):",
        "",
        _trials_table(result.ilc),
        "",
        *_img("fig17_ilc_comparison.png"),
        *_img("ilc_trials.png"),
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
        "plant": _jsonable(result.plant_config.to_dict()),
        "machine": result.machine,
        "timings_s": result.timings_s,
        "total_s": total_s,
        "models": [dataclasses.asdict(c) for c in result.cache],
        "table3": {str(w): {m: e.as_dict() for m, e in t.errors.items()} for w, t in result.sines.items()},
        "table4": {m: e.as_dict() for m, e in result.ilc.errors.items()},
        "ilc_erms_per_trial": {m: [float(x) for x in h] for m, h in result.ilc.history.items()},
        "table2": {k: e.as_dict() for k, e in result.table2.errors.items()},
        "fig13": {k: e.as_dict() for k, e in result.fig13.errors.items()},
        "notes": result.notes,
    }
    atomic_write_text(out / "config.json", json.dumps(config, indent=1, default=str))
    atomic_write_text(out / "report.md", report_markdown(result, command=command, total_s=total_s))
    write_html(out / "report.md")
    return out / "report.md"


def reproduce(
    out_dir: str | os.PathLike,
    settings: ReproduceSettings = FULL,
    *,
    plant_config: PlantConfig | None = None,
    progress: bool = True,
    command: str = "",
) -> tuple[Reproduction, Path]:
    """Run everything with the model cache in ``out_dir/cache`` and write the report into ``out_dir``."""
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise DataError(f"{out} is a file; give a folder for the report")
    start = time.perf_counter()
    result = run_reproduction(settings, out / "cache", plant_config=plant_config, progress=progress)
    path = write_report(result, out, command=command, total_s=time.perf_counter() - start)
    return result, path


def table3_text(result: Reproduction) -> str:
    """Table 3 and the ordering verdict, for the terminal."""
    return "\n".join([_table3(result), "", *_ordering_text(result)])


def summary_text(result: Reproduction) -> str:
    """Tables 2, Fig. 13, 3 and 4 as Markdown, for the terminal."""
    return "\n\n".join(
        [
            networks_markdown(result.table2, paper=PAPER_TABLE2, labels=FEATURE_LABELS),
            networks_markdown(result.fig13),
            table3_text(result),
            _table4(result.ilc),
            _trials_table(result.ilc),
        ]
    )
