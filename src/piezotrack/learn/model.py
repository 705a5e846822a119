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

    def features(self, y: np.ndarray) -> np.ndarray:
        """Model-rate feature vectors (T, n_inputs) of a loop-rate position trajectory."""
        return window_features(decimate(y, self.spec.decimation), self.spec, self.model_dt)

    def predict_correction(self, y: np.ndarray) -> np.ndarray:
        """Model-rate correction c_m = yr_m − y_m for loop-rate positions ``y`` (n,).

        ``y`` is first padded with its last sample to a whole number of model
        steps, as a streaming compensator fed the last sample repeatedly sees it.
        """
        return self.correction_at_model_rate(self._at_model_rate(y))

    def predict_output(self, y: np.ndarray, *, warmup_steps: int = WARMUP_STEPS) -> np.ndarray:
        """The network's model-rate output (its target's unit) for loop-rate positions ``y`` (n,).

        Padded as in :meth:`predict_correction`; ``warmup_steps`` as in
        :meth:`output_at_model_rate`.
        """
        return self.output_at_model_rate(self._at_model_rate(y), warmup_steps=warmup_steps)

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
        self, desired: np.ndarray, *, dt: float | None = None, allow_extrapolation: bool = False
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

        Returns
        -------
        ndarray of shape (n,), µm
            yd + correction, clamped to the stroke and slew-rate limited.

        Notes
        -----
        The last samples' preview is the continuation of :meth:`extend_end`
        (the last motion, decelerated to rest within the envelope), not a
        dead stop.
        """
        yd = self.check_desired(desired, dt=dt, allow_extrapolation=allow_extrapolation)
        ext = self.extend_end(yd)  # a preview for the last samples (see extend_end)
        c = correction_to_loop_rate(
            self.predict_correction(ext), ext.shape[0], self.spec.decimation, self.spec.interpolation
        )[: yd.shape[0]]
        bad = ~np.isfinite(c)
        if bad.any():
            i = int(np.argmax(bad))
            raise DataError(
                f"the network's correction is {c[i]} at sample {i}: the model is broken (non-finite weights or "
                "normalisation) or the input far outside what it was trained on; retrain it"
            )
        return limit_reference(yd + c, self.stroke_um, self.rate_limit_um_s * self.loop_dt)

    def extend_end(self, yd: np.ndarray) -> np.ndarray:
        """``yd`` (loop rate, µm) continued by :func:`~piezotrack.learn.features.end_samples` samples.

        The last motion decelerates to rest at
        :func:`~piezotrack.learn.features.end_deceleration` (half the
        envelope's |acceleration|), inside its position range
        (:func:`~piezotrack.learn.features.extend_end`); the streaming
        compensator's ``finish`` feeds the same samples.
        """
        return extend_end(
            yd, self.loop_dt, end_samples(self.spec),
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
            raise DataError(f"desired sample {i} is {yd[i]}; every sample must be a finite number in um")
        a_lo, a_hi = accepted_range(self.stroke_um)
        far = (yd < a_lo) | (yd > a_hi)
        if far.any():  # not an extrapolation any more: a wrong unit, a glitch or garbage
            i = int(np.argmax(far))
            lo, hi = self.stroke_um
            raise DataError(
                f"desired sample {i} (t = {i * self.loop_dt:.4g} s) is {yd[i]:.6g} um, more than the stroke's "
                f"span away from the model's stroke [{lo:g}, {hi:g}] um; check the units (positions in um) "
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

