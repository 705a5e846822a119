"""Searching Closed-LSTM settings on a user's recordings: Optuna, with the trials on Ray workers.

:func:`tune` trains one Closed-LSTM per trial on the training recordings and
scores it on held-out validation recordings, in one of two ways:

* without a plant, by its modelling error (the rms of the estimated minus the
  recorded reference, µm, at the model rate, after the first 0.1 s), the
  figure a user's own data give alone;
* with ``plant`` (a twin configuration: a preset or a plant TOML), by
  tracking: each validation recording's reference becomes a desired
  trajectory, the trial's model compensates it, the plant plays the result,
  and the score is the rms over the recordings of the measured tracking error
  (µm, after :data:`TRACK_SKIP_S`). This is what the model is for, and it
  ranks settings where the modelling error does not (on the short-stroke
  preset the settings with the lowest modelling error tracked worse than the
  defaults; ``benchmarks/tune_preset.py``).

Trial 0 is the default settings (:data:`DEFAULTS`, those of ``piezotrack
train``), enqueued before the search, so the best trial is never worse than
the defaults on the validation recording. Optuna (its TPE sampler, seeded)
proposes the others; up to one trial per Ray CPU runs at once and the search
stops after ``trials`` trials.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import os
import tempfile
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from piezotrack.errors import ConfigError, DataError
from piezotrack.learn.defaults import (
    DEFAULT_EPOCHS,
    DEFAULT_LR,
    DEFAULT_MODEL_RATE_HZ,
    DEFAULT_WINDOW_MS,
    default_stroke,
)

__all__ = ["DEFAULTS", "SPACE", "TRACK_SKIP_S", "TuneResult", "TuneSpace", "fit_and_score", "tracking_score", "tune"]

log = logging.getLogger(__name__)

#: The settings of trial 0: ``piezotrack train``'s defaults (read from them, so the two cannot drift).
DEFAULTS: Mapping[str, Any] = {
    "past_ms": DEFAULT_WINDOW_MS,
    "future_ms": DEFAULT_WINDOW_MS,
    "model_rate_hz": DEFAULT_MODEL_RATE_HZ,
    "hidden": 64,
    "layers": 2,
    "epochs": DEFAULT_EPOCHS,
    "lr": DEFAULT_LR,
}


@dataclasses.dataclass(frozen=True)
class TuneSpace:
    """The search space: choices of each setting (``lr`` is searched log-uniformly in ``lr_range``).

    Model rates that do not divide the loop rate are left out at search time.
    """

    past_ms: tuple[float, ...] = (2.0, 4.0, 8.0, 12.0, 16.0)
    future_ms: tuple[float, ...] = (2.0, 4.0, 8.0, 12.0, 16.0)
    model_rate_hz: tuple[float, ...] = (500.0, 1000.0, 2000.0)
    hidden: tuple[int, ...] = (16, 32, 64, 96)
    layers: tuple[int, ...] = (1, 2, 3)
    epochs: tuple[int, ...] = (20, 40, 60, 80, 120, 160)
    lr_range: tuple[float, float] = (1e-3, 1e-2)


#: The default search space.
SPACE = TuneSpace()

#: Start of each tracked validation trajectory left out of the tracking score, s (the
#: excitation starts at rest, so this is the model's own start-up).
TRACK_SKIP_S = 0.1
#: Seeds of the plant's sensor noise on the tracked validation trajectories (the same for every trial).
TRACK_NOISE_SEED = 7_000

TABLE_COLUMNS = (
    "trial",
    "state",
    *DEFAULTS,
    "val_erms_um",
    "val_emax_um",
    "track_erms_um",
    "score_um",
    "train_s",
    "best",
    "error",
)


@dataclasses.dataclass(frozen=True)
class TuneResult:
    """The search's outcome: the best trial's settings and validation error, trial 0's, every trial's row.

    ``default_model`` is trial 0's model file (``OUT.defaults.ptk``), to hold the tuned model
    against on a test of one's own; None when trial 0 failed. ``best_erms_um`` and
    ``default_erms_um`` are the score the search minimised, ``scored_by``: ``"modelling"``
    (no plant) or ``"tracking"`` (on a plant).
    """

    best_settings: Mapping[str, Any]
    best_erms_um: float
    default_erms_um: float
    rows: tuple[Mapping[str, Any], ...]
    model: Path
    table: Path
    default_model: Path | None = None
    scored_by: str = "modelling"


def _estimator(
    settings: Mapping[str, Any], seed: int, recordings: Sequence[Any], within: tuple[float, float] | None = None
) -> Any:
    from piezotrack.learn.closed_lstm import ClosedLSTM
    from piezotrack.learn.features import Timing
    from piezotrack.learn.training import TrainConfig

    return ClosedLSTM(
        hidden=int(settings["hidden"]),
        layers=int(settings["layers"]),
        timing=Timing(
            model_rate_hz=float(settings["model_rate_hz"]),
            past_ms=float(settings["past_ms"]),
            future_ms=float(settings["future_ms"]),
        ),
        train=TrainConfig(epochs=int(settings["epochs"]), lr=float(settings["lr"]), seed=seed),
        stroke_um=default_stroke([r["reference"] for r in recordings], within=within),
    )


def tracking_score(method: Any, plant_config: Any, validation: Sequence[Any]) -> float:
    """Rms over ``validation`` of the measured error tracking each recording's reference on the plant, µm.

    Each recording's ``reference`` is the desired trajectory; ``method`` (a fitted
    Closed-LSTM) compensates it and a fresh twin of ``plant_config`` plays it, its
    sensor noise seeded per recording (the same for every trial). The first
    :data:`TRACK_SKIP_S` are left out. A trajectory outside the model's training
    envelope is tracked anyway (the score then says how well it extrapolates).
    """
    import numpy as np

    from piezotrack.experiments.stages import score
    from piezotrack.trajectory import Trajectory
    from piezotrack.twin import TwinPlant

    plant = TwinPlant(plant_config)
    squares = []
    for j, rec in enumerate(validation):
        desired = Trajectory(rec.dt, {"desired": np.asarray(rec["reference"], dtype=float)}, name=f"validation {j}")
        plant.reset(seed=TRACK_NOISE_SEED + j)
        s = score(method, plant, desired, skip_s=TRACK_SKIP_S, tail_s=0.0, notes=[])
        squares.append(s.errors.erms_um**2)
    return float(np.sqrt(np.mean(squares)))


def fit_and_score(
    settings: Mapping[str, Any],
    recordings: Sequence[Any],
    validation: Sequence[Any],
    seed: int = 0,
    plant_config: Any = None,
) -> dict[str, Any]:
    """Train on ``recordings`` with ``settings``; the validation scores and the model file's bytes.

    ``score_um`` is the tracking score on ``plant_config`` (:func:`tracking_score`) when one
    is given, else the validation modelling error. A setting that cannot be trained is
    returned as ``{"error": ...}`` (never raised).
    """
    from piezotrack.learn.feature_evaluation import modelling_on
    from piezotrack.learn.model_file import save_model
    from piezotrack.methods.contract import fit_method

    start = time.perf_counter()
    within = None if plant_config is None else plant_config.limits.motion.stroke_um
    try:
        est = fit_method(_estimator(settings, seed, recordings, within), recordings=recordings)
        errors, _ = modelling_on(est, list(validation))
        track = math.nan if plant_config is None else tracking_score(est, plant_config, validation)
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "model.ptk"
            save_model(path, est.model_)
            blob = path.read_bytes()
    except Exception as exc:  # a bad setting is a failed trial, not a failed search
        return {"error": f"{type(exc).__name__}: {exc}", "train_s": time.perf_counter() - start}
    return {
        "val_erms_um": float(errors.epsrms_um),
        "val_emax_um": float(errors.epsmax_um),
        "track_erms_um": track,
        "score_um": float(errors.epsrms_um) if plant_config is None else track,
        "model": blob,
        "train_s": time.perf_counter() - start,
        "error": "",
    }


def _suggest(trial: Any, space: TuneSpace, rates: Sequence[float]) -> dict[str, Any]:
    return {
        "past_ms": trial.suggest_categorical("past_ms", list(space.past_ms)),
        "future_ms": trial.suggest_categorical("future_ms", list(space.future_ms)),
        "model_rate_hz": trial.suggest_categorical("model_rate_hz", list(rates)),
        "hidden": trial.suggest_categorical("hidden", list(space.hidden)),
        "layers": trial.suggest_categorical("layers", list(space.layers)),
        "epochs": trial.suggest_categorical("epochs", list(space.epochs)),
        "lr": trial.suggest_float("lr", *space.lr_range, log=True),
    }


def _check(trials: int, defaults: Mapping[str, Any], space: TuneSpace, loop_rate_hz: float) -> list[float]:
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise ConfigError(f"trials must be a whole number >= 1 (trial 0 is the defaults), got {trials!r}")
    unknown = sorted(set(defaults) - set(DEFAULTS))
    if unknown:
        raise ConfigError(f"unknown default setting {', '.join(unknown)}; the settings are {', '.join(DEFAULTS)}")
    rates = [
        float(r)
        for r in space.model_rate_hz
        if r <= loop_rate_hz and abs(loop_rate_hz / r - round(loop_rate_hz / r)) < 1e-6
    ]
    if not rates:
        raise ConfigError(
            f"no model rate of the search space {space.model_rate_hz} Hz divides the recordings' "
            f"loop rate {loop_rate_hz:g} Hz"
        )
    start = {**DEFAULTS, **defaults}
    choices = {**{f.name: getattr(space, f.name) for f in dataclasses.fields(space)}, "model_rate_hz": rates}
    for key, value in start.items():
        if key == "lr":
            lo, hi = space.lr_range
            inside = lo <= value <= hi
        else:
            inside = value in choices[key]
        if not inside:
            raise ConfigError(
                f"trial 0's {key} = {value!r} (the defaults) is outside the search space "
                f"({choices[key] if key != 'lr' else space.lr_range}); widen the space or change "
                "the default, so that the search can start from it"
            )
    return rates


def tune(
    recordings: Sequence[Any],
    validation: Sequence[Any],
    out: str | os.PathLike,
    *,
    trials: int,
    space: TuneSpace | None = None,
    defaults: Mapping[str, Any] | None = None,
    seed: int = 0,
    num_cpus: int | None = None,
    address: str | None = None,
    plant: Any = None,
) -> TuneResult:
    """Search Closed-LSTM settings; write the best model to ``out`` and the trials table beside it.

    Parameters
    ----------
    recordings, validation : sequence of Trajectory
        Closed-loop recordings (``reference``, ``actual``) to train on, and the held-out ones to score on.
    out : path-like
        The best model's file (written atomically; ``piezotrack compensate`` reads it); the table
        goes to ``OUT.trials.csv`` and trial 0's model (the defaults) to ``OUT.defaults.ptk``
        (``OUT`` less its suffix).
    trials : int
        Trials in all, trial 0 (the defaults) included.
    space : TuneSpace, optional
        The search space (default :data:`SPACE`).
    defaults : mapping, optional
        Trial 0's settings, over :data:`DEFAULTS`.
    seed : int
        Seeds the sampler and every training.
    num_cpus, address
        As :func:`piezotrack.sweep.engine.ensure_ray`.
    plant : PlantConfig, optional
        The plant the recordings were made on (a twin configuration, at their sample rate):
        trials are then scored by tracking the validation references on it
        (:func:`tracking_score`) instead of by the modelling error, and each model's stroke
        stays inside the plant's, as ``piezotrack train --plant``.
    """
    from piezotrack.sweep.engine import ensure_ray, require_ray

    require_ray("tune")
    optuna = _optuna()
    space = SPACE if space is None else space
    recordings, validation = list(recordings), list(validation)
    _check_recordings(recordings, validation, plant)
    start = {**DEFAULTS, **(defaults or {})}
    rates = _check(trials, defaults or {}, space, recordings[0].rate_hz)
    ray = ensure_ray(num_cpus=num_cpus, address=address)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(direction="minimize", sampler=optuna.samplers.TPESampler(seed=seed))
    study.enqueue_trial(dict(start), skip_if_exists=False)
    search = _Search(study, optuna.trial.TrialState.FAIL)
    search.run(ray, trials, space, rates, recordings, validation, seed, plant)
    rows, best = search.rows, search.best
    if best is None:
        raise DataError(f"every one of the {trials} tune trials failed; the first: {rows[0]['error']}")
    out = Path(out)
    default_model = _write_models(out, best[1], search.default_blob)
    for row in rows:
        row["best"] = row["trial"] == best[3]
    table = _write_table(out.with_name(out.name + ".trials.csv"), rows)
    default_row = rows[0]
    return TuneResult(
        dict(best[2]),
        float(best[0]),
        float(default_row["score_um"]),
        tuple(rows),
        out,
        table,
        default_model,
        "modelling" if plant is None else "tracking",
    )


def _optuna() -> Any:
    """The ``optuna`` module, or the error that says how to install it."""
    try:
        import optuna
    except ImportError:
        from piezotrack.sweep.engine import INSTALL_HINT, RayMissingError

        raise RayMissingError(
            f"tune searches with Optuna, which is not installed; install the extra: {INSTALL_HINT}"
        ) from None
    return optuna


def _check_recordings(recordings: Sequence[Any], validation: Sequence[Any], plant: Any) -> None:
    """Refuse no recordings, recordings at several rates, and a plant at another rate than theirs."""
    if not recordings or not validation:
        raise DataError("tune needs at least one training and one validation recording")
    rates_hz = {round(r.rate_hz, 6) for r in [*recordings, *validation]}
    if len(rates_hz) > 1:
        raise DataError(f"the recordings have different sample rates {sorted(rates_hz)} Hz; tune on one rate")
    if plant is not None and abs(plant.sampling.rate_hz - recordings[0].rate_hz) > 1e-6 * plant.sampling.rate_hz:
        raise DataError(
            f"the recordings are sampled at {recordings[0].rate_hz:g} Hz and the plant's loop runs at "
            f"{plant.sampling.rate_hz:g} Hz; score on the plant they were recorded on"
        )


#: The scores of a trial's row, NaN where it failed.
_SCORES = ("val_erms_um", "val_emax_um", "track_erms_um", "score_um")


class _Search:
    """The ask-and-tell loop: up to one trial per Ray CPU at once; the rows, the best trial
    (score, model, settings, number) and trial 0's model."""

    def __init__(self, study: Any, failed: Any) -> None:
        self.study = study
        self.failed = failed  # optuna's TrialState.FAIL
        self.rows: list[dict[str, Any]] = []
        self.best: tuple[float, bytes, dict, int] | None = None
        self.default_blob: bytes | None = None

    def run(
        self,
        ray: Any,
        trials: int,
        space: TuneSpace,
        rates: Sequence[float],
        recordings: Sequence[Any],
        validation: Sequence[Any],
        seed: int,
        plant: Any,
    ) -> None:
        """Run ``trials`` trials on the Ray workers; the rows end sorted by trial number."""
        workers = max(1, int(ray.cluster_resources().get("CPU", 1)))
        remote = ray.remote(num_cpus=1, max_retries=1)(fit_and_score)
        data, held = ray.put(recordings), ray.put(validation)
        pending: dict[Any, tuple[Any, dict]] = {}
        asked = 0
        while asked < trials or pending:
            while asked < trials and len(pending) < workers:
                trial = self.study.ask()
                settings = _suggest(trial, space, rates)  # trial 0: the enqueued defaults
                pending[remote.remote(settings, data, held, seed, plant)] = (trial, settings)
                asked += 1
            ready, _ = ray.wait(list(pending), num_returns=1)
            trial, settings = pending.pop(ready[0])
            try:
                result = ray.get(ready[0])
            except Exception as exc:  # the worker died past its retry
                result = {"error": f"{type(exc).__name__}: {str(exc).splitlines()[0]}", "train_s": math.nan}
            self.rows.append(self._tell(trial, settings, result))
        self.rows.sort(key=lambda r: r["trial"])

    def _tell(self, trial: Any, settings: dict[str, Any], result: Mapping[str, Any]) -> dict[str, Any]:
        """Give the study a trial's score (or its failure), keep the best, and return its row."""
        row = {
            "trial": trial.number,
            **settings,
            "train_s": result.get("train_s", math.nan),
            "error": result.get("error", ""),
            "best": False,
        }
        if result.get("error"):
            self.study.tell(trial, state=self.failed)
            row.update(state="failed", **dict.fromkeys(_SCORES, math.nan))
            log.warning("tune trial %d failed: %s", trial.number, result["error"])
            return row
        self.study.tell(trial, result["score_um"])
        row.update(state="ok", **{k: result[k] for k in _SCORES})
        if self.best is None or result["score_um"] < self.best[0]:
            self.best = (result["score_um"], result["model"], settings, trial.number)
        if trial.number == 0:
            self.default_blob = result["model"]
        return row


def _write_models(out: Path, best: bytes, default_blob: bytes | None) -> Path | None:
    """Write the best model to ``out`` and trial 0's beside it (``OUT.defaults.ptk``); returns the latter's path."""
    from piezotrack.io.atomic import atomic_write_bytes

    atomic_write_bytes(out, best)
    if default_blob is None:
        return None
    default_model = out.with_name(out.stem + ".defaults" + out.suffix)
    atomic_write_bytes(default_model, default_blob)
    return default_model


def _write_table(path: Path, rows: Sequence[Mapping[str, Any]]) -> Path:
    import csv
    import io

    from piezotrack.io.atomic import atomic_write_text

    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(TABLE_COLUMNS)
    for row in rows:
        writer.writerow(
            [
                ""
                if isinstance(row.get(c), float) and not math.isfinite(row[c])
                else (f"{row[c]:.6g}" if isinstance(row.get(c), float) else row.get(c, ""))
                for c in TABLE_COLUMNS
            ]
        )
    atomic_write_text(path, buffer.getvalue())
    return path
