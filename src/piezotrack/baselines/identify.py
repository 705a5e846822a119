"""Identify an open-loop feed-forward model from voltage/position recordings, save and load it.

Open-loop recordings (``voltage`` in V and the measured ``actual`` in µm,
uniformly sampled) are the most common piezo data set. Two models map a
desired position trajectory to the amplifier voltage that produces it:

* ``"pi"`` — a Prandtl-Ishlinskii model (:class:`PrandtlIshlinskii`) fitted
  on all recordings at once, used through its analytic inverse;
* ``"open_lstm"`` — an :class:`~piezotrack.baselines.open_lstm.OpenLSTM`
  network trained on the recordings.

:func:`identify` fits either, :func:`save_feedforward` writes it as a model
file (``maps`` ``"position->voltage"``) and :func:`load_feedforward` reads
any feed-forward model file back as a :class:`FeedForwardModel`. A
closed-loop inverse (``piezotrack train``) is refused there, naming
``piezotrack compensate``. Both feed-forwards are clamped by default to the
voltage range they were fitted on.
"""

from __future__ import annotations

import dataclasses
import logging
import os
from collections.abc import Sequence
from typing import Any

import numpy as np

from piezotrack.baselines.open_lstm import END_STATES, OpenLSTM
from piezotrack.baselines.open_lstm import METHOD as OPEN_LSTM
from piezotrack.baselines.pi_model_file import KIND as PI_KIND
from piezotrack.baselines.pi_model_file import load_pi_model, save_pi_model
from piezotrack.baselines.prandtl_ishlinskii import PrandtlIshlinskii, inverse_parameters
from piezotrack.errors import ConfigError, DataError
from piezotrack.learn.data_health import HealthReport, assess_recording
from piezotrack.learn.features import FeatureSpec
from piezotrack.learn.model_file import MAPS_VOLTAGE, check_maps, load_model, read_description, save_model
from piezotrack.learn.simple_inverses import (
    FIR,
    TRIVIAL,
    ValidationTable,
    fit_fir_inverse,
    fit_gain_offset,
    score_inverses,
)
from piezotrack.learn.training import low_pass
from piezotrack.methods.contract import fit_method
from piezotrack.registry_names import IDENTIFY_METHODS, identify_method_name
from piezotrack.trajectory import Trajectory

__all__ = [
    "EXPLAINS_NOTHING",
    "FeedForwardModel",
    "Identification",
    "identify",
    "identify_open_loop",
    "load_feedforward",
    "pi_thresholds",
    "save_feedforward",
]

log = logging.getLogger(__name__)

#: A fit whose residual rms is at least this share of the signal's own rms (about its mean) explains nothing.
EXPLAINS_NOTHING = 0.9
#: Preview and history of the FIR inverse of the validation table, s (each side; 1..40 samples).
FIR_PREVIEW_S = 0.004


def pi_thresholds(voltages: Sequence[np.ndarray], operators: int = 10) -> tuple[float, ...]:
    """Play thresholds 0, R/m, ..., (m-1)R/m V with R the largest |voltage| of the recordings.

    For a 0..150 V actuator this is the default 0, 15, ..., 135 V; a bipolar
    ±150 V one gets the same, an actuator of ±10 V thresholds up to 9 V.
    """
    if int(operators) != operators or not 1 <= operators <= 1000:
        raise ConfigError(f"operators must be a whole number in 1..1000, got {operators!r}")
    reach = max(float(np.max(np.abs(v))) for v in voltages)
    if not reach > 0:
        raise DataError("every recorded voltage is 0 V; identification needs a voltage excitation")
    return tuple(reach * i / operators for i in range(int(operators)))


def _check_recordings(recordings: Sequence[Trajectory]) -> None:
    if not recordings:
        raise DataError("no open-loop recordings to identify from")
    for rec in recordings:
        missing = [name for name in ("voltage", "actual") if name not in rec]
        if missing:
            raise DataError(
                f"recording {rec.name or '(unnamed)'} has no {', '.join(missing)}; open-loop identification "
                "needs voltage_V and actual_um columns"
            )
        if not np.isclose(rec.dt, recordings[0].dt, rtol=1e-6):
            raise DataError(
                f"recording {rec.name} is sampled at {rec.rate_hz:g} Hz, the first at {recordings[0].rate_hz:g} Hz; "
                "identify on recordings of one rate"
            )


@dataclasses.dataclass(frozen=True)
class Identification:
    """What :func:`identify_open_loop` fitted, on which samples, and how it scored.

    Attributes
    ----------
    model : PrandtlIshlinskii or OpenLSTM
        The fitted feed-forward model.
    method : str
        ``"pi"``, ``"open_lstm"`` or ``"linear"``.
    spans : tuple of str
        One line per recording: what was left out (a leading rest, steps with ringing)
        and which seconds were fitted, e.g. "left out 0.00-3.42 s: rest, then a -87 V
        step with ringing; fitting 3.42-7.00 s".
    validation : ValidationTable or None
        The learned inverse against the simple ones on held-out time blocks, in V
        (None when no recording was long enough to hold a block out).
    warnings : tuple of str
        Findings that did not stop the fit (a loop of the wrong orientation accepted, ...).
    health : tuple of HealthReport
        The data-health findings, one per recording.
    choice : str
        Where several feature windows were tried (``feature_choices``): which one was kept
        and each one's validation error; "" otherwise.
    """

    model: Any
    method: str
    spans: tuple[str, ...]
    validation: ValidationTable | None
    warnings: tuple[str, ...]
    health: tuple[HealthReport, ...]
    choice: str = ""

    def summary(self, recordings: int) -> str:
        """One line on what was fitted on ``recordings`` recordings and how well it fits them."""
        fitted = self.model
        if self.method == "pi":
            lo, hi = fitted.voltage_range_
            return (
                f"identified a PI model ({fitted.weights_.size} operators) on {recordings} recordings: "
                f"residual {fitted.rms_residual_:.3g} µm rms of {fitted.position_rms_:.3g} µm; "
                f"voltages {lo:.4g}..{hi:.4g} V"
            )
        h = fitted.history_
        lo, hi = fitted.model_.meta["voltage_V"]
        name = "the linear inverse" if self.method == "linear" else "Open-LSTM"
        return (
            f"trained {name} on {recordings} recordings: validation loss untrained "
            f"{h.get('initial_val_loss', float('nan')):.3e}, best {h['best_val_loss']:.3e} at epoch "
            f"{h['best_epoch']}; voltages {lo:.4g}..{hi:.4g} V"
        )

    def meta(self) -> dict[str, Any]:
        """JSON-able description of the fit for the model file's ``meta``."""
        out: dict[str, Any] = {"spans": list(self.spans), "warnings": list(self.warnings)}
        if self.validation is not None:
            out["validation"] = self.validation.to_dict()
        return out


def _time(rec: Trajectory, k: int) -> float:
    return rec.t0 + k * rec.dt


def _fit_starts(
    recordings: Sequence[Trajectory], skip_s: float, keep_transients: bool
) -> tuple[list[int], list[str], list[HealthReport]]:
    """Where each recording's fitted part starts, a line saying so, and the health reports."""
    starts, lines, reports = [], [], []
    for rec in recordings:
        report = assess_recording(rec)
        reports.append(report)
        start = int(round(skip_s / rec.dt))
        lead = report.leading
        label = f"{rec.name}: " if rec.name and len(recordings) > 1 else ""
        if lead is not None and lead.found and not keep_transients and lead.start > start:
            line = f"{label}left out {lead.description}"
            start = lead.start
        elif lead is not None and lead.found and keep_transients:
            line = f"{label}kept {lead.description} (keep_transients)"
        elif start:
            line = f"{label}left out {_time(rec, 0):.2f}-{_time(rec, start):.2f} s (skip)"
        else:
            line = f"{label}nothing left out"
        if start >= rec.n - 10:
            raise DataError(
                f"recording {rec.name or '(unnamed)'}: nothing left to fit after {_time(rec, start):.2f} s "
                f"({rec.duration:.2f} s recorded); lower skip or record a longer excitation"
            )
        starts.append(start)
        lines.append(line)
    return starts, lines, reports


def _validation_block(rec: Trajectory, start: int, fraction: float) -> tuple[int, int] | None:
    """The time block of ``rec[start:]`` held out for validation: ``fraction`` of it, placed (among 5
    candidates) where its voltage covers most of the fitted part's range, latest first on ties."""
    length = rec.n - start
    size = int(round(fraction * length))
    if size < 50 or length - size < 100:
        return None
    u = np.asarray(rec["voltage"], float)[start:]
    span = max(float(np.ptp(u)), 1e-12)
    best, best_cover = None, -1.0
    for a in np.linspace(length - size, 0, 5).astype(int):
        cover = float(np.ptp(u[a : a + size])) / span
        if cover > best_cover + 0.02:
            best, best_cover = int(a), cover
    return start + best, start + best + size


def _explains_nothing(residual_rms: float, signal_rms: float, what: str, unit: str) -> None:
    if signal_rms > 0 and residual_rms >= EXPLAINS_NOTHING * signal_rms:
        raise DataError(
            f"the {what} explains nothing: its residual is {residual_rms:.4g} {unit} rms against the signal's own "
            f"{signal_rms:.4g} {unit} rms about its mean; check that the voltage and displacement columns are the "
            "right ones (--map), of the same axis, in the right units, and that the voltage drove the actuator"
        )


def _fir_taps(dt: float) -> int:
    return int(np.clip(round(FIR_PREVIEW_S / dt), 1, 40))


def identify_open_loop(
    recordings: Sequence[Trajectory],
    method: str,
    *,
    operators: int = 10,
    skip_s: float = 0.0,
    keep_transients: bool = False,
    accept_orientation: bool = False,
    validation_fraction: float = 0.2,
    open_lstm: dict[str, Any] | None = None,
    feature_choices: Sequence[FeatureSpec] = (),
    progress: bool = False,
) -> Identification:
    """Fit a feed-forward model on open-loop recordings, checking the data and scoring the fit.

    Before fitting, each recording is assessed (:func:`~piezotrack.learn.data_health.assess_recording`):
    a leading rest and steps with ringing are left out of the fit (the PI operators still run
    through them from rest, so their state stays known) unless ``keep_transients``; a loop of
    the wrong orientation (output leading input, swapped columns, an inverted sign) is refused
    unless ``accept_orientation`` (then a warning). ``validation_fraction`` of each
    recording's fitted part, a time block chosen for voltage coverage, is held out and the
    model is scored there against a least-squares gain and offset, a least-squares FIR
    inverse with preview (fitted on the same samples) and, beside an Open-LSTM, a PI
    inverse. A fit whose residual is at least :data:`EXPLAINS_NOTHING` of the signal's
    own rms is an error.

    Parameters
    ----------
    recordings : sequence of Trajectory
        With ``voltage`` (V) and ``actual`` (µm), all at one rate.
    method : {"pi", "open_lstm", "linear"}
        (``"open-lstm"``, the older spelling, is read as ``"open_lstm"``)
        ``"linear"`` is an Open-LSTM of the linear network (a least-squares map of the window).
    operators : int
        PI: number of play operators (thresholds from :func:`pi_thresholds`).
    skip_s : float
        Leading seconds of each recording left out of the fit (at least; a detected rest and
        steps are left out beyond them).
    keep_transients, accept_orientation : bool
    validation_fraction : float
        Share of each recording's fitted part held out, in [0, 0.5); 0: none.
    open_lstm : dict, optional
        Open-LSTM: keyword arguments of :class:`OpenLSTM` (network size, features, train, ...).
    feature_choices : sequence of FeatureSpec
        Open-LSTM and linear: feature windows to try in place of ``open_lstm["features"]``.
        Each is trained, and the one with the lowest validation error is kept (reported in
        :attr:`Identification.choice`); without validation blocks, the first is kept.
    progress : bool
        Open-LSTM: show the training progress bar.
    """
    _check_recordings(recordings)
    method = identify_method_name(method)
    if method not in IDENTIFY_METHODS:
        raise ConfigError(f"unknown identification method {method!r}; choose one of {', '.join(IDENTIFY_METHODS)}")
    if not (np.isfinite(skip_s) and skip_s >= 0):
        raise ConfigError(f"skip_s must be a number of seconds >= 0, got {skip_s!r}")
    if not 0 <= validation_fraction < 0.5:
        raise ConfigError(f"validation_fraction must be in [0, 0.5), got {validation_fraction!r}")
    recordings = [r if r.name else dataclasses.replace(r, name=f"#{i}") for i, r in enumerate(recordings)]
    starts, spans, reports = _fit_starts(recordings, skip_s, keep_transients)
    warnings: list[str] = []
    for rec, report in zip(recordings, reports, strict=True):
        o = report.orientation
        if o is not None and o.found:
            if not accept_orientation:
                raise DataError(
                    f"recording {rec.name}: {o.description}; check the columns (--map) and the signs, or fit "
                    "it anyway with accept_orientation=True",
                    suggest={"accept_orientation": ""},
                )
            warnings.append(f"{rec.name}: {o.description} (accepted)")
            log.warning("%s: %s (accepted)", rec.name, o.description)
    # the fitted samples (True) and the validation blocks
    fit_masks, val_masks, blocks = [], [], []
    for rec, start in zip(recordings, starts, strict=True):
        fit = np.zeros(rec.n, bool)
        fit[start:] = True
        val = np.zeros(rec.n, bool)
        block = _validation_block(rec, start, validation_fraction) if validation_fraction else None
        if block is not None:
            val[block[0] : block[1]] = True
            fit &= ~val
            blocks.append(f"{rec.name} {_time(rec, block[0]):.2f}-{_time(rec, block[1]):.2f} s")
        fit_masks.append(fit)
        val_masks.append(val)
    for i, (rec, start) in enumerate(zip(recordings, starts, strict=True)):
        held = f" (validating on {blocks_of(val_masks[i], rec)})" if val_masks[i].any() else ""
        spans[i] += f"; fitting {_time(rec, start):.2f}-{_time(rec, rec.n):.2f} s{held}"
    volts = [np.asarray(r["voltage"], float) for r in recordings]
    actual = [np.asarray(r["actual"], float) for r in recordings]
    pi = PrandtlIshlinskii(pi_thresholds(volts, operators))
    pi.fit_many(volts, actual, masks=fit_masks)
    pi.loop_dt_ = recordings[0].dt
    choice, validation = "", None
    validate, held_out = any(m.any() for m in val_masks), "; ".join(blocks)
    if method == "pi":
        log.info("PI model: weights %s µm/V, residual %.3f µm rms", np.round(pi.weights_, 4), pi.rms_residual_)
        _explains_nothing(pi.rms_residual_, pi.position_rms_, "PI model", "µm")
        if not pi.weights_[0] > 0:
            inverse_parameters(pi.weights_, pi.thresholds_)  # raises the explanation
        model: Any = pi
        if validate:
            validation = _validate(pi, method, pi, recordings, fit_masks, val_masks, held_out)
    else:
        settings = dict(open_lstm or {})
        if method == "linear":
            settings["network"] = "linear"
        pieces = _pieces(recordings, fit_masks)
        if not pieces:
            raise DataError("no fitted stretch of the recordings is long enough to train on; record longer")
        tried = []
        for spec in feature_choices or [settings.get("features")]:
            candidate = fit_method(OpenLSTM(**{**settings, "features": spec}), recordings=pieces, progress=progress)
            table = _validate(candidate, method, pi, recordings, fit_masks, val_masks, held_out) if validate else None
            tried.append((candidate, table))
            if table is None:
                break  # no validation block to choose on: the first window
        model, validation = min(tried, key=lambda c: c[1].learned.rms_error if c[1] is not None else 0.0)
        choice = _window_choice(model, tried, len(feature_choices)) if len(feature_choices) > 1 else ""
    if validation is not None:
        if validation.learned.percent_of_rms >= 100 * EXPLAINS_NOTHING:
            _explains_nothing(
                validation.learned.rms_error, validation.target_rms, f"{validation.learned.name} (on validation)", "V"
            )
    return Identification(model, method, tuple(spans), validation, tuple(warnings), tuple(reports), choice)


def _window_ms(model: OpenLSTM) -> str:
    """The model's past and future window, ms, e.g. '40,40 ms'."""
    spec = model.model_.spec
    step_ms = 1e3 * model.model_.loop_dt * spec.decimation
    return f"{spec.past * step_ms:g},{spec.future * step_ms:g} ms"


def _window_choice(kept: OpenLSTM, tried: list[tuple[OpenLSTM, ValidationTable | None]], offered: int) -> str:
    """One line: the window kept and what each one tried scored on validation."""
    if tried[0][1] is None:
        return f"window: {_window_ms(kept)} (no validation block to choose among {offered} windows on)"
    scores = ", ".join(f"{_window_ms(m)} {t.learned.rms_error:.4g} {t.unit}" for m, t in tried if t is not None)
    return f"window: {_window_ms(kept)}, the lowest validation error of those tried ({scores} rms)"


def blocks_of(mask: np.ndarray, rec: Trajectory) -> str:
    """The time spans where ``mask`` is True, e.g. '5.60-7.00 s'."""
    m = np.concatenate([[False], mask, [False]]).astype(np.int8)
    edges = np.flatnonzero(np.diff(m))
    return ", ".join(f"{_time(rec, a):.2f}-{_time(rec, b):.2f} s" for a, b in zip(edges[::2], edges[1::2], strict=True))


def _pieces(recordings: Sequence[Trajectory], masks: Sequence[np.ndarray]) -> list[Trajectory]:
    """The contiguous fitted stretches of each recording, as recordings (the shortest left out)."""
    out = []
    for rec, mask in zip(recordings, masks, strict=True):
        m = np.concatenate([[False], mask, [False]]).astype(np.int8)
        edges = np.flatnonzero(np.diff(m))
        for j, (a, b) in enumerate(zip(edges[::2], edges[1::2], strict=True)):
            if b - a >= max(200, 0.1 * rec.n):
                out.append(dataclasses.replace(rec[int(a) : int(b)], name=f"{rec.name}[{j}]"))
    return out


def _validate(
    model: Any,
    method: str,
    pi: PrandtlIshlinskii,
    recordings: Sequence[Trajectory],
    fit_masks: list[np.ndarray],
    val_masks: list[np.ndarray],
    held_out: str,
) -> ValidationTable:
    """The learned inverse, the PI inverse, the trivial and the FIR inverse on the validation blocks, in V."""
    volts = [np.asarray(r["voltage"], float) for r in recordings]
    actual = [np.asarray(r["actual"], float) for r in recordings]
    taps = _fir_taps(recordings[0].dt)
    gain = fit_gain_offset(actual, volts, masks=fit_masks)
    fir = fit_fir_inverse(actual, volts, past=taps, future=taps, masks=fit_masks)
    # the PI inverse over each whole recording: its operators start from rest with the recording
    pi_v = [
        np.clip(pi.inverse(y), *pi.voltage_range_) if pi.weights_[0] > 0 else np.full(y.size, np.nan) for y in actual
    ]
    notes = {
        TRIVIAL: "gain and offset, voltage from displacement",
        FIR: f"least squares, {taps} past and {taps} future samples",
    }
    if method == "pi":
        preds = {"PI inverse": pi_v}
        notes["PI inverse"] = f"PI model residual {pi.rms_residual_:.3g} µm rms on the fitted samples"
    else:
        name = "linear" if method == "linear" else "Open-LSTM"
        filt = model.input_filter_hz
        # the window's preview needs samples that exist: the last ones of a recording are not scored
        trim = model.model_.spec.future * model.model_.spec.decimation
        val_masks = [np.concatenate([m[: max(m.size - trim, 0)], np.zeros(min(trim, m.size), bool)]) for m in val_masks]
        lstm_v = [model.voltage_of(low_pass(y, r.dt, filt)) for y, r in zip(actual, recordings, strict=True)]
        preds = {name: lstm_v, "PI inverse": pi_v}
        h = model.history_
        notes[name] = (f"on the displacement low-passed at {filt:g} Hz; " if filt else "") + (
            f"validation loss untrained {h.get('initial_val_loss', float('nan')):.3g}, "
            f"best {h.get('best_val_loss', float('nan')):.3g}"
        )
    preds[TRIVIAL] = [gain.predict(y) for y in actual]
    preds[FIR] = [fir.predict(y) for y in actual]
    return score_inverses(preds, volts, "V", val_masks, held_out=held_out, notes=notes)


def identify(
    recordings: Sequence[Trajectory],
    method: str,
    *,
    operators: int = 10,
    skip_s: float = 0.0,
    open_lstm: dict[str, Any] | None = None,
    progress: bool = False,
    **checks: Any,
) -> PrandtlIshlinskii | OpenLSTM:
    """Fit a feed-forward model on open-loop recordings: :func:`identify_open_loop`'s model.

    Parameters as :func:`identify_open_loop` (``checks``: its ``keep_transients``,
    ``accept_orientation`` and ``validation_fraction``; without validation by default).
    """
    checks.setdefault("validation_fraction", 0.0)
    return identify_open_loop(
        recordings, method, operators=operators, skip_s=skip_s, open_lstm=open_lstm, progress=progress, **checks
    ).model


def save_feedforward(
    path: str | os.PathLike, fitted: PrandtlIshlinskii | OpenLSTM, *, meta: dict | None = None
) -> None:
    """Write an identified PI model or a fitted Open-LSTM as a model file (atomically).

    The model says what it is by its ``feedforward_kind`` (``"pi"`` or ``"open_lstm"``).
    """
    kind = getattr(fitted, "feedforward_kind", None)
    if kind == "pi":
        save_pi_model(path, fitted, loop_dt=getattr(fitted, "loop_dt_", None), meta=meta)
    elif kind == OPEN_LSTM:
        model = fitted.model_
        if meta:
            model = dataclasses.replace(model, meta={**model.meta, **meta})
        save_model(path, model)
    else:
        raise ConfigError(f"save_feedforward takes a PrandtlIshlinskii or an OpenLSTM, got {type(fitted).__name__}")


@dataclasses.dataclass(frozen=True)
class FeedForwardModel:
    """A loaded feed-forward model: desired positions (µm) -> amplifier voltage (V).

    Attributes
    ----------
    kind : {"pi", "open_lstm"}
    method : PrandtlIshlinskii or OpenLSTM
        The fitted model.
    loop_dt : float or None
        Sample time of its training recordings, s; an Open-LSTM needs desired
        trajectories at this rate (the PI model is rate-independent).
    voltage_range_V : (float, float)
        The clamp of the feed-forward: the voltages it was fitted on.
    """

    kind: str
    method: Any
    loop_dt: float | None
    voltage_range_V: tuple[float, float]
    validation: ValidationTable | None = None

    def feedforward(
        self,
        desired_um: np.ndarray,
        *,
        allow_extrapolation: bool = False,
        initial_state: str = "auto",
        final_state: str = "auto",
        smooth_hz: float | None = None,
        dt: float | None = None,
    ) -> np.ndarray:
        """Voltage (V, shape (n,)) for desired positions (µm, shape (n,)).

        ``initial_state`` (see :data:`~piezotrack.baselines.prandtl_ishlinskii.INITIAL_STATES`): the
        state before the first sample, the PI operators' or the Open-LSTM network's (its lead-in);
        ``final_state`` (Open-LSTM only, :data:`~piezotrack.baselines.open_lstm.END_STATES`; the PI
        inverse needs nothing after the last sample): how the Open-LSTM's preview continues the
        trajectory past its end. ``smooth_hz``: a zero-phase low-pass of the desired positions first
        (a measured displacement's sensor noise), at sample time ``dt`` (s; default the model's loop
        rate); an Open-LSTM's runs over the trajectory with its lead-in and continuation.
        """
        if final_state not in END_STATES:
            raise ConfigError(f"final_state must be one of {', '.join(END_STATES)}, got {final_state!r}")
        if self.kind != "pi":
            return self.method.feedforward(
                desired_um,
                allow_extrapolation=allow_extrapolation,
                initial_state=initial_state,
                final_state=final_state,
                smooth_hz=smooth_hz,
                dt=dt,
            )
        if smooth_hz:
            step = dt if dt is not None else self.loop_dt
            if step is None:
                raise ConfigError("smooth_hz needs the desired trajectory's sample time dt (s)")
            desired_um = low_pass(np.asarray(desired_um, dtype=float), step, smooth_hz)
        return self.method.feedforward(desired_um, allow_extrapolation=allow_extrapolation, initial_state=initial_state)

    def validation_warning(self) -> str | None:
        """A sentence when the model did not beat a simple inverse on its validation blocks (else None)."""
        table = self.validation
        if table is None or not table.simple_rows() or table.learned_beats_simple():
            return None
        return f"{table.verdict()}; the simple inverse may serve as well"


def load_feedforward(path: str | os.PathLike) -> FeedForwardModel:
    """Read a feed-forward model file (PI or Open-LSTM); a closed-loop inverse is refused."""
    desc = read_description(path)
    check_maps(desc, MAPS_VOLTAGE, f"model file {os.fspath(path)}")
    if desc.get("kind") == PI_KIND:
        pi = load_pi_model(path)
        return FeedForwardModel("pi", pi, pi.loop_dt_, tuple(pi.voltage_range_), _stored_validation(pi.meta_, path))
    method = OpenLSTM.from_model(load_model(path, expect=MAPS_VOLTAGE))
    lo, hi = method.model_.meta["voltage_V"]
    return FeedForwardModel(
        "open_lstm", method, method.model_.loop_dt, (float(lo), float(hi)), _stored_validation(method.model_.meta, path)
    )


def _stored_validation(meta: dict, path: str | os.PathLike) -> ValidationTable | None:
    data = meta.get("validation") if isinstance(meta, dict) else None
    if data is None:
        return None
    try:
        return ValidationTable.from_dict(data)
    except DataError as exc:
        log.warning("model file %s: %s", os.fspath(path), exc)
        return None
