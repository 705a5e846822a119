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
6. beyond the paper, tracking against frequency: PID, PI-PISMC, Open-LSTM and a
   fast Closed-LSTM (trained as the command line's fast-tracking flow, on the
   ``reference_fast`` preset) on sines and band-limited trajectories up to
   150 Hz (:mod:`piezotrack.experiments.reproduce_bandwidth`; skipped with
   ``settings.bandwidth = False`` or on a plant other than the reference twin),

and writes ``report.md``, a self-contained ``report.html``, the PNG figures,
``plant.toml`` and ``config.json`` (settings, seeds, package version,
machine, timings, models) into one folder. Trained networks are cached in
``DIR/cache/``, one model file per network named by a hash of everything
that determines it (the estimator's settings, the data's sizes and seed, the
twin's configuration, the package version), so a rerun loads them instead
of training; the report says which were reused.

On a plant of another stroke (``--plant short_stroke``, ``long_stroke``, ...)
every test trajectory (the sines, the NURBS, the feasibility checks, the
modelling tests) and the training excitation are mapped to its stroke
(:mod:`piezotrack.experiments.plant_scale`); the report says how, and that
the paper's figures are then for orientation only.

With ``settings.n_seeds`` = N > 1 (``--seeds N``) each learned method is
trained N times, from seeds ``seed .. seed + N - 1`` (its training seed and
the seed of its recordings), every one tested on the same tests with the
same twin noise; the deterministic baselines run once. The per-seed figures
are kept in :attr:`Reproduction.spread` (a
:class:`~piezotrack.experiments.seed_stats.SeedTable`), and the report shows
them as mean (min–max).

Settings come as a :class:`ReproduceSettings`; :data:`FULL` (at most an hour
on a 2-core CPU) and :data:`QUICK` (at most ten minutes, smaller data) are
the command line's two variants. They, the paper's numbers and the result
types live in :mod:`.reproduce_setup`; the figures and the report in
:mod:`.reproduce_report`; this module runs the experiments.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime
import logging
import os
import platform
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm.auto import tqdm

from piezotrack.baselines.ilc import ILC, RBFILC
from piezotrack.baselines.open_lstm import OpenLSTM
from piezotrack.baselines.pismc import PIPISMC
from piezotrack.errors import ConfigError, DataError
from piezotrack.experiments import feasibility, stages
from piezotrack.experiments.model_cache import ModelCache
from piezotrack.experiments.networks_compare import (
    NETWORK_LABELS,
    feature_set_estimators,
    network_estimator,
    network_estimators,
)
from piezotrack.experiments.plant_scale import StrokeScale, excitation_options, stroke_scale, tuned_pismc_gains
from piezotrack.experiments.reproduce_bandwidth import bandwidth_stage
from piezotrack.experiments.reproduce_ordering import ordering
from piezotrack.experiments.reproduce_report import summary_text, table3_text, write_report
from piezotrack.experiments.reproduce_setup import (
    FIG13_TEST,
    FULL,
    METHODS_TABLE3,
    OMEGAS,
    PAPER_TABLE3,
    PAPER_TABLE4,
    QUICK,
    TABLE4_SECOND,
    TABLE4_TEST,
    IlcTest,
    ReproduceSettings,
    Reproduction,
    TrainingSize,
)
from piezotrack.experiments.seed_stats import SeedRow, SeedTable, error_rows, modelling_rows, sine_rows
from piezotrack.experiments.stages import TAIL_S, SineTest
from piezotrack.learn.closed_lstm import ClosedLSTM
from piezotrack.learn.feature_evaluation import ModellingComparison
from piezotrack.learn.features import FeatureSpec
from piezotrack.learn.training import TrainConfig
from piezotrack.methods import fit_method
from piezotrack.trajectories import NurbsSpec, TrajectoryLimits, random_nurbs
from piezotrack.trajectories.excitation import record_excitation
from piezotrack.trajectories.speed import spec_for_velocity
from piezotrack.trajectory import Trajectory
from piezotrack.twin import PlantConfig, TwinPlant

__all__ = [
    "FULL",
    "METHODS_TABLE3",
    "OMEGAS",
    "PAPER_TABLE3",
    "PAPER_TABLE4",
    "QUICK",
    "ModelCache",
    "ordering",
    "reproduce",
    "ReproduceSettings",
    "Reproduction",
    "run_reproduction",
    "summary_text",
    "table3_text",
    "TrainingSize",
    "write_report",
]

log = logging.getLogger(__name__)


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


def _recorder(
    config: PlantConfig, size: TrainingSize, seed: int, velocity_um_s: float
) -> Callable[[], dict[str, list[Trajectory]]]:
    """A function recording the closed-loop excitation once, when first called: ``{"recordings": ...}``."""
    memo: list[list[Trajectory]] = []

    def recordings() -> dict[str, list[Trajectory]]:
        if not memo:
            plant = TwinPlant(config)
            plant.reset(seed)
            memo.append(
                record_excitation(
                    plant,
                    size.count,
                    size.duration_s,
                    seed=seed,
                    velocity_um_s=velocity_um_s,
                    **excitation_options(config),
                )
            )
        return {"recordings": memo[0]}

    return recordings


def _train_config(s: ReproduceSettings, epochs: int, seed: int) -> TrainConfig:
    return TrainConfig(epochs=epochs, seed=seed, seq_len=s.seq_len, burn_in=min(20, s.seq_len // 4), threads=s.threads)


def _data(kind: str, size: TrainingSize, seed: int, velocity: float) -> dict[str, Any]:
    return {"kind": kind, "count": size.count, "duration_s": size.duration_s, "seed": seed, "velocity": velocity}


def _modelling_tests(config: PlantConfig, s: ReproduceSettings, scale: StrokeScale) -> list[Trajectory]:
    seed = s.seeds()["modelling test references"]
    plant = TwinPlant(config)
    plant.reset(seed)
    return record_excitation(
        plant,
        s.modelling_tests,
        s.comparison.duration_s,
        seed=seed,
        velocity_um_s=s.velocity_um_s * scale.speed_factor,
        names="test",
        batch=None,
        **excitation_options(config),
    )


def nurbs_desired(config: PlantConfig, s: ReproduceSettings, seed: int, name: str) -> Trajectory:
    """A random NURBS desired trajectory in 0–60 µm at ``s.nurbs_velocity_um_s``, plus the tail.

    On a plant of another stroke, its range, mean, spread and speed are scaled to the plant's
    working range (:func:`~piezotrack.experiments.plant_scale.stroke_scale`).
    """
    scale = stroke_scale(config)
    base = NurbsSpec(
        duration_s=s.nurbs_duration_s + TAIL_S,
        rate_hz=config.sampling.rate_hz,
        mean_um=float(scale.position(30.0, config)),
        std_um=12.0 * scale.factor,
        limits=TrajectoryLimits(stroke_um=scale.working_range_um),
    )
    spec = spec_for_velocity(s.nurbs_velocity_um_s * scale.factor, base)
    return Trajectory(config.dt, {"desired": random_nurbs(spec, seed=seed)[0]}, name=name)


def _ilc_test(config: PlantConfig, s: ReproduceSettings, closed: ClosedLSTM, notes: list[str]) -> IlcTest:
    seeds = s.seeds()
    desired = nurbs_desired(config, s, seeds["Table 4 NURBS desired trajectory"], "NURBS 1")
    second = nurbs_desired(config, s, seeds["second NURBS desired trajectory"], "NURBS 2")
    plant = TwinPlant(config)
    plant.reset(seeds["tracking tests' twin noise"] + 10)
    skip_s = 0.1
    rbf = fit_method(RBFILC(trials=s.rbf_trials), plant=plant, desired=desired)
    ilc = fit_method(ILC(trials=s.ilc_trials), plant=plant, desired=desired)
    scores = {
        f"RBF-ILC ({s.rbf_trials} trials)": stages.score(rbf, plant, desired, skip_s=skip_s),
        f"ILC ({s.ilc_trials} trials)": stages.score(ilc, plant, desired, skip_s=skip_s),
        "Closed-LSTM": stages.score(closed, plant, desired, skip_s=skip_s, notes=notes, what="Closed-LSTM on NURBS 1"),
        stages.PID: stages.score(None, plant, desired, skip_s=skip_s),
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
    second_scores = {
        "Closed-LSTM": stages.score(closed, plant, second, skip_s=skip_s, notes=notes, what="Closed-LSTM on NURBS 2"),
        stages.PID: stages.score(None, plant, second, skip_s=skip_s),
    }
    second_errors = {m: sc.errors for m, sc in second_scores.items()}
    return IlcTest(
        desired,
        {m: sc.run for m, sc in scores.items()},
        {m: sc.errors for m, sc in scores.items()},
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
    "Tracking against frequency",
)

#: Table 3's learned methods, whose figures are kept per seed.
LEARNED_TABLE3: tuple[str, ...] = ("Open-LSTM", "Closed-LSTM")


def _label(name: str, seed: int, first: int) -> str:
    """A cache label: ``name`` for the first seed, ``name-seedK`` for the others."""
    return name if seed == first else f"{name}-seed{seed}"


@dataclasses.dataclass
class _Run:
    """What the stages of :func:`run_reproduction` share, and the notes and per-seed rows they add to."""

    s: ReproduceSettings
    config: PlantConfig
    cache: ModelCache
    progress: bool
    learned: tuple[int, ...]
    scale: StrokeScale
    notes: list[str] = dataclasses.field(default_factory=list)
    rows: list[SeedRow] = dataclasses.field(default_factory=list)
    extra_notes: dict[int, list[str]] = dataclasses.field(init=False)

    def __post_init__(self) -> None:
        self.extra_notes = {k: [] for k in self.learned}

    @property
    def first(self) -> int:
        return self.learned[0]

    @property
    def velocity(self) -> float:
        return self.s.velocity_um_s * self.scale.speed_factor

    def label(self, name: str, seed: int) -> str:
        return _label(name, seed, self.first)

    def notes_for(self, seed: int) -> list[str]:
        """The run's notes for the first seed; the seed's own list for the others (added at the end)."""
        return self.notes if seed == self.first else self.extra_notes[seed]

    def fit(self, label: str, estimator: Any, data: dict[str, Any], recordings: Callable[[], dict[str, Any]]) -> Any:
        return self.cache.fit(label, estimator, data, recordings, progress=self.progress)

    def comparison(self, k: int) -> tuple[dict[str, Any], Callable[[], dict[str, list[Trajectory]]], TrainConfig]:
        """Table 2's and Fig. 13's training data of seed ``k``: its description, its recorder, its training."""
        s = self.s
        return (
            _data("closed-loop NURBS excitation", s.comparison, k, self.velocity),
            _recorder(self.config, s.comparison, k, self.velocity),
            _train_config(s, s.comparison.epochs, k),
        )


class _Stages:
    """A progress bar over :data:`STAGES` and the seconds each took."""

    def __init__(self, progress: bool) -> None:
        self.timings: dict[str, float] = {}
        self.bar = tqdm(total=len(STAGES), desc="reproduce", unit="stage", disable=not progress)

    @contextlib.contextmanager
    def stage(self, name: str) -> Iterator[None]:
        """Time the block as stage ``name`` and move the bar on when it ends."""
        started_at = time.perf_counter()
        yield
        self.timings[name] = time.perf_counter() - started_at
        self.bar.update()
        self.bar.set_postfix_str(name)


def _check_controller(config: PlantConfig) -> None:
    if config.controller.kind != "pi":
        raise ConfigError(
            "controller.kind: the reproduction runs the paper's PI closed loop; set it to "
            f"'pi', got {config.controller.kind!r}"
        )


def _table2(run: _Run, tests: list[Trajectory], stroke: float) -> ModellingComparison:
    """Table 2: the three feature sets, trained on the first seed's recordings."""
    comparison_data, comparison_recordings, train = run.comparison(run.first)
    return stages.modelling_stage(
        feature_set_estimators(run.s.features, hidden=run.s.hidden, train=train, stroke_um=stroke),
        tests,
        lambda fs, est: run.fit(f"table2-lstm-{fs}", est, comparison_data, comparison_recordings),
        settings=comparison_data,
    )


def _fig13(run: _Run, tests: list[Trajectory], stroke: float, pos_vel: FeatureSpec) -> dict[int, ModellingComparison]:
    """Fig. 13: NARX, GRU and LSTM, once per learned seed; their errors go into the run's rows."""
    fig13s = {}
    for k in run.learned:
        data_k, recordings_k, train_k = run.comparison(k)
        fig13s[k] = stages.modelling_stage(
            network_estimators(NETWORK_LABELS, features=pos_vel, hidden=run.s.hidden, train=train_k, stroke_um=stroke),
            tests,
            lambda name, est, d=data_k, r=recordings_k, k=k: run.fit(run.label(f"fig13-{name}", k), est, d, r),
            settings=data_k,
        )
        run.rows += modelling_rows(k, FIG13_TEST, fig13s[k].errors)
    return fig13s


def _closed_models(run: _Run, stroke: float, pos_vel: FeatureSpec) -> dict[int, ClosedLSTM]:
    """Closed-LSTM, once per learned seed."""
    s = run.s
    closed_models = {}
    for k in run.learned:
        closed_models[k] = run.fit(
            run.label("closed-lstm", k),
            network_estimator(
                "lstm", features=pos_vel, hidden=s.hidden, train=_train_config(s, s.closed.epochs, k), stroke_um=stroke
            ),
            _data("closed-loop NURBS excitation", s.closed, k, run.velocity),
            _recorder(run.config, s.closed, k, run.velocity),
        )
    return closed_models


def _open_models(run: _Run, pos_vel: FeatureSpec) -> dict[int, OpenLSTM]:
    """Open-LSTM, once per learned seed, on open-loop recordings of that seed."""
    s = run.s
    open_models = {}
    for k in run.learned:
        open_est = OpenLSTM(
            features=pos_vel,
            hidden=s.hidden,
            train=_train_config(s, s.open_loop.epochs, k),
            count=s.open_loop.count,
            duration_s=s.open_loop.duration_s,
            slew_V_s=s.open_slew_V_s,
            seed=dataclasses.replace(s, seed=k).seeds()["open-loop excitation and its twin noise"],
        )
        open_models[k] = run.fit(
            run.label("open-lstm", k),
            open_est,
            {"kind": "open-loop NURBS voltages"},
            lambda: {"plant": TwinPlant(run.config)},
        )
    return open_models


def _pismc(run: _Run) -> PIPISMC:
    """PI-PISMC, identified on the twin with the gains tuned for its stroke."""
    pismc = PIPISMC(
        identification_cycles=run.s.pismc_cycles,
        seed=run.s.seeds()["PI-PISMC identification and PISMC twin"],
        **tuned_pismc_gains(run.config),
    )
    return fit_method(pismc, plant=TwinPlant(run.config))


def _sines(
    run: _Run, pismc: PIPISMC, open_models: dict[int, OpenLSTM], closed_models: dict[int, ClosedLSTM]
) -> dict[int, dict[float, SineTest]]:
    """Table 3's sines, once per learned seed, with the same twin noise for every seed."""
    sines_by_seed = {}
    for k in run.learned:
        plant = TwinPlant(run.config)
        plant.reset(run.s.seeds()["tracking tests' twin noise"])  # the same noise for every seed
        sines_by_seed[k] = stages.sine_tests(
            plant,
            {"PI-PISMC": pismc, "Open-LSTM": open_models[k], "Closed-LSTM": closed_models[k]},
            periods=run.s.periods,
            notes=run.notes_for(k),
            config=run.config,
        )
        run.rows += sine_rows(k, sines_by_seed[k], LEARNED_TABLE3)
    return sines_by_seed


def _ilcs(run: _Run, closed_models: dict[int, ClosedLSTM]) -> dict[int, IlcTest]:
    """Table 4, once per learned seed; Closed-LSTM's errors on both NURBS go into the run's rows."""
    ilcs = {}
    for k in run.learned:
        ilcs[k] = _ilc_test(run.config, run.s, closed_models[k], run.notes_for(k))
        run.rows += error_rows(k, TABLE4_TEST, "Closed-LSTM", ilcs[k].errors["Closed-LSTM"])
        run.rows += error_rows(k, TABLE4_SECOND, "Closed-LSTM", ilcs[k].second_errors["Closed-LSTM"])
    return ilcs


def run_reproduction(
    settings: ReproduceSettings = FULL,
    cache_dir: str | os.PathLike = "cache",
    *,
    plant_config: PlantConfig | None = None,
    progress: bool = True,
) -> Reproduction:
    """Run every experiment (see the module notes); trained networks go through ``cache_dir``.

    With ``settings.n_seeds`` > 1, every learned method (Fig. 13's networks, Closed-LSTM,
    Open-LSTM) is trained once per seed of :meth:`ReproduceSettings.learned_seeds`, on
    recordings of that seed, and tested on the same tests with the same twin noise; the
    deterministic baselines' figures are the same for every seed and are reported once.
    """
    s = settings.validate()
    config = plant_config or PlantConfig()
    _check_controller(config)
    started = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    machine = machine_info()
    cache = ModelCache(cache_dir, config)
    scale = stroke_scale(config)
    run = _Run(s, config, cache, progress, s.learned_seeds(), scale)
    first = run.first
    bar = _Stages(progress)
    with bar.stage(STAGES[0]):
        feas = feasibility.run_feasibility(
            config, seed=s.seeds()["feasibility"], n_repeats=s.repeats, repeat_duration_s=s.repeat_duration_s
        )
    with bar.stage(STAGES[1]):
        tests = _modelling_tests(config, s, scale)
        stroke = TwinPlant(config).limits.stroke_um
        pos_vel = dataclasses.replace(s.features, features="pos+vel")
        table2 = _table2(run, tests, stroke)
    with bar.stage(STAGES[2]):
        fig13 = _fig13(run, tests, stroke, pos_vel)[first]
    with bar.stage(STAGES[3]):
        closed_models = _closed_models(run, stroke, pos_vel)
    with bar.stage(STAGES[4]):
        open_models = _open_models(run, pos_vel)
    with bar.stage(STAGES[5]):
        pismc = _pismc(run)
    with bar.stage(STAGES[6]):
        sines_by_seed = _sines(run, pismc, open_models, closed_models)
    with bar.stage(STAGES[7]):
        ilcs = _ilcs(run, closed_models)
    with bar.stage(STAGES[8]):
        bandwidth = bandwidth_stage(
            config,
            s,
            cache,
            learned=run.learned,
            label=run.label,
            pismc=pismc,
            open_models=open_models,
            progress=progress,
        )
        if bandwidth.skipped:
            run.notes.append(bandwidth.skipped)
    bar.bar.close()
    notes = run.notes + [f"seed {k}: {n}" for k in run.learned[1:] for n in run.extra_notes[k]]
    return Reproduction(
        s,
        config,
        feas,
        table2,
        fig13,
        closed_models[first],
        open_models[first],
        pismc,
        sines_by_seed[first],
        ilcs[first],
        list(cache.entries),
        bar.timings,
        notes,
        started,
        machine,
        SeedTable(run.learned, tuple(run.rows)),
        scale,
        bandwidth,
    )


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
