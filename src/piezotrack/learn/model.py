"""A trained inverse model and its offline compensation.

:class:`InverseModel` bundles the network with everything needed to use it
safely: the feature spec, the loop sample time, the stroke and rate limits
of the plant it was trained on, and the envelope of the training data.
:meth:`InverseModel.compensate` turns a desired trajectory into the
modified reference the unchanged closed loop should be given.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
from typing import Any

import numpy as np
import torch

from piezotrack.errors import DataError, EnvelopeRangeError
from piezotrack.learn.features import (
    FeatureSpec,
    correction_to_loop_rate,
    decimate,
    end_deceleration,
    end_samples,
    extend_end,
    window_features,
)
from piezotrack.learn.networks import InverseNet
from piezotrack.learn.prefilter import apply_fir, butterworth_zero_phase
from piezotrack.motion import MotionRange, limit_reference

log = logging.getLogger(__name__)

#: Model steps the recurrent state runs on the features of rest before a trajectory starts.
WARMUP_STEPS = 50


def accepted_range(stroke_um: tuple[float, float]) -> tuple[float, float]:
    """Desired positions a model takes at all: the stroke widened by one span each side, µm.

    Beyond it a sample is not an extrapolation but a wrong unit, a glitch or
    garbage: refused offline even when extrapolation is allowed, and refused
    at the step by the streaming compensator and the generated C.

    Examples
    --------
    >>> accepted_range((0.0, 60.0))
    (-60.0, 120.0)
    """
    lo, hi = (float(v) for v in stroke_um)
    span = hi - lo
    return lo - span, hi + span


#: What the training data covered: the model's envelope is a
#: :class:`~piezotrack.motion.MotionRange` (stroke µm, |velocity| µm/s,
#: |acceleration| µm/s²), computed from the training references at the loop
#: rate with :func:`piezotrack.motion.derivatives`, the same function every
#: check uses, so a desired trajectory is held to the same measure on every one
#: of its samples. ``Envelope.covering(references, dt)`` is exactly
#: ``coverage(references, dt).motion``, what ``piezotrack excite`` reports.
Envelope = MotionRange

#: A sample chatters when the reference steps into it and out of it in opposite directions, both
#: steps at least this share of the slew limit's step (a smooth reference turns once per extremum,
#: with steps near zero there).
CHATTER_STEP_SHARE = 0.1
#: Consecutive chattering samples that make chatter.
CHATTER_RUN = 4
#: Consecutive samples at the stroke clamp or moving by the full slew step that make a run at the
#: limits (the longest on the twin's default models: 34 samples, over 16 excitation trajectories).
LIMIT_RUN = 100
#: ... and the share of the trajectory such runs must reach together to be reported.
LIMIT_SHARE = 0.01


class ReferenceChatterError(DataError):
    """A compensated reference chatters: it flips direction from sample to sample over a run of samples.

    Attributes
    ----------
    kind : {"flips"}
        Sign flips of the step from sample to sample (e.g. between the
        stroke clamp and the slew step).
    first : int
        The first sample of the first such run.
    count : int
        Samples in such runs.
    share : float
        ``count`` over the samples of the trajectory.
    """

    def __init__(self, message: str, *, kind: str, first: int, count: int, share: float) -> None:
        super().__init__(message)
        self.kind, self.first, self.count, self.share = kind, first, count, share


def _runs(flags: np.ndarray, min_length: int) -> np.ndarray:
    """``flags`` kept only where they form runs of at least ``min_length`` consecutive True."""
    out = np.zeros(flags.shape, dtype=bool)
    if not flags.any():
        return out
    edges = np.diff(np.concatenate([[0], flags.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    for a, b in zip(starts, stops, strict=True):
        if b - a >= min_length:
            out[a:b] = True
    return out


def find_chatter(
    reference: np.ndarray, stroke_um: tuple[float, float], max_step_um: float
) -> tuple[str, np.ndarray] | None:
    """Where a reference chatters or sits at its limits: ``(kind, mask)`` of the samples, or None.

    ``"flips"`` (chatter): runs of at least :data:`CHATTER_RUN` samples whose
    steps in and out have opposite signs and are each at least
    :data:`CHATTER_STEP_SHARE` of ``max_step_um``; a reference flipping
    between the stroke clamp and the slew step is one. ``"limits"``
    (saturation): runs of at least :data:`LIMIT_RUN` samples at the stroke
    clamp or moving by the full ``max_step_um``, together at least
    :data:`LIMIT_SHARE` of the samples. Flips are looked for first.

    The twin's default models give neither on the paper's sines and on the
    excitation trajectories (no flip run at all; limit runs of at most 34
    samples).

    Examples
    --------
    >>> r = np.r_[np.zeros(10), np.tile([0.0, 1.0], 10)]
    >>> kind, mask = find_chatter(r, (-5.0, 5.0), 1.0)
    >>> kind, int(np.argmax(mask)), int(mask.sum())
    ('flips', 11, 18)
    >>> find_chatter(np.sin(np.linspace(0, 20, 2000)), (-5.0, 5.0), 0.05) is None
    True
    """
    r = np.asarray(reference, dtype=float)
    if r.size < 3:
        return None
    d = np.diff(r)
    big = np.abs(d) >= CHATTER_STEP_SHARE * max_step_um
    flip = np.zeros(r.size, dtype=bool)
    flip[1:-1] = (d[:-1] * d[1:] < 0) & big[:-1] & big[1:]
    mask = _runs(flip, CHATTER_RUN)
    if mask.any():
        return "flips", mask
    lo, hi = stroke_um
    at = (r <= lo) | (r >= hi)
    at[1:] |= np.abs(d) >= max_step_um * (1 - 1e-9)
    mask = _runs(at, LIMIT_RUN)
    if mask.sum() >= LIMIT_SHARE * r.size:
        return "limits", mask
    return None


#: Relative slack of the envelope check (see :meth:`MotionRange.widened`): a
#: desired trajectory may pass the training stroke by this fraction of its span
#: at each end and the velocity and acceleration maxima by this fraction.
ENVELOPE_TOLERANCE = 0.05


@dataclasses.dataclass(frozen=True)
class InverseModel:
    """A trained closed-loop inverse with its limits.

    Attributes
    ----------
    network : InverseNet
        In eval mode; raw features in, prediction (µm) out.
    spec : FeatureSpec
    loop_dt : float
        Sample time of the servo loop the model was trained on, s.
    stroke_um : (float, float)
        The reference is clamped into this range.
    rate_limit_um_s : float
        The reference's slew rate is limited to this, µm/s.
    envelope : Envelope
    meta : dict
        Anything descriptive (training history, data description, version).
    """

    network: InverseNet
    spec: FeatureSpec
    loop_dt: float
    stroke_um: tuple[float, float]
    rate_limit_um_s: float
    envelope: Envelope
    meta: dict[str, Any] = dataclasses.field(default_factory=dict, compare=False)

    @property
    def model_dt(self) -> float:
        return self.loop_dt * self.spec.decimation

    @property
    def legacy_filter_hz(self) -> float | None:
        """The zero-phase Butterworth corner (Hz) of a closed-loop model made before the FIR input filter.

        Such a model's spec holds no input filter taps while its
        ``meta["input_filter_hz"]`` names the ``sosfiltfilt`` corner it was
        trained with; offline compensation applies that filter to the desired
        trajectory (see :mod:`piezotrack.learn.prefilter`). None for every
        other model (an FIR or no filter; Open-LSTM feed-forward models).
        """
        if self.spec.input_filter or self.meta.get("output") == "voltage_V":
            return None
        corner = self.meta.get("input_filter_hz")
        return float(corner) if corner else None

    def filtered(self, y: np.ndarray) -> np.ndarray:
        """Loop-rate positions ``y`` (..., n) through the model's input filter, as training filtered them.

        The FIR of :attr:`FeatureSpec.input_filter <piezotrack.learn.features.FeatureSpec.input_filter>`
        (padded at each end by the first and last sample), an old file's
        zero-phase Butterworth (:attr:`legacy_filter_hz`), or ``y`` unchanged.
        """
        if self.spec.input_filter:
            return apply_fir(y, self.spec.input_filter)
        corner = self.legacy_filter_hz
        if corner:
            return butterworth_zero_phase(y, self.loop_dt, corner)
        return np.asarray(y, dtype=float)

    def features(self, y: np.ndarray) -> np.ndarray:
        """Model-rate feature vectors (T, n_inputs) of a loop-rate position trajectory (input filter applied)."""
        return window_features(decimate(self.filtered(y), self.spec.decimation), self.spec, self.model_dt)

    def predict_correction(self, y: np.ndarray) -> np.ndarray:
        """Model-rate correction c_m = yr_m − F(y)_m for loop-rate positions ``y`` (n,).

        ``y`` goes through the input filter F (:meth:`filtered`), then is
        padded with its last sample to a whole number of model steps, as a
        streaming compensator fed the last sample repeatedly sees it.
        """
        return self.correction_at_model_rate(self._at_model_rate(self.filtered(y)))

    def predict_output(self, y: np.ndarray, *, warmup_steps: int = WARMUP_STEPS) -> np.ndarray:
        """The network's model-rate output (its target's unit) for loop-rate positions ``y`` (n,).

        Filtered and padded as in :meth:`predict_correction`; ``warmup_steps``
        as in :meth:`output_at_model_rate`.
        """
        return self.output_at_model_rate(self._at_model_rate(self.filtered(y)), warmup_steps=warmup_steps)

    def _at_model_rate(self, y: np.ndarray) -> np.ndarray:
        y = np.asarray(y, float)
        d = self.spec.decimation
        return decimate(np.pad(y, (0, (-(y.shape[0] - 1)) % d), mode="edge"), d)

    def correction_at_model_rate(self, y_m: np.ndarray) -> np.ndarray:
        """Correction c_m = yr_m − y_m for model-rate positions ``y_m`` (T,).

        The recurrent state is first warmed up (see :meth:`output_at_model_rate`).
        """
        y_m = np.asarray(y_m, dtype=float)
        out = self.output_at_model_rate(y_m)
        return out if self.spec.target == "correction" else out - y_m

    def output_at_model_rate(self, y_m: np.ndarray, *, warmup_steps: int = WARMUP_STEPS) -> np.ndarray:
        """The network's output for model-rate positions ``y_m`` (T,).

        The recurrent state is first warmed up for ``warmup_steps`` (default
        :data:`WARMUP_STEPS`) model steps on the features of rest at
        ``y_m[0]`` (the window padding's own assumption), so a trajectory does
        not start from a zero state; the streaming compensator and the
        generated C do the same in ``reset``.
        """
        y_m = np.asarray(y_m, dtype=float)
        rest = window_features(np.full(2, y_m[0]), self.spec, self.model_dt)[:1]  # at rest at y_m[0]
        features = window_features(y_m, self.spec, self.model_dt)
        x = np.concatenate([np.repeat(rest, warmup_steps, axis=0), features])
        x = torch.as_tensor(x, dtype=torch.float32)
        self.network.eval()
        with torch.no_grad(), single_thread():
            out, _ = self.network(x.unsqueeze(0).to(self.network.in_mean.device))
        return out[0, warmup_steps:].double().cpu().numpy()

    def compensate(
        self,
        desired: np.ndarray,
        *,
        dt: float | None = None,
        allow_extrapolation: bool = False,
        check_chatter: bool = True,
    ) -> np.ndarray:
        """The modified reference for a desired trajectory.

        Parameters
        ----------
        desired : ndarray of shape (n,), µm
            Desired positions at the loop rate.
        dt : float, optional
            The desired trajectory's sample time, s; must equal the model's loop rate.
        allow_extrapolation : bool
            Outside the trained envelope, warn instead of raising EnvelopeError.
        check_chatter : bool
            Refuse a reference that chatters (:meth:`check_reference`).

        Returns
        -------
        ndarray of shape (n,), µm
            F(yd) + correction, clamped to the stroke and slew-rate limited,
            F being the input filter the measured positions went through in
            training (:meth:`filtered`).

        Notes
        -----
        The last samples' preview is the continuation of :meth:`extend_end`
        (the last motion, decelerated to rest within the envelope), not a
        dead stop. With an FIR input filter of half-length H the trajectory
        is taken to be at rest at ``desired[0]`` before it starts, and the
        filtered trajectory (which starts to move H samples early) is
        compensated from H samples before the first, as the streaming
        compensator does; those H references are dropped.
        """
        yd = self.check_desired(desired, dt=dt, allow_extrapolation=allow_extrapolation)
        n, lead = yd.shape[0], self.spec.filter_half
        ext = self.extend_end(yd)  # a preview for the last samples (see extend_end)
        if self.spec.input_filter:  # at rest before the start; F(yd) from H samples before it
            z = np.concatenate([np.full(lead, yd[0]), ext])
            base = apply_fir(z, self.spec.input_filter)[: z.shape[0] - lead]
        else:
            base = self.filtered(ext)
        c = correction_to_loop_rate(
            self.correction_at_model_rate(self._at_model_rate(base)),
            base.shape[0],
            self.spec.decimation,
            self.spec.interpolation,
        )[: n + lead]
        bad = ~np.isfinite(c)
        if bad.any():
            i = int(np.argmax(bad))
            raise DataError(
                f"the network's correction is {c[i]} at sample {i - lead}: the model is broken (non-finite weights "
                "or normalisation) or the input far outside what it was trained on; retrain it"
            )
        reference = limit_reference(base[: n + lead] + c, self.stroke_um, self.rate_limit_um_s * self.loop_dt)[lead:]
        if check_chatter:
            self.check_reference(reference)
        return reference

    def check_reference(self, reference: np.ndarray) -> None:
        """Refuse a compensated reference that chatters; warn when it sits at its limits (:func:`find_chatter`).

        Raises
        ------
        ReferenceChatterError
            Naming the first sample, the count and the share of the samples,
            and what to do.
        """
        max_step = self.rate_limit_um_s * self.loop_dt
        found = find_chatter(reference, self.stroke_um, max_step)
        if found is None:
            return
        kind, mask = found
        first, count = int(np.argmax(mask)), int(mask.sum())
        share = count / mask.size
        lo, hi = self.stroke_um
        if kind == "limits":  # saturation, not chatter: the loop is asked for what it cannot give
            log.warning(
                "the compensated reference sits at the stroke clamp [%g, %g] µm or moves at the slew limit "
                "(%.3g µm per sample) for %d or more samples in a row on %d of %d samples (%.1f%%), the first at "
                "sample %d: the desired trajectory asks for more than the model's stroke and speed; retrain with "
                "data covering it, or slow it down",
                lo,
                hi,
                max_step,
                LIMIT_RUN,
                count,
                mask.size,
                100 * share,
                first,
            )
            return
        what = (
            f"flips direction from sample to sample (steps of {CHATTER_STEP_SHARE:.0%} or more of the "
            f"{max_step:.3g} µm slew step, {CHATTER_RUN} or more in a row)"
        )
        raise ReferenceChatterError(
            f"the compensated reference chatters: it {what} on {count} of {mask.size} samples ({share:.1%}), "
            f"the first at sample {first} (t = {first * self.loop_dt:.4g} s). The network is driven where it was "
            "not trained: smooth the desired trajectory (a noisy or quantised one), check its units (µm), or "
            "retrain with a stroke that covers the data's own (stroke_um)",
            kind=kind,
            first=first,
            count=count,
            share=share,
        )

    def extend_end(self, yd: np.ndarray) -> np.ndarray:
        """``yd`` (loop rate, µm) continued by :func:`~piezotrack.learn.features.end_samples` samples.

        The last motion decelerates to rest at
        :func:`~piezotrack.learn.features.end_deceleration` (half the
        envelope's |acceleration|), inside its position range
        (:func:`~piezotrack.learn.features.extend_end`); the streaming
        compensator's ``finish`` feeds the same samples.
        """
        return extend_end(
            yd,
            self.loop_dt,
            end_samples(self.spec),
            deceleration_um_s2=end_deceleration(self.envelope.acceleration_um_s2),
            stroke_um=self.envelope.stroke_um,
        )

    def check_desired(
        self, desired: np.ndarray, *, dt: float | None = None, allow_extrapolation: bool = False
    ) -> np.ndarray:
        """Validate a desired trajectory for this model; returns it as floats."""
        yd = np.asarray(desired, dtype=float)
        if yd.ndim != 1 or yd.size < 2:
            raise DataError(f"a desired trajectory must be a 1-D array of at least 2 samples, got shape {yd.shape}")
        if dt is not None and not np.isclose(dt, self.loop_dt, rtol=1e-6):
            raise DataError(
                f"the desired trajectory is sampled at {1 / dt:g} Hz but the model was trained at "
                f"{1 / self.loop_dt:g} Hz; resample it to {1 / self.loop_dt:g} Hz"
            )
        bad = ~np.isfinite(yd)
        if bad.any():
            i = int(np.argmax(bad))
            raise DataError(f"desired sample {i} is {yd[i]}; every sample must be a finite number in µm")
        a_lo, a_hi = accepted_range(self.stroke_um)
        far = (yd < a_lo) | (yd > a_hi)
        if far.any():  # not an extrapolation any more: a wrong unit, a glitch or garbage
            i = int(np.argmax(far))
            lo, hi = self.stroke_um
            raise DataError(
                f"desired sample {i} (t = {i * self.loop_dt:.4g} s) is {yd[i]:.6g} µm, more than the stroke's "
                f"span away from the model's stroke [{lo:g}, {hi:g}] µm; check the units (positions in µm) "
                "and the data"
            )
        findings = self.envelope.findings(yd, self.loop_dt, tolerance=ENVELOPE_TOLERANCE)
        if findings:
            text = "; ".join(str(f) for f in findings)
            if not allow_extrapolation:
                raise EnvelopeRangeError(
                    f"the desired trajectory leaves the model's training envelope (widened by "
                    f"{ENVELOPE_TOLERANCE:.0%}): {text}. "
                    "Retrain on data that covers it, or allow extrapolation to compensate anyway",
                    findings=findings,
                )
            log.warning("extrapolating outside the training envelope: %s", text)
        return yd


@contextlib.contextmanager
def single_thread():
    """Run torch on one thread inside the block (a batch-1 sequence is sequential work).

    Measured on 2 cores: one thread was as fast or faster for inference, and
    never stalled when the other core was busy.
    """
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(threads)
