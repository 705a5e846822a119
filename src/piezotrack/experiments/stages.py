"""The stages every experiment is built from: record, train, score, tabulate.

An experiment (``demo``, ``features-compare``, ``networks``, ``reproduce``)
is a preset: it chooses sizes and seeds and calls these stages in order.

* :func:`modelling_stage` — fit several inverse models (directly or through
  a :class:`~piezotrack.experiments.model_cache.ModelCache`) and compare their
  modelling errors on the same tests (Table 2, Fig. 13);
* :func:`score` — one method (or plain PID) on a plant and a desired
  trajectory: its run and its measured and true errors;
* :func:`sine_tests` — Table 3: every method on the paper's sines, and
  :func:`table3_markdown` its table beside the paper's.

Reports are written with :func:`piezotrack.io.atomic.atomic_write_text` and
:func:`piezotrack.experiments.report_html.write_html`.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from collections.abc import Callable, Iterable, Mapping
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from piezotrack.analysis.metrics import AT_LIMIT_WARN_SHARE, TrackingErrors, share_at_limits, tracking_errors
from piezotrack.baselines import pid
from piezotrack.envelope import TAIL_S, Envelope, Scenario
from piezotrack.errors import EnvelopeError
from piezotrack.experiments import paper
from piezotrack.experiments.seed_stats import METRICS, SeedTable, sine_key
from piezotrack.learn.closed_lstm import ClosedLSTM
from piezotrack.learn.feature_evaluation import ModellingComparison, evaluate_modelling
from piezotrack.methods import fit_method
from piezotrack.trajectory import Trajectory
from piezotrack.twin import PlantConfig, presets

__all__ = [
    "PID",
    "TAIL_S",
    "Score",
    "SineTest",
    "modelling_stage",
    "run_reference",
    "score",
    "sine_desired",
    "sine_tests",
    "table3_markdown",
]

log = logging.getLogger(__name__)

#: The envelope of the sines when no plant config is given: the reference twin's, on which the
#: paper's 0..60 µm tests run unchanged. (TAIL_S, the tail past a test's scored part, is the envelope's.)
PAPER_ENVELOPE = Envelope.from_stroke((-5.0, 65.0))

#: The name under which :func:`score` and :func:`sine_tests` run the reference unchanged.
PID = "PID"


def modelling_stage(
    estimators: Mapping[str, ClosedLSTM],
    tests: list[Trajectory],
    fit: Callable[[str, ClosedLSTM], ClosedLSTM],
    *,
    settings: Mapping[str, Any] | None = None,
    progress: bool = False,
    desc: str = "models",
) -> ModellingComparison:
    """Fit each estimator with ``fit(name, estimator)`` and compare their modelling errors.

    ``fit`` trains (or loads from a cache) and returns the fitted estimator;
    the time it took is kept per model in the result's ``train_s``. With
    ``progress``, a progress bar named ``desc`` counts the models.
    """
    fitted, train_s = {}, {}
    for name, est in tqdm(estimators.items(), desc=desc, disable=not progress, leave=False):
        start = time.perf_counter()
        fitted[name] = fit(name, est)
        train_s[name] = time.perf_counter() - start
    return evaluate_modelling(fitted, tests, settings=dict(settings or {}), train_s=train_s)


def sine_desired(omega: float, rate_hz: float, periods: int, config: PlantConfig | None = None) -> Trajectory:
    """The paper's test sine 30 + 30 sin(w t) µm over ``periods`` periods plus :data:`TAIL_S`.

    With ``config``, the sine is mapped to that plant's stroke
    (:func:`piezotrack.twin.presets.scaled_sine`); on a working range of
    0–60 µm it is the paper's own, bit for bit.
    """
    envelope = presets.envelope_of(config) if config is not None else PAPER_ENVELOPE
    return Scenario.paper_sine(envelope, omega, rate_hz=rate_hz, periods=periods, tail_s=TAIL_S).desired


def run_reference(plant: Any, desired: Trajectory) -> Trajectory:
    """Plain PID: the identity method (:class:`~piezotrack.baselines.pid.PID`) on ``plant``."""
    return fit_method(pid.PID()).track(plant, desired)


@dataclasses.dataclass(frozen=True, eq=False)
class Score:
    """One method's run on one desired trajectory and its errors.

    ``errors`` are of the measured output, ``true_errors`` of the true
    position (None where the run has none), both against the desired
    trajectory after ``skip_s`` and before the last :data:`TAIL_S`.
    """

    run: Trajectory
    errors: TrackingErrors
    true_errors: TrackingErrors | None
    skip_s: float
    end: int


def score(
    method: Any,
    plant: Any,
    desired: Trajectory,
    *,
    skip_s: float,
    tail_s: float = TAIL_S,
    allow_extrapolation: bool = False,
    notes: list[str] | None = None,
    what: str = "",
) -> Score:
    """Run ``method`` (None: plain PID) on ``plant`` along ``desired`` and score it.

    Parameters
    ----------
    method : tracking method or None
        A fitted method with ``track(plant, desired)``; None runs the reference unchanged.
    plant : Plant
    desired : Trajectory
        With a ``desired`` signal, µm.
    skip_s : float
        Start left out of the errors (the first period of a sine), s.
    tail_s : float
        End left out (the tail past the evaluated interval), s.
    allow_extrapolation : bool
        Passed to a learned method's ``track``.
    notes : list of str, optional
        If given, a desired trajectory outside a learned method's training
        envelope is tracked anyway (extrapolating) and a note naming ``what``
        is appended; otherwise the :class:`~piezotrack.errors.EnvelopeError`
        propagates.
    """
    if method is None:
        run = run_reference(plant, desired)
    elif allow_extrapolation:
        run = method.track(plant, desired, allow_extrapolation=True)
    else:
        try:
            run = method.track(plant, desired)
        except EnvelopeError as exc:
            if notes is None:
                raise
            where = "; ".join(exc.problems)
            notes.append(
                f"{what or desired.name}: outside its training envelope, compensated anyway (extrapolating): {where}."
            )
            log.info("%s", notes[-1])
            run = method.track(plant, desired, allow_extrapolation=True)
    yd = desired["desired"]
    end = yd.shape[0] - int(round(tail_s / desired.dt))

    def errors(signal: str) -> TrackingErrors:
        return tracking_errors(yd[:end], run[signal][:end], dt=run.dt, skip_s=skip_s)

    true = errors("true") if "true" in run else None
    if notes is not None:
        _note_voltage_limit(plant, run, skip_s, end, notes, what or desired.name)
    return Score(run, errors("actual"), true, float(skip_s), end)


def _note_voltage_limit(plant: Any, run: Trajectory, skip_s: float, end: int, notes: list[str], what: str) -> None:
    """Note a twin run whose voltage sat at a limit: there the error is the stage's reach, not the method's."""
    config = getattr(plant, "config", None)
    if not isinstance(config, PlantConfig) or "voltage" not in run:
        return
    low, high = config.voltage_range()
    share = share_at_limits(run["voltage"][int(round(skip_s / run.dt)) : end], low, high)
    if share >= AT_LIMIT_WARN_SHARE:
        notes.append(
            f"{what}: the commanded voltage sat at the loop's limit ({low:g} or {high:g} V) for "
            f"{share:.0%} of the scored time; there the stage cannot follow the trajectory, so that part "
            "of the error is the stage's reach, not the method's."
        )
        log.info("%s", notes[-1])


@dataclasses.dataclass(frozen=True, eq=False)
class SineTest:
    """Table 3 at one frequency: every method's run and errors.

    ``errors`` are of the measured output, ``true_errors`` of the true
    position, both against the desired sine after the first period (``skip_s``)
    and before the tail (:data:`TAIL_S`).
    """

    omega_rad_s: float
    runs: dict[str, Trajectory]
    errors: dict[str, TrackingErrors]
    true_errors: dict[str, TrackingErrors]
    skip_s: float
    end: int


def sine_tests(
    plant: Any,
    methods: Mapping[str, Any],
    *,
    periods: int,
    omegas: Iterable[float] = paper.SINE_OMEGAS_RAD_S,
    allow_extrapolation: bool = False,
    notes: list[str] | None = None,
    order: Iterable[str] = paper.TABLE3_METHODS,
    config: PlantConfig | None = None,
) -> dict[float, SineTest]:
    """Table 3: plain PID and each fitted method on the paper's sines, on one plant.

    Parameters
    ----------
    plant : Plant
        Reset by the caller; every run continues its noise stream (PID first).
    methods : mapping of str to fitted method
        By the name the table shows (e.g. ``"Closed-LSTM"``).
    periods : int
        Periods of each sine; the first is skipped.
    omegas : iterable of float
        Angular frequencies, rad/s (default: the paper's).
    allow_extrapolation, notes
        As :func:`score`.
    order : iterable of str
        Order of the methods in each result (others follow in the given order).
    config : PlantConfig, optional
        The sines are mapped to this plant's stroke (see :func:`sine_desired`).
    """
    rate = 1 / plant.dt
    ranked = [m for m in order if m == PID or m in methods]
    ranked += [m for m in [PID, *methods] if m not in ranked]
    out = {}
    for w in omegas:
        desired = sine_desired(w, rate, periods, config)
        skip = 2 * np.pi / w
        scores = {PID: score(None, plant, desired, skip_s=skip)}
        for name, method in methods.items():
            scores[name] = score(
                method,
                plant,
                desired,
                skip_s=skip,
                allow_extrapolation=allow_extrapolation,
                notes=notes,
                what=f"{name} at {w:g} rad/s",
            )
        scores = {m: scores[m] for m in ranked}
        end = scores[PID].end
        out[w] = SineTest(
            w,
            {m: s.run for m, s in scores.items()},
            {m: s.errors for m, s in scores.items()},
            {m: s.true_errors for m, s in scores.items()},
            skip,
            end,
        )
    return out


def _number(x: float | None, digits: int = 4) -> str:
    return "—" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{digits}f}"


def table3_markdown(
    sines: Mapping[float, SineTest],
    methods: Iterable[str] = paper.TABLE3_METHODS,
    *,
    unit: str = "µm",
    spread: SeedTable | None = None,
    paper_label: str = "paper",
) -> str:
    """Table 3 as a pipe table: each method's measured errors at each w beside the paper's.

    Parameters
    ----------
    sines : mapping of float to SineTest
        From :func:`sine_tests`.
    methods : iterable of str
        The rows at each frequency, in order (each must be in the tests and in the paper's table).
    unit : str
        How the column heads write µm ("µm" for plain-ASCII output).
    spread : SeedTable, optional
        Figures over several seeds: a method with rows in it is shown as
        ``mean (min–max)`` over its seeds (:meth:`~.seed_stats.Spread.cell`)
        instead of the single run in ``sines``.
    paper_label : str
        Prefix of the paper's columns (e.g. saying they are the paper's rig, for orientation).

    Notes
    -----
    Two average relative errors are shown: the ratio of means sum|e| / sum|yd|,
    which is the figure comparable with the paper's eaver column, and Eq. 20
    taken literally, mean(|e| / |yd|), which the samples near 0 µm dominate
    (see :mod:`piezotrack.analysis.metrics`).
    """
    p_ = paper_label
    rows = [
        f"| w (rad/s) | method | emax ({unit}) | erms ({unit}) | eaver (%), ratio of means | eaver (%), Eq. 20 "
        f"literal | erms, true position ({unit}) | {p_} emax | {p_} erms | {p_} eaver |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    names = list(methods)
    for w, test in sines.items():
        for m in names:
            p = paper.TABLE3[w][m]
            if spread is not None and spread.has(sine_key(w), m):
                digits = (4, 4, 2, 2, 4)
                cells = [spread.spread(sine_key(w), m, k).cell(d) for k, d in zip(METRICS, digits, strict=True)]
            else:
                e, true = test.errors[m], test.true_errors[m]
                cells = [
                    _number(e.emax_um),
                    _number(e.erms_um),
                    _number(e.eaver_ratio_of_means_percent, 2),
                    _number(e.eaver_percent, 2),
                    _number(true.erms_um if true else None),
                ]
            rows.append(f"| {w:g} | {m} | " + " | ".join(cells) + f" | {p[0]:.4f} | {p[1]:.4f} | {p[2]:.2f} |")
    return "\n".join(rows)
