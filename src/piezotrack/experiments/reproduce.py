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

import dataclasses
import datetime
import logging
import os
import platform
import sys
import time
from collections.abc import Callable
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
from piezotrack.experiments.stages import TAIL_S
from piezotrack.learn.closed_lstm import ClosedLSTM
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
    if config.controller.kind != "pi":
        raise ConfigError(
            "controller.kind: the reproduction runs the paper's PI closed loop; set it to "
            f"'pi', got {config.controller.kind!r}"
        )
    started = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    machine = machine_info()
    cache = ModelCache(cache_dir, config)
    seeds = s.seeds()
    learned = s.learned_seeds()
    first = learned[0]
    scale = stroke_scale(config)
    velocity = s.velocity_um_s * scale.speed_factor
    timings: dict[str, float] = {}
    notes: list[str] = []
    rows: list[SeedRow] = []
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
    tests = _modelling_tests(config, s, scale)
    stroke = TwinPlant(config).limits.stroke_um
    pos_vel = dataclasses.replace(s.features, features="pos+vel")

    def comparison(k: int) -> tuple[dict[str, Any], Callable[[], dict[str, list[Trajectory]]], TrainConfig]:
        return (
            _data("closed-loop NURBS excitation", s.comparison, k, velocity),
            _recorder(config, s.comparison, k, velocity),
            _train_config(s, s.comparison.epochs, k),
        )

    comparison_data, comparison_recordings, train = comparison(first)
    table2 = stages.modelling_stage(
        feature_set_estimators(s.features, hidden=s.hidden, train=train, stroke_um=stroke),
        tests,
        lambda fs, est: cache.fit(f"table2-lstm-{fs}", est, comparison_data, comparison_recordings, progress=progress),
        settings=comparison_data,
    )
    stage(STAGES[1], t)

    t = time.perf_counter()
    fig13s = {}
    for k in learned:
        data_k, recordings_k, train_k = comparison(k)
        fig13s[k] = stages.modelling_stage(
            network_estimators(NETWORK_LABELS, features=pos_vel, hidden=s.hidden, train=train_k, stroke_um=stroke),
            tests,
            lambda name, est, d=data_k, r=recordings_k, k=k: cache.fit(
                _label(f"fig13-{name}", k, first), est, d, r, progress=progress
            ),
            settings=data_k,
        )
        rows += modelling_rows(k, FIG13_TEST, fig13s[k].errors)
    fig13 = fig13s[first]
    stage(STAGES[2], t)

    t = time.perf_counter()
    closed_models = {}
    for k in learned:
        closed_models[k] = cache.fit(
            _label("closed-lstm", k, first),
            network_estimator(
                "lstm", features=pos_vel, hidden=s.hidden, train=_train_config(s, s.closed.epochs, k), stroke_um=stroke
            ),
            _data("closed-loop NURBS excitation", s.closed, k, velocity),
            _recorder(config, s.closed, k, velocity),
            progress=progress,
        )
    stage(STAGES[3], t)

    t = time.perf_counter()
    open_models = {}
    for k in learned:
        open_est = OpenLSTM(
            features=pos_vel,
            hidden=s.hidden,
            train=_train_config(s, s.open_loop.epochs, k),
            count=s.open_loop.count,
            duration_s=s.open_loop.duration_s,
            slew_V_s=s.open_slew_V_s,
            seed=dataclasses.replace(s, seed=k).seeds()["open-loop excitation and its twin noise"],
        )
        open_models[k] = cache.fit(
            _label("open-lstm", k, first),
            open_est,
            {"kind": "open-loop NURBS voltages"},
            lambda: {"plant": TwinPlant(config)},
            progress=progress,
        )
    stage(STAGES[4], t)

    t = time.perf_counter()
    pismc = PIPISMC(
        identification_cycles=s.pismc_cycles,
        seed=seeds["PI-PISMC identification and PISMC twin"],
        **tuned_pismc_gains(config),
    )
    pismc = fit_method(pismc, plant=TwinPlant(config))
    stage(STAGES[5], t)

    t = time.perf_counter()
    sines_by_seed = {}
    extra_notes: dict[int, list[str]] = {k: [] for k in learned}
    for k in learned:
        plant = TwinPlant(config)
        plant.reset(seeds["tracking tests' twin noise"])  # the same noise for every seed
        sines_by_seed[k] = stages.sine_tests(
            plant,
            {"PI-PISMC": pismc, "Open-LSTM": open_models[k], "Closed-LSTM": closed_models[k]},
            periods=s.periods,
            notes=notes if k == first else extra_notes[k],
            config=config,
        )
        rows += sine_rows(k, sines_by_seed[k], LEARNED_TABLE3)
    stage(STAGES[6], t)

    t = time.perf_counter()
    ilcs = {}
    for k in learned:
        ilcs[k] = _ilc_test(config, s, closed_models[k], notes if k == first else extra_notes[k])
        rows += error_rows(k, TABLE4_TEST, "Closed-LSTM", ilcs[k].errors["Closed-LSTM"])
        rows += error_rows(k, TABLE4_SECOND, "Closed-LSTM", ilcs[k].second_errors["Closed-LSTM"])
    stage(STAGES[7], t)

    t = time.perf_counter()
    bandwidth = bandwidth_stage(
        config,
        s,
        cache,
        learned=learned,
        label=lambda name, k: _label(name, k, first),
        pismc=pismc,
        open_models=open_models,
        progress=progress,
    )
    if bandwidth.skipped:
        notes.append(bandwidth.skipped)
    stage(STAGES[8], t)
    bar.close()
    notes += [f"seed {k}: {n}" for k in learned[1:] for n in extra_notes[k]]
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
        timings,
        notes,
        started,
        machine,
        SeedTable(learned, tuple(rows)),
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
