"""Closed-LSTM: learn the inverse of a stable closed loop, rewrite the reference.

An estimator in scikit-learn manners: the constructor stores settings,
:meth:`ClosedLSTM.fit` learns from recordings of the closed loop
(``reference`` and measured ``actual``) and returns itself, with the trained
:class:`~piezotrack.learn.model.InverseModel` in ``model_``.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Sequence

import numpy as np

from piezotrack.errors import ConfigError, DataError, NotFittedError
from piezotrack.learn.data_health import HealthReport, assess_recording, motion_envelope
from piezotrack.learn.features import FeatureSpec, Timing, check_filter
from piezotrack.learn.model import InverseModel
from piezotrack.learn.network_method import NetworkMethod, network_shape
from piezotrack.learn.networks import network_label, trivial_network
from piezotrack.learn.prefilter import design
from piezotrack.learn.training import TrainConfig, recording_kind, training_meta, training_pairs
from piezotrack.learn.validation import describe_segments, held_out_segments, score_closed_loop
from piezotrack.methods.contract import RECORDINGS, UnsupportedPlantError, check_supports, register
from piezotrack.plant import REFERENCE, Plant, inside_plant_limits
from piezotrack.trajectory import Trajectory

log = logging.getLogger(__name__)


def check_stroke(stroke: object, name: str) -> tuple[float, float]:
    """``stroke`` as (lo, hi) floats if it is two finite numbers with lo < hi, µm.

    >>> check_stroke((60, 0), "stroke_um")
    Traceback (most recent call last):
    ...
    piezotrack.errors.ConfigError: stroke_um must be (lo, hi) in µm with lo < hi, got (60, 0)
    """
    try:
        lo, hi = (float(v) for v in stroke)  # type: ignore[union-attr]
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be two numbers (lo, hi) in µm, got {stroke!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ConfigError(f"{name} must be finite (lo, hi) in µm, got {stroke!r}")
    if not lo < hi:
        raise ConfigError(f"{name} must be (lo, hi) in µm with lo < hi, got {stroke!r}")
    return lo, hi


def left_out_samples(recordings: Sequence[Trajectory], health: Sequence[HealthReport]) -> list[np.ndarray]:
    """What training leaves out of each recording (its health report's saturated samples and step
    responses), logged.

    Raises
    ------
    DataError
        If every sample would be left out.
    """
    masks = [h.exclude_mask for h in health]
    count, total = sum(int(m.sum()) for m in masks), sum(r.n for r in recordings)
    if count == total:
        raise DataError(
            "every sample of the recordings is saturated (the loop at its speed or voltage limit); "
            "record with references the loop can follow"
        )
    if count:
        log.warning(
            "left %d of %d samples (%.1f %%) out of training: a saturated loop, whose inverse is not "
            "unique there, and the step responses of references that jump",
            count,
            total,
            100.0 * count / total,
        )
    return masks


@register("closed_lstm")
class ClosedLSTM(NetworkMethod):
    """The Closed-LSTM compensator (any of the registered networks inside).

    Parameters
    ----------
    network : {"lstm", "gru", "narx"}
    features : FeatureSpec or None
        Feature set and target form; with ``timing`` None its window and
        decimation (model steps) are used as given, else ``timing`` sets them.
    timing : Timing or None
        Model rate, windows (ms) and input filter in time, resolved against
        the recordings' loop rate at fit; the default when ``features`` is None.
    hidden, layers, dropout : int, int, float
        Recurrent network shape (the paper: 64, 2, 0.2).
    input_filter_hz : float, None or "auto"
        Corner of the input filter, Hz: a symmetric FIR low-pass
        (:mod:`piezotrack.learn.prefilter`) on the measured training input and,
        alike, on every desired trajectory compensated; "auto" takes
        ``timing.filter_fraction`` of the model rate (250 Hz beside a 1 kHz
        model), None none.
    train : TrainConfig
    stroke_um : (float, float) or None
        Reference clamp; None takes the recordings' reference range.
    rate_limit_um_s : float or None
        Reference slew limit; None takes the speed of the fastest training
        reference: the plant ran those, so the compensated reference never
        asks it for more than it was seen to take (a trajectory that starts
        at full speed, e.g. a sine from its centre, makes the correction jump
        at the first samples; the limit makes that jump a ramp).
    skip : bool
        Add a least-squares-initialised linear path beside the recurrent layers.
    prefer_simple : bool
        After training, the model is scored on the held-out data against the
        simple inverses (:mod:`piezotrack.learn.validation`): the trivial one
        (reference = actual) and the linear inverse fitted on the same
        training data (the table is ``validation_``, and goes into the model
        file). With True, where the network beats neither, the better simple
        one becomes ``model_`` instead (``selected_`` says which: what
        ``piezotrack train`` does unless ``--keep-learned``); with False (the
        default, so an experiment on Closed-LSTM measures Closed-LSTM) the
        network is kept and a warning says that it lost. Where the recordings
        hold both step references and smooth motion
        (:func:`~piezotrack.learn.training.recording_kind`), the score is
        taken on the smooth ones' held-out parts only: a compensator is asked
        to follow smooth trajectories, and the errors around steps, which no
        inverse with a short preview can undo, would otherwise decide it.

    Attributes
    ----------
    model_ : InverseModel
        The trained model (after fit).
    features_ : FeatureSpec
        The resolved features (model steps).
    input_filter_hz_ : float or None
        The resolved input-filter corner, Hz.
    history_ : dict
        The training history.
    validation_ : ValidationTable or None
        The held-out scores in µm (None when nothing could be held out).
    selected_ : str
        Which inverse ``model_`` is: the network's name, ``linear`` or ``trivial``.
    candidates_ : dict of str to InverseModel
        The network and the linear inverse fitted beside it, by name.
    """

    display_name = "Closed-LSTM"
    commands = REFERENCE
    fits_on = (RECORDINGS,)
    # needs_feedback and tiny_params: NetworkMethod's
    nested = {"timing": Timing, "train": TrainConfig, "features": FeatureSpec}

    def __init__(
        self,
        network: str = "lstm",
        features: FeatureSpec | None = None,
        hidden: int = 64,
        layers: int = 2,
        dropout: float = 0.2,
        input_filter_hz: float | None | str = "auto",
        train: TrainConfig | None = None,
        stroke_um: tuple[float, float] | None = None,
        rate_limit_um_s: float | None = None,
        skip: bool = True,
        timing: Timing | None = None,
        prefer_simple: bool = False,
    ) -> None:
        self.store_params(locals())

    def resolve_features(self, loop_rate_hz: float) -> tuple[FeatureSpec, float | None]:
        """The feature spec and input-filter corner (Hz) this estimator uses at a loop rate."""
        timing = self.timing
        if timing is None and self.features is not None:
            spec = self.features.validate()
            auto = Timing().filter_fraction * loop_rate_hz / spec.decimation
        else:
            spec, auto = (timing or Timing()).resolve(loop_rate_hz, self.features)
        filter_hz = auto if self.input_filter_hz == "auto" else self.input_filter_hz
        check_filter(filter_hz, spec, loop_rate_hz)
        if filter_hz and not spec.input_filter:  # the FIR that training and compensation share
            spec = dataclasses.replace(spec, input_filter=design(filter_hz, loop_rate_hz)).validate()
        return spec, filter_hz

    def _check_settings(self) -> None:
        """Refuse unusable settings (called by :meth:`fit`, sklearn manners)."""
        if self.stroke_um is not None:
            check_stroke(self.stroke_um, "ClosedLSTM.stroke_um")
        r = self.rate_limit_um_s
        if r is not None and (
            isinstance(r, bool) or not isinstance(r, (int, float, np.floating)) or not (math.isfinite(r) and r > 0)
        ):
            raise ConfigError(f"ClosedLSTM.rate_limit_um_s must be a finite number > 0 µm/s or None, got {r!r}")

    def fit(self, recordings: Sequence[Trajectory], *, progress: bool = True) -> ClosedLSTM:
        """Learn the inverse from closed-loop recordings with ``reference`` and ``actual``."""
        self._check_settings()
        train = (self.train or TrainConfig()).validate()
        if isinstance(recordings, Trajectory) or not all(isinstance(r, Trajectory) for r in recordings):
            raise UnsupportedPlantError(
                "ClosedLSTM.fit takes a list of closed-loop recordings (Trajectories with 'reference' and "
                f"'actual', e.g. from piezotrack.trajectories.excitation.record), got {type(recordings).__name__}"
            )
        recordings = list(recordings)
        if not recordings:
            raise DataError("no recordings to train on")
        spec, filter_hz = self.resolve_features(recordings[0].rate_hz)
        health = [assess_recording(r) for r in recordings]
        for h in health:
            for line in h.descriptions:
                log.warning("recording %s: %s", h.name or "(unnamed)", line)
        leave_out = left_out_samples(recordings, health)
        # the motion the loop made, its step responses included
        motion = motion_envelope(recordings, steps=[h.step_reference for h in health])
        masks = leave_out if any(m.any() for m in leave_out) else None
        pairs = training_pairs(recordings, spec, filter_hz, target_signal="reference", leave_out=masks)
        kinds = [recording_kind(r["reference"]) for r in recordings]
        net, history = self._fit_pairs(pairs, kinds, recordings, spec, train, progress=progress)
        loop_dt = recordings[0].dt
        envelope = motion.envelope
        stroke = self.stroke_um or (
            float(min(r["reference"].min() for r in recordings)),
            float(max(r["reference"].max() for r in recordings)),
        )
        if self.stroke_um is None and not stroke[1] > stroke[0]:
            raise DataError(
                f"the recordings' references never move (all {stroke[0]:g} µm), so there is no stroke "
                "to learn; record references that sweep the range, or give stroke_um"
            )
        fastest = max(float(np.max(np.abs(np.diff(r["reference"])))) for r in recordings) / loop_dt
        if motion.source != "reference":  # steps: the slew limit is the speed the loop was seen to move at
            fastest = motion.rate_limit_um_s

        def model_of(network, hist: dict, **extra) -> InverseModel:
            return InverseModel(
                network=network,
                spec=spec,
                loop_dt=loop_dt,
                stroke_um=tuple(float(s) for s in stroke),
                rate_limit_um_s=float(self.rate_limit_um_s or fastest),
                envelope=envelope,
                meta=training_meta(self.name, train, filter_hz, recordings, hist, **extra),
            )

        model = model_of(net, history)
        learned = network_label(net)
        candidates = {learned: model}
        if learned != "linear":  # the same pairs and split, fitted by least squares
            lin_net, lin_history = self._fit_pairs(
                pairs, kinds, recordings, spec, train, progress=False, network="linear"
            )
            candidates["linear"] = model_of(lin_net, lin_history)
        linear = candidates["linear"]
        segments = held_out_segments(history, recordings, spec.decimation)
        if "smooth" in kinds and "steps" in kinds:  # judged where it will be used: on smooth motion
            segments = [(i, s) for i, s in segments if kinds[i] == "smooth"] or segments
        table = None
        selected = learned
        if segments:
            table = score_closed_loop(
                candidates,
                recordings,
                segments,
                masks=None if masks is None else [~m for m in masks],
                held_out=describe_segments(segments, recordings),
            )
            if self.prefer_simple and not table.learned_beats_simple():
                selected = table.best_simple().name
        extra = {
            "learned": learned,
            "selected": selected,
            "data_health": {
                "findings": [f"{h.name}: {line}" for h in health for line in h.descriptions],
                "left_out_samples": int(sum(m.sum() for m in leave_out)),
                "envelope_from": motion.source,
            },
        }
        if table is not None:
            extra["validation"] = table.to_dict()
            extra["verdict"] = table.verdict()
        if selected == learned:
            chosen_net, chosen_history = net, history
        elif selected == "linear":
            chosen_net, chosen_history = linear.network, linear.meta["history"]
        else:
            chosen_net, chosen_history = trivial_network(linear.network, spec), history
        self._adopt(model_of(chosen_net, chosen_history, **extra), history)
        if table is not None and selected == learned and not table.learned_beats_simple():
            log.warning(
                "%s; a simple inverse would do as well here (piezotrack train keeps the better one "
                "unless --keep-learned)",
                table.verdict(),
            )
        if selected != learned:
            log.warning(
                "the %s inverse did not beat the %s inverse on the held-out data, so the %s inverse is "
                "kept (%s); keep the learned one with prefer_simple=False (train --keep-learned)",
                learned,
                selected,
                selected,
                table.verdict(),
            )
        self.features_, self.input_filter_hz_ = spec, filter_hz
        self.history_ = history  # with the per-epoch wall times, which the model file leaves out
        self.validation_, self.selected_ = table, selected
        self.candidates_ = candidates
        return self

    @classmethod
    def from_model(cls, model: InverseModel) -> ClosedLSTM:
        """Wrap a loaded model as a fitted estimator."""
        net = model.network
        est = cls(
            network=network_label(net),
            features=model.spec,
            input_filter_hz=model.meta.get("input_filter_hz"),
            **network_shape(net),
        )
        est._adopt(model)
        est.features_, est.input_filter_hz_ = model.spec, model.meta.get("input_filter_hz")
        return est

    def _model(self) -> InverseModel:
        model = getattr(self, "model_", None)
        if model is None:
            raise NotFittedError("this ClosedLSTM is not fitted yet; call fit(recordings) or load a model")
        return model

    def compensate(self, desired: Trajectory, *, allow_extrapolation: bool = False) -> Trajectory:
        """The desired trajectory with the modified ``reference`` added."""
        model = self._model()
        if "desired" not in desired:
            raise DataError(f"trajectory {desired.name or '(unnamed)'} has no desired signal to compensate")
        reference = model.compensate(desired["desired"], dt=desired.dt, allow_extrapolation=allow_extrapolation)
        return desired.with_signals(reference=reference)

    def track(self, plant: Plant, desired: Trajectory, *, allow_extrapolation: bool = False) -> Trajectory:
        """Play the compensated reference on ``plant``; the recording with ``desired``."""
        self._model()
        check_supports(self, plant)
        compensated = self.compensate(desired, allow_extrapolation=allow_extrapolation)
        run = plant.run(inside_plant_limits(compensated["reference"], plant, desired.name))
        return run.with_signals(desired=desired["desired"])
