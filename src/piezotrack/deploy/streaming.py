"""The streaming compensator: the offline algorithm, one loop cycle at a time.

:class:`StreamingCompensator` is the real-time form of
:meth:`piezotrack.learn.model.InverseModel.compensate`. A servo loop calls
``reset(initial_desired)`` once, then ``step(newest_desired)`` every loop
cycle and plays the returned reference. It is also the specification of the
generated C (:mod:`piezotrack.deploy.c_export`), which follows it line by line.

Timing
------
With D = ``spec.decimation``, m = ``spec.future``, e = 1 when the
features contain velocities or accelerations (central differences need one
more sample on each side), else 0, L = ``spec.lookahead_steps`` (the
model steps past c_m(j+1) the interpolation weighs: 0 linear, 1 cubic,
2 quintic) and H = ``spec.filter_half`` (the half-length of the input
filter's 2H + 1 taps, :mod:`piezotrack.learn.prefilter`; 0 without one), the
compensator has a fixed preview of

    P = D · (m + 1 + e + L) + H loop samples

(:func:`preview_samples`; 100 samples = 10 ms for ``FeatureSpec()`` at 10 kHz
without a filter; 264 samples = 26.4 ms for the twin's default model: D 20,
m 4, cubic, H 124). The reference returned at cycle t is yr(t − P): the
desired trajectory must be fed P samples ahead of time, or the output lags
by P.

Each accepted desired sample first enters the input filter: at cycle t it
gives the filtered desired u(t) = F(yd)(t − H) = Σ_i taps[i] · yd(t − 2H + i)
(yd before the reset value's cycle taken as the reset value). The rest
runs on u, with P₀ = P − H: every D-th cycle (when a new model-rate position
arrives) the network runs once; in between the correction is interpolated.

* Cycles t < P (the preview filling) return the clamped ``initial_desired``.
* At cycle t = D·i the newest model-rate position u_m(i) arrives and network
  step j' = i − m − e runs, giving c_m(j').
* Cycle t ≥ P₀ computes yr(k), k = t − P = jD + r − H, from u(t − P₀) =
  F(yd)(k) and the corrections the interpolation weighs (c_m(j), c_m(j+1)
  for linear; c_m(j−1 … j+2) cubic; c_m(j−2 … j+3) quintic, the newest being
  c_m(j')), clamped to the stroke and slew-limited against the previous
  output (the first one, k = −H, is not slew-limited, as offline). Those of
  k < 0 (the filtered trajectory moves H samples before the first desired
  sample) set the slew limiter's memory but the cycle returns the clamped
  ``initial_desired``; cycle t ≥ P returns yr(t − P). The first network
  output fills every older slot, as offline takes c_m(j < 0) = c_m(0).

The end of a trajectory
-----------------------
The step cannot know that a trajectory ends; the last P references need P
more desired samples. :meth:`StreamingCompensator.finish` feeds them: the
same continuation as offline (:func:`~piezotrack.learn.features.extend_end`:
the last motion, from the last two accepted samples, decelerated to rest at
half the trained |acceleration| within the trained position range), and
returns the last P references. A loop that instead keeps feeding its last
desired sample gets references compensated for a dead stop (as before this
continuation existed), which can jump over the last preview.

Equality with the offline algorithm
-----------------------------------
Fed ``desired`` (n samples, ``reset(desired[0])``) and then :meth:`finish`
(as :meth:`run` does), outputs P … P + n − 1 equal ``model.compensate(desired)``
(within float32 rounding of the network, ~1e-7 µm), including the last
samples.

A model file made before the FIR input filter (trained with a zero-phase
Butterworth, which cannot run sample by sample) is refused by
:func:`check_streamable`, with a request to retrain.

Faults: what the step refuses and what it guarantees
----------------------------------------------------
A desired sample is **accepted** when it is finite and inside the model's
stroke widened by one stroke span on each side,

    lo − (hi − lo) ≤ yd ≤ hi + (hi − lo)      ((lo, hi) = ``model.stroke_um``;
                                               −60 … 120 µm for a 0–60 µm stroke)

(:func:`accepted_range`). Any other sample — NaN, ±inf, 3e38, 1e300 — is
**refused**: it is replaced by the last accepted sample (so the preview
buffer, the features and the recurrent state only ever see accepted values),
``faults`` is incremented and ``last_fault`` is True for that step (False after
a step whose input was accepted). The step never raises for a bad sample.

Whatever happens inside, the returned reference is finite, inside the stroke
and within ``rate_limit_um_s · loop_dt`` of the previous output (the one
exception, as offline, is the first real output yr(0) after the preview
filled, which is not slew-limited). Clamps send NaN to a bound. As a last
line of defence, a non-finite network output is replaced by the previous
correction and the recurrent state is reset to zero, and a non-finite
interpolated reference is replaced by the previous output; either is counted
in ``internal_faults`` (``last_internal_fault`` for the step), separately from
refused inputs. With finite weights and accepted inputs it does not happen.

The compensator does not check the training envelope; check a planned
trajectory offline with :meth:`~piezotrack.learn.model.InverseModel.check_desired`.
"""

from __future__ import annotations

import copy
import dataclasses
import math

import numpy as np
import torch

from piezotrack.errors import ConfigError, DataError
from piezotrack.learn.features import FeatureSpec, end_deceleration, end_tail, interpolation_weights
from piezotrack.learn.model import WARMUP_STEPS, InverseModel, accepted_range


def check_streamable(model: InverseModel) -> None:
    """Refuse a model whose input filter cannot run sample by sample (an old file's zero-phase Butterworth).

    Raises
    ------
    ConfigError
        One line: the model was trained with a zero-phase IIR filter; retrain it.
    """
    corner = model.legacy_filter_hz
    if corner:
        raise ConfigError(
            f"this model was trained with a zero-phase Butterworth input filter ({corner:g} Hz, model files "
            "made before the FIR input filter), which cannot run sample by sample; retrain it with this "
            "piezotrack (piezotrack train) to stream or export it (offline compensation still works)"
        )


def difference_margin(spec: FeatureSpec) -> int:
    """Extra model steps each side of the window the features need (0 or 1).

    Velocities and accelerations are central differences, so they need one
    position beyond each end of the window y(j−n … j+m).
    """
    return 1 if spec.channels >= 2 else 0


def preview_samples(spec: FeatureSpec) -> int:
    """The preview (latency) P of the streaming compensator, loop samples.

    P = D · (m + 1 + e + L) + H with D = ``spec.decimation``, m = ``spec.future``,
    e = :func:`difference_margin`, L = ``spec.lookahead_steps`` and
    H = ``spec.filter_half`` (the input filter's half-length).

    Examples
    --------
    >>> preview_samples(FeatureSpec())          # pos+vel, future 8, D 10
    100
    >>> preview_samples(FeatureSpec("pos", future=4, decimation=5))
    25
    >>> preview_samples(FeatureSpec(interpolation="quintic"))
    120
    >>> preview_samples(FeatureSpec(input_filter=(0.25, 0.5, 0.25)))
    101
    """
    return spec.decimation * (spec.future + 1 + difference_margin(spec) + spec.lookahead_steps) + spec.filter_half


def clamp(x: float, lo: float, hi: float) -> float:
    """``x`` limited to ``lo … hi``; NaN goes to ``lo`` (never through).

    Examples
    --------
    >>> clamp(float("nan"), 0.0, 1.0), clamp(2.0, 0.0, 1.0), clamp(-float("inf"), 0.0, 1.0)
    (0.0, 1.0, 0.0)
    """
    if not x >= lo:
        return lo
    if not x <= hi:
        return hi
    return x


def position_buffer_length(spec: FeatureSpec) -> int:
    """Model-rate positions held for one feature vector: n + m + 1 + 2e."""
    return spec.past + spec.future + 1 + 2 * difference_margin(spec)


@dataclasses.dataclass
class StreamState:
    """All memory of a streaming compensator, allocated once in ``reset``.

    Attributes
    ----------
    desired : ndarray of shape (P₀,), µm
        Ring buffer of the last P₀ = P − H filtered desired samples;
        ``desired[head]`` is F(yd)(t − P).
    head : int
        Ring position of the oldest filtered desired sample.
    raw : ndarray of shape (2 (2H + 1),), µm
        The last 2H + 1 accepted desired samples, each written twice (at
        ``raw_head`` and ``raw_head + 2H + 1``) so that
        ``raw[raw_head : raw_head + 2H + 1]`` is them oldest first (empty
        without an input filter).
    raw_head : int
        Ring position of the oldest raw desired sample.
    lead : int
        Real outputs left that belong to samples before the first (k < 0),
        H at reset.
    positions : ndarray of shape (L,), µm
        Model-rate positions y_m(i − L + 1 … i), oldest first
        (L = :func:`position_buffer_length`).
    features : ndarray of shape (n_inputs,)
        Scratch for the feature vector (float64).
    x : torch.Tensor of shape (1, n_inputs)
        The network input (the network's dtype).
    net_state : tuple of torch.Tensor
        The network's recurrent state ((h, c) for LSTM, (h,) for GRU, () for NARX).
    corrections : ndarray of shape (taps,), µm
        The model-rate corrections the interpolation weighs, oldest first
        (c_m(j), c_m(j+1) for linear); the last is the newest network output.
    fill : bool
        True until the first network output, which then fills every slot.
    phase : int
        Loop cycles since the last model-rate sample, 0 … D − 1.
    warm : int
        Cycles left until the output is real (P at reset).
    model_warm : int
        Model-rate samples left until the network runs (m + e at reset).
    last : float
        The previous output (slew limiter memory), µm.
    hold : float
        The clamped initial desired, returned while ``warm > 0``, µm.
    newest : float
        The last accepted desired sample, µm.
    previous : float
        The one before it (the reset value at first), µm; with ``newest`` it
        gives the velocity that :meth:`StreamingCompensator.end_tail` continues.
    faults : int
        Refused desired samples (non-finite or outside :func:`accepted_range`),
        each replaced by ``newest``.
    last_fault : bool
        Whether the latest step refused its input.
    internal_faults : int
        Non-finite network outputs or references caught (see the module notes).
    last_internal_fault : bool
        Whether the latest step caught one.
    """

    desired: np.ndarray
    head: int
    positions: np.ndarray
    features: np.ndarray
    x: torch.Tensor
    net_state: tuple
    corrections: np.ndarray
    phase: int
    warm: int
    model_warm: int
    last: float
    hold: float
    newest: float
    faults: int
    previous: float = 0.0
    raw: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    raw_head: int = 0
    lead: int = 0
    fill: bool = True
    last_fault: bool = False
    internal_faults: int = 0
    last_internal_fault: bool = False


def stream_end_tail(model: InverseModel, desired: np.ndarray) -> np.ndarray:
    """The P samples :meth:`StreamingCompensator.finish` feeds after streaming ``desired``, µm.

    Computed without streaming: the last two samples the step would have
    accepted (a refused sample counts as the accepted one before it; the
    first sample is the reset value). For drivers of the same algorithm, e.g.
    the generated C's test harness, which feed ``desired`` and then these.
    """
    yd = np.asarray(desired, dtype=float)
    if yd.ndim != 1 or yd.size < 1:
        raise DataError(f"desired must be a non-empty 1-D array, got shape {yd.shape}")
    a_lo, a_hi = accepted_range(tuple(float(v) for v in model.stroke_um))
    with np.errstate(invalid="ignore"):
        ok = np.flatnonzero((yd >= a_lo) & (yd <= a_hi))

    def last_accepted(n: int) -> float:
        kept = ok[ok < n]
        return float(yd[kept[-1]]) if kept.size else float(yd[0])

    newest, previous = last_accepted(yd.size), last_accepted(yd.size - 1)
    env = model.envelope
    return end_tail(
        newest,
        (newest - previous) / model.loop_dt,
        model.loop_dt,
        preview_samples(model.spec),
        deceleration_um_s2=end_deceleration(env.acceleration_um_s2),
        stroke_um=env.stroke_um,
    )


class StreamingCompensator:
    """A trained inverse model as a real-time, per-cycle compensator.

    Parameters
    ----------
    model : InverseModel
        The trained model; its network is not modified.
    dtype : torch.dtype
        Precision of the network: ``torch.float32`` reproduces
        :meth:`InverseModel.compensate`; ``torch.float64`` runs a double copy
        (the reference for float64 generated C).

    Examples
    --------
    >>> from piezotrack.learn.model import Envelope
    >>> from piezotrack.learn.networks import build_network
    >>> spec = FeatureSpec()
    >>> net = build_network("gru", spec.n_inputs, hidden=8).eval()
    >>> model = InverseModel(net, spec, 1e-4, (0, 60), 5000.0, Envelope((0, 60), 5e3, 1e6))
    >>> comp = StreamingCompensator(model)
    >>> comp.preview
    100
    >>> comp.reset(30.0)
    >>> [comp.step(30.0) for _ in range(3)]
    [30.0, 30.0, 30.0]
    """

    def __init__(self, model: InverseModel, *, dtype: torch.dtype = torch.float32) -> None:
        if dtype not in (torch.float32, torch.float64):
            raise ConfigError(f"dtype must be torch.float32 or torch.float64, got {dtype}")
        self.model = model
        self.dtype = dtype
        self.spec = model.spec.validate()
        net = model.network
        if dtype != net.in_mean.dtype or net.in_mean.device.type != "cpu":
            net = copy.deepcopy(net).to(device="cpu", dtype=dtype)
        self.network = net.eval()
        check_streamable(model)
        self.preview = preview_samples(self.spec)
        self.taps = np.asarray(self.spec.input_filter, dtype=float)
        self.n_taps = self.taps.size
        self.core_preview = self.preview - self.spec.filter_half
        self.margin = difference_margin(self.spec)
        self.dt_m = model.model_dt
        self.weights = interpolation_weights(self.spec.interpolation, self.spec.decimation)
        self.slots = self.weights.shape[1]
        self.max_step = model.rate_limit_um_s * model.loop_dt
        self.stroke = tuple(float(v) for v in model.stroke_um)
        self.accepted = accepted_range(self.stroke)
        self.state: StreamState | None = None

    @property
    def latency_s(self) -> float:
        """The preview P in seconds."""
        return self.preview * self.model.loop_dt

    @property
    def faults(self) -> int:
        """Desired samples refused since ``reset`` (0 before it)."""
        return self.state.faults if self.state is not None else 0

    @property
    def last_fault(self) -> bool:
        """Whether the latest ``step`` refused its input."""
        return self.state.last_fault if self.state is not None else False

    @property
    def internal_faults(self) -> int:
        """Non-finite network outputs or references caught since ``reset``."""
        return self.state.internal_faults if self.state is not None else 0

    def reset(self, initial_desired: float) -> None:
        """Start at rest at ``initial_desired`` (µm): fill every buffer with it.

        Raises
        ------
        DataError
            If ``initial_desired`` is not finite or outside :func:`accepted_range`.
        """
        y0 = float(initial_desired)
        a_lo, a_hi = self.accepted
        if not a_lo <= y0 <= a_hi:
            raise DataError(
                f"initial_desired must be a finite position in µm within {a_lo:g} .. {a_hi:g} "
                f"(the stroke {self.stroke[0]:g} .. {self.stroke[1]:g} µm widened by one span), "
                f"got {initial_desired!r}"
            )
        spec = self.spec
        lo, hi = self.stroke
        hold = clamp(y0, lo, hi)
        self.state = StreamState(
            desired=np.full(self.core_preview, y0),
            head=0,
            positions=np.full(position_buffer_length(spec), y0),
            features=np.zeros(spec.n_inputs),
            x=torch.zeros(1, spec.n_inputs, dtype=self.dtype),
            net_state=tuple(t.to(self.dtype) for t in self.network.initial_state(1)),
            corrections=np.zeros(self.slots),
            phase=0,
            warm=self.core_preview,
            model_warm=spec.future + self.margin,
            last=hold,
            hold=hold,
            newest=y0,
            faults=0,
            previous=y0,
            raw=np.full(2 * self.n_taps, y0),
            raw_head=0,
            lead=spec.filter_half,
        )
        if self.network.kind != "narx":  # warm the recurrent state up at rest, as the offline model does
            for _ in range(WARMUP_STEPS):
                self._network_step(self.state)
            self.state.corrections[:] = 0.0
            self.state.fill = True
            self.state.internal_faults = 0
            self.state.last_internal_fault = False

    def step(self, newest_desired: float) -> float:
        """One loop cycle: take yd(t) (µm), return the reference yr(t − P) (µm).

        A refused ``newest_desired`` (non-finite, outside :func:`accepted_range`
        or not a number) is replaced by the last accepted sample, counted in
        :attr:`faults` and flagged in :attr:`last_fault`; a real-time loop must
        not raise. The result is always finite and inside the stroke.
        """
        s = self.state
        if s is None:
            raise DataError("call reset(initial_desired) before step()")
        try:
            yd_new = float(newest_desired)
        except (TypeError, ValueError, OverflowError):
            yd_new = math.nan
        a_lo, a_hi = self.accepted
        s.last_internal_fault = False
        if a_lo <= yd_new <= a_hi:  # False for NaN: never let it into the network state
            s.last_fault = False
        else:
            yd_new = s.newest
            s.faults += 1
            s.last_fault = True
        s.previous = s.newest
        s.newest = yd_new
        spec = self.spec
        n_taps = self.n_taps
        if n_taps:  # the input filter: u(t) = F(yd)(t - H) from the last 2H + 1 samples
            h = s.raw_head
            s.raw[h] = yd_new
            s.raw[h + n_taps] = yd_new
            h = h + 1 if h + 1 < n_taps else 0
            s.raw_head = h
            yd_new = float(np.dot(self.taps, s.raw[h : h + n_taps]))
        if s.phase == 0:  # a new model-rate sample: shift it in, maybe run the network
            s.positions[:-1] = s.positions[1:]
            s.positions[-1] = yd_new
            if s.model_warm > 0:
                s.model_warm -= 1
            else:
                cs = s.corrections
                cs[:-1] = cs[1:]
                c = self._network_step(s)
                if s.fill:  # the first output: offline takes c_m(j < 0) = c_m(0)
                    cs[:] = c
                    s.fill = False
                else:
                    cs[-1] = c
        r = s.phase
        s.phase = r + 1 if r + 1 < spec.decimation else 0
        yd_old = s.desired[s.head]  # F(yd)(t − P)
        s.desired[s.head] = yd_new
        s.head = s.head + 1 if s.head + 1 < self.core_preview else 0
        if s.warm > 0:
            s.warm -= 1
            return s.hold
        w, cs = self.weights[r], s.corrections
        c = 0.0
        for i in range(self.slots):
            c += w[i] * cs[i]
        value = yd_old + c
        if not math.isfinite(value):  # last line: cannot happen with finite corrections
            value = s.last
            s.internal_faults += 1
            s.last_internal_fault = True
        lo, hi = self.stroke
        value = clamp(value, lo, hi)
        if s.warm == 0:  # the first real output is not slew-limited (as offline)
            s.warm = -1
        else:
            value = clamp(value, s.last - self.max_step, s.last + self.max_step)
        s.last = value
        if s.lead > 0:  # yr(k < 0): the filtered trajectory moving before the first sample
            s.lead -= 1
            return s.hold
        return value

    def _network_step(self, s: StreamState) -> float:
        spec = self.spec
        e, w, n = self.margin, spec.window, spec.past
        p = s.positions
        f = s.features
        f[:w] = p[e : e + w]
        if spec.channels >= 2:
            f[w : 2 * w] = (p[e + 1 : e + 1 + w] - p[e - 1 : e - 1 + w]) / (2 * self.dt_m)
        if spec.channels >= 3:
            f[2 * w :] = (p[e + 1 : e + 1 + w] - 2 * p[e : e + w] + p[e - 1 : e - 1 + w]) / self.dt_m**2
        s.x[0].copy_(torch.from_numpy(f))
        with torch.inference_mode():
            out, s.net_state = self.network.step(s.x, s.net_state)
        o = float(out[0])
        c = o if spec.target == "correction" else o - float(p[e + n])
        if not math.isfinite(c):  # hold the correction, restart the recurrent state
            s.internal_faults += 1
            s.last_internal_fault = True
            s.net_state = tuple(t.to(self.dtype) for t in self.network.initial_state(1))
            return float(s.corrections[-2]) if self.slots >= 2 else 0.0  # the previous newest
        return c

    def end_tail(self) -> np.ndarray:
        """The P desired samples that continue the stream past its newest sample, µm.

        The continuation of :func:`~piezotrack.learn.features.extend_end`
        from the newest accepted sample at the velocity of the last two, as
        :meth:`InverseModel.extend_end <piezotrack.learn.model.InverseModel.extend_end>`
        does offline. Allocates; call it once, at the end.
        """
        s = self.state
        if s is None:
            raise DataError("call reset(initial_desired) before end_tail()")
        env = self.model.envelope
        return end_tail(
            s.newest,
            (s.newest - s.previous) / self.model.loop_dt,
            self.model.loop_dt,
            self.preview,
            deceleration_um_s2=end_deceleration(env.acceleration_um_s2),
            stroke_um=env.stroke_um,
        )

    def finish(self) -> np.ndarray:
        """End the trajectory: step through :meth:`end_tail`, return the last P references (P,), µm.

        After the last desired sample has been stepped, these are the
        references of the last P desired samples, compensated with the same
        end as offline. The state is then past the end; ``reset`` before the
        next trajectory.
        """
        return np.array([self.step(value) for value in self.end_tail()])

    def run(self, desired: np.ndarray) -> np.ndarray:
        """Stream a whole trajectory and return the aligned reference.

        Resets at ``desired[0]``, steps through ``desired``, then
        :meth:`finish`, and drops the first P outputs.

        Parameters
        ----------
        desired : ndarray of shape (n,), µm

        Returns
        -------
        ndarray of shape (n,), µm
            yr(0 … n − 1), comparable with ``model.compensate(desired)``.
        """
        yd = np.asarray(desired, dtype=float)
        if yd.ndim != 1 or yd.size < 1:
            raise DataError(f"desired must be a non-empty 1-D array, got shape {yd.shape}")
        self.reset(yd[0])
        out = np.empty(yd.size + self.preview)
        for t, value in enumerate(yd):
            out[t] = self.step(value)
        out[yd.size :] = self.finish()
        return out[self.preview :]
