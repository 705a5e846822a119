"""How good a closed-loop inverse is, in µm, against the simple inverses, on data it did not train on.

The score of an inverse on a recording of the closed loop: its recorded
``actual`` position goes in as the desired trajectory, and a perfect inverse
gives back the ``reference`` that was sent. The rms of the difference, in
µm, over the held-out samples, is set beside the same figure for

* the trivial inverse, reference = actual (:data:`~piezotrack.learn.simple_inverses.TRIVIAL`);
* the linear inverse (an FIR with preview over the model's own features,
  fitted by least squares on the same training data: ``train --method
  linear``), or, for a model scored on new recordings
  (:func:`score_model`), a least-squares FIR fitted on those recordings
  themselves, the best any FIR could do there.

:func:`held_out_segments` turns a training history into the loop-rate
samples that were held out; :func:`score_closed_loop` scores models on them.
"""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Iterator, Mapping, Sequence

import numpy as np

from piezotrack.errors import PiezotrackError
from piezotrack.learn.model import InverseModel
from piezotrack.learn.simple_inverses import FIR, TRIVIAL, ValidationTable, fit_fir_inverse, score_inverses
from piezotrack.trajectory import Trajectory

log = logging.getLogger(__name__)

__all__ = [
    "FIR_TAPS_S",
    "held_out_segments",
    "inverse_of_actual",
    "score_closed_loop",
    "score_model",
    "stored_warning",
    "warnings_quieted",
]

#: Taps each way of the FIR fitted on the scored recordings themselves (:func:`score_model`), in s of
#: loop time (at least 4 samples): 4 ms, 40 samples at 10 kHz, 4 at 1 kHz.
FIR_TAPS_S = 4e-3


def held_out_segments(history: Mapping, recordings: Sequence[Trajectory], decimation: int) -> list[tuple[int, slice]]:
    """(recording index, loop-rate slice) of every part a training held out for validation.

    ``history["val_segments"]`` gives them in model steps
    (:func:`~piezotrack.learn.training.split_for_validation`).
    """
    segments = []
    for index, start, stop in history.get("val_segments", []):
        n = recordings[int(index)].n
        segments.append((int(index), slice(min(n, int(start) * decimation), min(n, int(stop) * decimation))))
    return [(i, s) for i, s in segments if s.stop > s.start]


def describe_segments(segments: Sequence[tuple[int, slice]], recordings: Sequence[Trajectory]) -> str:
    """``recordings sweep_2, sq_1 (whole)`` or ``time blocks of 3 recordings``: what was scored."""
    whole = all(s.start == 0 and s.stop == recordings[i].n for i, s in segments)
    names = []
    for i, _ in segments:
        name = recordings[i].name or f"#{i}"
        if name not in names:
            names.append(name)
    shown = ", ".join(names) if len(names) <= 4 else f"{', '.join(names[:3])}, ... {names[-1]}"
    if whole:
        return f"{len(names)} held-out recording{'s' if len(names) > 1 else ''} ({shown})"
    return (
        f"{len(segments)} held-out time block{'s' if len(segments) > 1 else ''} of {len(names)} "
        f"recording{'s' if len(names) > 1 else ''} ({shown})"
    )


def inverse_of_actual(model: InverseModel, actual: np.ndarray, dt: float) -> np.ndarray:
    """The model's reference for a recorded actual position taken as the desired trajectory, µm.

    Extrapolation is allowed (a measured position is noisier than any
    desired trajectory) and its warnings are not repeated here; a reference
    that chatters is scored, not refused (the score shows it).
    """
    with warnings_quieted("piezotrack.learn.model"):
        return model.compensate(actual, dt=dt, allow_extrapolation=True, check_chatter=False)


@contextlib.contextmanager
def warnings_quieted(logger_name: str) -> Iterator[None]:
    """Only errors from ``logger_name`` (and below it) for the block: a scored recording's extrapolation
    warnings say nothing the score does not."""
    logger = logging.getLogger(logger_name)
    level = logger.level
    logger.setLevel(logging.ERROR)
    try:
        yield
    finally:
        logger.setLevel(level)


def _predict(model: InverseModel, rec: Trajectory, name: str, notes: dict[str, str]) -> np.ndarray:
    try:
        return inverse_of_actual(model, rec["actual"], rec.dt)
    except PiezotrackError as exc:  # e.g. a chattering reference: this inverse cannot be used there
        notes[name] = f"failed: {str(exc)[:120]}"
        return np.full(rec.n, np.nan)


def score_closed_loop(
    models: Mapping[str, InverseModel],
    recordings: Sequence[Trajectory],
    segments: Sequence[tuple[int, slice]],
    *,
    masks: Sequence[np.ndarray] | None = None,
    extra: Mapping[str, Sequence[np.ndarray]] | None = None,
    held_out: str = "",
    predicted: Mapping[str, Sequence[np.ndarray]] | None = None,
) -> ValidationTable:
    """Score closed-loop inverses on the given parts of the recordings, µm.

    Parameters
    ----------
    models : mapping of name to InverseModel
        The first is the model judged; each is applied to a whole recording's
        actual position (so its window sees the samples around a block) and
        scored inside the segments.
    segments : list of (recording index, slice)
    masks : list of bool ndarray (one per recording), optional
        Samples that count (False where the loop was saturated).
    extra : mapping of name to list of ndarray (one per recording), optional
        Predictions of further inverses (e.g. an FIR fitted elsewhere), scored after the trivial one.
    predicted : mapping of name to list of ndarray (one per recording), optional
        Models' references already computed (:func:`inverse_of_actual`), scored first, before ``models``.
    """
    used = sorted({i for i, _ in segments})
    notes: dict[str, str] = {}
    full: dict[str, dict[int, np.ndarray]] = {
        name: {i: np.asarray(preds[i], float) for i in used} for name, preds in (predicted or {}).items()
    }
    full.update(
        {name: {i: _predict(model, recordings[i], name, notes) for i in used} for name, model in models.items()}
    )
    full[TRIVIAL] = {i: np.asarray(recordings[i]["actual"], float) for i in used}
    for name, preds in (extra or {}).items():
        full[name] = {i: np.asarray(preds[i], float) for i in used}
    predictions = {name: [by_rec[i][s] for i, s in segments] for name, by_rec in full.items()}
    targets = [np.asarray(recordings[i]["reference"], float)[s] for i, s in segments]
    seg_masks = None if masks is None else [np.asarray(masks[i], bool)[s] for i, s in segments]
    notes.setdefault(TRIVIAL, "reference = actual")
    return score_inverses(predictions, targets, "um", seg_masks, held_out=held_out, notes=notes)


def score_model(
    model: InverseModel,
    recordings: Sequence[Trajectory],
    *,
    name: str = "model",
    masks: Sequence[np.ndarray] | None = None,
    predicted: Sequence[np.ndarray] | None = None,
) -> ValidationTable:
    """Score a closed-loop model on whole recordings, beside the trivial inverse and an FIR fitted on them.

    The FIR (:data:`FIR_TAPS_S` each way, at least 4 samples) is fitted on the
    scored recordings themselves: the best a linear inverse could do there, a
    harder bar than one fitted elsewhere. ``masks`` (True: the sample counts)
    default to the samples training would keep
    (:attr:`~piezotrack.learn.data_health.HealthReport.exclude_mask`): where
    the loop ran saturated, or in the step response of a reference that
    jumps, no inverse is unique. ``predicted`` is the model's reference for
    each recording when already computed (:func:`inverse_of_actual`).
    """
    if masks is None:
        from piezotrack.learn.data_health import assess_recording

        masks = [~assess_recording(r).exclude_mask for r in recordings]
    taps = max(4, int(round(FIR_TAPS_S / recordings[0].dt)))
    fir = fit_fir_inverse(
        [r["actual"] for r in recordings], [r["reference"] for r in recordings], past=taps, future=taps, masks=masks
    )
    fir_name = f"{FIR} {taps}+{taps} (fitted here)"
    segments = [(i, slice(0, r.n)) for i, r in enumerate(recordings)]
    models = {name: model} if predicted is None else {}
    return score_closed_loop(
        models,
        recordings,
        segments,
        masks=masks,
        extra={fir_name: [fir.predict(r["actual"]) for r in recordings]},
        held_out=describe_segments(segments, recordings).replace("held-out ", ""),
        predicted=None if predicted is None else {name: predicted},
    )


def stored_warning(meta: Mapping) -> str | None:
    """What a model file's stored validation says against using the model, or None if nothing.

    A model that did not beat a simple inverse on its held-out data, and was
    kept anyway (``train --keep-learned``, or a library fit), earns a warning
    each time it is used; one that ``train`` replaced by the better simple
    inverse earns a note of what it is.
    """
    stored = meta.get("validation")
    if not stored:
        return None
    table = ValidationTable.from_dict(stored)
    selected, learned = meta.get("selected", table.learned.name), meta.get("learned", table.learned.name)
    if selected != learned:
        return (
            f"this model is the {selected} inverse: the {learned} network trained with it did not beat it on "
            f"the held-out data ({table.verdict()})"
        )
    if not table.learned_beats_simple():
        return (
            f"{table.verdict()}; a simple inverse would do as well: check the model with 'piezotrack "
            "validate' before playing it"
        )
    return None
