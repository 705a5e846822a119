"""Open-LSTM: an LSTM inverse of the *open-loop* plant as feed-forward beside PID.

The traditional framework of the seed paper's Fig. 1(a): a recurrent network
learns the inverse of the open-loop actuator, from the position trajectory to
the voltage that produced it, on open-loop recordings; at run time its
voltage for the desired trajectory is added to the output of the unchanged PI
feedback.

* **Excitation** (:meth:`OpenLSTM.excitation`): the twin with its controller
  off, driven by random smooth NURBS *voltages* (the same generator as the
  closed-loop excitation, in V instead of µm) over ``voltage_V`` and slewing
  up to ``slew_V_s`` (99th percentile of the fastest); ``voltage`` and the
  measured ``actual`` are recorded.
* **Features and training**: exactly those of Closed-LSTM
  (:mod:`piezotrack.learn.features`) — a window of low-passed measured
  positions and their velocities at the model rate — with the commanded
  voltage at the model rate as the target, fitted by
  :func:`~piezotrack.learn.training.train_network`.
* **Feed-forward** (:meth:`OpenLSTM.feedforward`): the network's voltage for
  the desired positions, interpolated back to the loop rate and clamped to
  the voltage range it was trained on, stored in the model (fitted on
  recordings: by default the range of their voltages, so a bipolar
  actuator's data is not clipped; on a twin: the excitation's range).
  Beside a closed loop it is taken relative to its first sample,
  ``ff = v - v(0)``, as for PI-PISMC: the loop starts at rest with its
  integrator holding the voltage of ``desired[0]``, so the integrator keeps
  the DC part and the feed-forward supplies the dynamic part. On an open-loop
  twin the absolute voltage drives the amplifier (no feedback at all).
* **Ends** (:func:`lead_in`, :func:`continuation`): the network's state and
  its preview window need motion before the first and after the last sample.
  A trajectory that starts moving (mid-cycle) is preceded by its own first
  cycle (``initial_state``, as the PI inverse's; the outputs of the lead-in
  are discarded), one that ends moving is continued by its own last cycle
  (``final_state``), each the trajectory's point mirror where it holds no
  cycle; at rest, the window's padding (rest) is kept.

The trained network is kept as an
:class:`~piezotrack.learn.model.InverseModel` in ``model_`` (its spec's
``target`` is ``"reference"``: the network predicts its output directly, here
a voltage; ``meta["output"] == "voltage_V"``), so
:func:`~piezotrack.learn.model_file.save_model` and
:func:`~piezotrack.learn.model_file.load_model` store it and
:meth:`OpenLSTM.from_model` wraps a loaded one.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Sequence

import numpy as np

from piezotrack.baselines.prandtl_ishlinskii import INITIAL_STATES, starts_mid_cycle
from piezotrack.errors import ConfigError, DataError, EnvelopeRangeError
from piezotrack.learn.features import FeatureSpec, correction_to_loop_rate
from piezotrack.learn.model import Envelope, InverseModel
from piezotrack.learn.network_method import NetworkMethod, network_shape
from piezotrack.learn.training import TrainConfig, low_pass, training_meta, training_pairs
from piezotrack.methods.contract import (
    PLANT,
    RECORDINGS,
    UnsupportedPlantError,
    check_fitted,
    open_loop_plant,
    play_feedforward,
    register,
    with_drive_voltage,
)
from piezotrack.plant import FEEDFORWARD, Plant, describe_plant
from piezotrack.trajectories.excitation import excitation_references, record_batches
from piezotrack.trajectory import Trajectory

__all__ = ["END_STATES", "OpenLSTM", "continuation", "ends_moving", "lead_in", "open_loop_pairs", "own_cycle"]

logger = logging.getLogger(__name__)

#: What ``model_.meta["method"]`` says for an Open-LSTM model.
METHOD = "open_lstm"
#: What older model files say (read as :data:`METHOD`).
OLDER_METHODS = ("open-lstm",)
#: The twin excitation's voltage range when ``voltage_V`` is None, V.
DEFAULT_EXCITATION_V = (-20.0, 150.0)
#: The motion assumed before the first sample (``initial_state``) and after the last one (``final_state``):
#: ``"rest"`` at rest there (the window's own padding; the network starts from its zero state),
#: ``"cycle"`` the trajectory's own first (last) cycle run before (after) it, its point mirror where it
#: holds no cycle, ``"auto"`` the cycle when the trajectory starts (ends) moving and rest otherwise:
#: moving as the PI inverse judges it (:func:`~piezotrack.baselines.prandtl_ishlinskii.starts_mid_cycle`)
#: or within the samples the network's window and the smoothing reach (:func:`ends_moving`), so a
#: start or an end at a turning point (momentarily still) counts as moving.
#: The same names as :data:`~piezotrack.baselines.prandtl_ishlinskii.INITIAL_STATES`.
END_STATES = INITIAL_STATES
#: Shortest lead-in and continuation, model steps (the cycle is repeated to reach it).
END_STEPS = 500
#: ... and at least this many time constants of the ``smooth_hz`` low-pass, 1 / (2 pi f).
END_SMOOTHING_TAUS = 30.0


def open_loop_pairs(
    recordings: Sequence[Trajectory], spec: FeatureSpec, filter_hz: float | None
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Feature sequences (positions in) and voltage targets, one pair per open-loop recording.

    :func:`~piezotrack.learn.training.training_pairs` with the ``voltage`` (V) as the target.
    """
    return training_pairs(recordings, spec, filter_hz, target_signal="voltage")


def _feedforward_envelope_error(exc: EnvelopeRangeError, filter_hz: float | None) -> EnvelopeRangeError:
    """The envelope refusal in the words of a feed-forward, with the likely cause of a speed finding."""
    findings = getattr(exc, "findings", ())
    text = "; ".join(str(f) for f in findings) or str(exc)
    fast = [f for f in findings if getattr(f, "quantity", None) in ("velocity", "acceleration")]
    if fast:
        further = round((filter_hz or 100.0) / 5, 1)
        what = "a zero-phase low-pass" + (
            f" below the {filter_hz:g} Hz one the training positions went through" if filter_hz else ""
        )
        hint = (
            "A measured displacement used as the desired trajectory moves this fast through its sensor noise, "
            f"not its motion: smooth it (smooth_hz={further:g}, {what}), or accept the speed with "
            "allow_extrapolation=True"
        )
        suggest = {"smooth_hz": f"{further:g}", "allow_extrapolation": ""}
    else:
        hint = "Identify on data that covers it, or feed forward anyway with allow_extrapolation=True"
        suggest = {"allow_extrapolation": ""}
    return EnvelopeRangeError(
        f"the desired trajectory leaves the Open-LSTM's training envelope: {text}. {hint}",
        findings=findings,
        suggest=suggest,
    )


def own_cycle(x: np.ndarray, *, fraction: float = 0.02) -> int | None:
    """Length k (samples) of a trajectory's first cycle, or None when it holds none.

    ``x[:k]`` runs from ``x[0]`` through the next two turning points (where ``x`` comes back by
    ``fraction`` of its span from its running extreme, as in
    :func:`~piezotrack.baselines.prandtl_ishlinskii.cycle_lead_in`) and back to ``x[0]``, passing it
    the way it started (``x[k]`` the sample nearest to ``x[0]`` there), so ``x[:k]`` repeated joins
    ``x`` continuously. Reversed (``own_cycle(x[::-1])``): the last cycle.

    >>> t = np.arange(2500) / 1000
    >>> own_cycle(np.sin(2 * np.pi * t)), own_cycle(t)
    (1000, None)
    """
    x = np.asarray(x, dtype=float)
    m = max(5, x.size // 200)
    if x.size < 2 * m:
        return None
    band = fraction * float(np.ptp(x))
    rising = bool(np.median(x[m : 2 * m]) >= np.median(x[:m]))

    def turning(k0: int, up: bool) -> int | None:
        seg = x[k0:]
        run = np.maximum.accumulate(seg) if up else np.minimum.accumulate(seg)
        back = np.flatnonzero((run - seg > band) if up else (seg - run > band))
        if not back.size:
            return None
        head = seg[: int(back[0])]
        return k0 + int(np.argmax(head) if up else np.argmin(head))

    ka = turning(0, rising)
    kb = None if ka is None else turning(ka, not rising)
    if kb is None:
        return None
    x0 = float(x[0])
    past = np.flatnonzero(x[kb:] >= x0 if rising else x[kb:] <= x0)
    if not past.size:
        return None
    k = kb + int(past[0])
    if k > kb and abs(x[k - 1] - x0) < abs(x[k] - x0):
        k -= 1
    return k if k >= 2 * m else None


def ends_moving(x: np.ndarray, horizon: int, *, fraction: float = 0.01) -> bool:
    """Whether a trajectory still moves within its last ``horizon`` samples (it does not end at rest).

    Moving: the medians of a few samples (max(5, n // 200)) at its end, ``horizon / 2`` and
    ``horizon`` samples before it spread by more than ``fraction`` of its span. Over the horizon
    a preview looks ahead, so a turning point at the end (momentarily still) counts as moving.

    >>> t = np.arange(1250) / 1000
    >>> ends_moving(np.sin(2 * np.pi * t), 50), ends_moving(np.minimum(t, 1.0), 50)
    (True, False)
    """
    x = np.asarray(x, dtype=float)
    m = max(5, x.size // 200)
    horizon = min(max(int(horizon), 2 * m), x.size - m)
    if horizon < m:
        return False
    span = float(np.ptp(x))
    n = x.size
    medians = [float(np.median(x[n - k - m : n - k])) for k in (0, horizon // 2, horizon)]
    return bool(span > 0 and max(medians) - min(medians) > fraction * span)


def _mirror(x: np.ndarray, samples: int, stroke_um: tuple[float, float] | None) -> np.ndarray:
    """The point mirror of x's first ``samples`` + 1 samples about x[0], before it (clipped to the stroke)."""
    out = 2 * x[0] - x[samples:0:-1]
    return np.clip(out, *stroke_um) if stroke_um is not None else out


def lead_in(
    x: np.ndarray,
    samples: int,
    *,
    step: int = 1,
    detect: np.ndarray | None = None,
    stroke_um: tuple[float, float] | None = None,
) -> tuple[np.ndarray, str]:
    """Positions to run before ``x`` (µm) so that a recurrent network holds the state of its own motion.

    The trajectory's own first cycle (:func:`own_cycle`), repeated to at least ``samples`` samples
    and cut to a whole number of ``step`` samples (the model's decimation, so the model steps of
    ``x`` stay where they were); where ``x`` holds no cycle, its point mirror about ``x[0]``
    (``2 x[0] - x[k]`` before it: position and velocity continue, clipped to ``stroke_um``), as long
    as ``x`` allows. ``detect``: ``x`` smoothed, to find the cycle in (default ``x``).

    Returns
    -------
    lead : ndarray, µm
    kind : {"cycle", "mirror"}

    >>> t = np.arange(2500) / 1000
    >>> lead, kind = lead_in(np.sin(2 * np.pi * t), 1500, step=10)
    >>> kind, lead.size, bool(np.allclose(lead[-1000:], np.sin(2 * np.pi * t[:1000])))
    ('cycle', 1500, True)
    """
    x = np.asarray(x, dtype=float)
    step = max(int(step), 1)
    k = own_cycle(x if detect is None else detect)
    if k is not None:
        size = -(-max(int(samples), k) // step) * step
        return np.tile(x[:k], -(-size // k))[-size:], "cycle"
    size = min(int(samples), x.size - 1) // step * step
    return _mirror(x, size, stroke_um), "mirror"


def continuation(
    x: np.ndarray, samples: int, *, detect: np.ndarray | None = None, stroke_um: tuple[float, float] | None = None
) -> tuple[np.ndarray, str]:
    """Positions (µm) continuing ``x`` past its end along its own motion: its last cycle, repeated.

    :func:`lead_in` of the reversed trajectory, reversed: the last cycle (at least ``samples``
    samples), or the point mirror about ``x[-1]`` where ``x`` holds no cycle.

    >>> t = np.arange(2500) / 1000
    >>> tail, kind = continuation(np.sin(2 * np.pi * t), 800)
    >>> kind, tail.size, bool(np.allclose(tail, np.sin(2 * np.pi * (2.5 + np.arange(1000) / 1000))))
    ('cycle', 1000, True)
    """
    x = np.asarray(x, dtype=float)
    back, kind = lead_in(
        x[::-1], samples, detect=None if detect is None else np.asarray(detect)[::-1], stroke_um=stroke_um
    )
    return back[::-1].copy(), kind


@register("open_lstm")
class OpenLSTM(NetworkMethod):
    """LSTM inverse of the open-loop plant, used as feed-forward beside the PI loop.

    Parameters
    ----------
    network : {"lstm", "gru", "narx"}
        The inverse network (the paper: an LSTM, 2 x 64 with dropout 0.2).
    features : FeatureSpec, optional
        Feature set, window and model rate (default: Closed-LSTM's,
        positions and velocities, 8 past and 8 future steps at 1 kHz). Its
        ``target`` is ignored: the target is the voltage.
    hidden, layers, dropout, skip : int, int, float, bool
        Recurrent network shape; ``skip`` adds a least-squares linear path.
    input_filter_hz : float or None
        Zero-phase low-pass on the measured training positions, Hz.
    train : TrainConfig, optional
    count, duration_s : int, float
        Open-loop excitation recorded by :meth:`fit` on a twin: ``count``
        voltage trajectories of ``duration_s`` s.
    voltage_V : (float, float) or None
        Range of the excitation voltages and clamp of the feed-forward, V.
        None (default): a twin's excitation spans -20..150 V (below 0 V
        because the PI loop needs about -16 V to hold 0 µm on the twin's
        descending branch) and that is the clamp; a model fitted on
        recordings is clamped to the range of their voltages (so a bipolar
        actuator's data is not clipped).
    slew_V_s : float
        99th percentile of |dV/dt| of the fastest excitation, V/s (4000 V/s
        moves the twin at about 1600 µm/s, the 50 rad/s sine's speed).
    levels : int
        Speed levels of the excitation (slow to ``slew_V_s``).
    seed : int
        Seeds the excitation voltages and the open-loop twin's noise.

    Attributes
    ----------
    model_ : InverseModel
        The trained network with its spec, envelope (of the training
        positions) and metadata.
    history_ : dict
        Training history (see :func:`~piezotrack.learn.training.train_network`).

    Examples
    --------
    >>> method = OpenLSTM(hidden=8, count=4, duration_s=0.6, features=FeatureSpec("pos+vel", 2, 2, 10),
    ...                   train=TrainConfig(epochs=1, seq_len=40, burn_in=5, threads=1))
    >>> from piezotrack.twin import TwinPlant
    >>> method = method.fit(TwinPlant(), progress=False)
    >>> t = np.arange(3000) * 1e-4
    >>> desired = Trajectory(1e-4, {"desired": 30 + 10 * np.sin(5 * t)})
    >>> sorted(method.track(TwinPlant(), desired, allow_extrapolation=True).signals)
    ['actual', 'desired', 'feedforward', 'reference', 'true', 'voltage']
    """

    name = "open_lstm"
    display_name = "Open-LSTM"
    #: What :func:`~piezotrack.baselines.identify.save_feedforward` writes it as.
    feedforward_kind = METHOD
    commands = FEEDFORWARD
    fits_on = (PLANT, RECORDINGS)
    # needs_feedback: NetworkMethod's
    tiny_params: dict = {**NetworkMethod.tiny_params, "count": 2, "duration_s": 0.6, "slew_V_s": 800.0, "seed": 3}
    nested = {"features": FeatureSpec, "train": TrainConfig}

    def __init__(
        self,
        network: str = "lstm",
        features: FeatureSpec | None = None,
        hidden: int = 64,
        layers: int = 2,
        dropout: float = 0.2,
        skip: bool = True,
        input_filter_hz: float | None = 250.0,
        train: TrainConfig | None = None,
        count: int = 32,
        duration_s: float = 4.0,
        voltage_V: tuple[float, float] | None = None,
        slew_V_s: float = 4000.0,
        levels: int = 4,
        seed: int = 0,
    ) -> None:
        self.store_params(locals())

    def _spec(self) -> FeatureSpec:
        return dataclasses.replace(self.features or FeatureSpec(), target="reference").validate()

    def _voltage_range(self) -> tuple[float, float]:
        if self.voltage_V is None:
            return DEFAULT_EXCITATION_V
        lo, hi = (float(v) for v in self.voltage_V)
        if not hi > lo:
            raise ConfigError(f"voltage_V must be (low, high) with high > low, got {self.voltage_V!r}")
        return lo, hi

    def excitation(self, plant: Plant) -> list[Trajectory]:
        """Open-loop recordings (``voltage``, ``actual``) of random NURBS voltages on ``plant`` in open loop.

        The plant in open loop (:func:`~piezotrack.methods.contract.open_loop_plant`: kept if its
        feedback is open, else rebuilt with ``with_feedback("open")``),
        seeded with ``seed``; the voltages come from
        :func:`~piezotrack.trajectories.excitation.excitation_references` in V, within the
        plant's declared ``limits.voltage_V``.
        """
        if int(self.count) != self.count or self.count < 1:
            raise ConfigError(f"count must be a whole number >= 1, got {self.count!r}")
        lo, hi = self._voltage_range()
        twin = open_loop_plant(plant)
        if twin is None:
            raise UnsupportedPlantError(f"OpenLSTM.excitation plays voltages on a plant, got {type(plant).__name__}")
        twin.reset(seed=self.seed)
        amp_lo, amp_hi = twin.limits.voltage_V
        lo, hi = max(lo, amp_lo), min(hi, amp_hi)
        drives = excitation_references(
            int(self.count),
            self.duration_s,
            1 / twin.dt,
            seed=self.seed,
            velocity_um_s=self.slew_V_s,
            stroke_um=(lo, hi),
            levels=self.levels,
        )
        drives = [np.clip(d, lo, hi) for d in drives]
        runs = record_batches(twin, [np.zeros_like(d) for d in drives], names="open", feedforward_V=drives)
        return [with_drive_voltage(run) for run in runs]

    def fit(self, source: Plant | Sequence[Trajectory], *, progress: bool = True) -> OpenLSTM:
        """Learn the open-loop inverse.

        Parameters
        ----------
        source : Plant or sequence of Trajectory
            A plant in open loop, or one that can be switched to open loop such as the twin (its
            open-loop excitation is recorded here, see :meth:`excitation`), or
            open-loop recordings with ``voltage`` and ``actual`` from any plant.
        progress : bool
            Show the training progress bar.
        """
        spec = self._spec()
        train = self.train or TrainConfig()
        plant = open_loop_plant(source)
        from_plant = plant is not None
        if from_plant:
            recordings = self.excitation(plant)
        elif isinstance(source, (list, tuple)) and all(isinstance(r, Trajectory) for r in source):
            recordings = list(source)
        else:
            got = describe_plant(source) if isinstance(source, Plant) else type(source).__name__
            raise UnsupportedPlantError(
                "OpenLSTM.fit takes a plant it can switch to open loop (as the twin; excited here) or a list of "
                f"open-loop recordings (Trajectories with 'voltage' and 'actual'), got {got}"
            )
        if not recordings:
            raise DataError("no open-loop recordings to train on")
        net, history = self._train(
            recordings, spec, self.input_filter_hz, train, target_signal="voltage", progress=progress
        )
        loop_dt = recordings[0].dt
        # the envelope of the measured positions, low-passed like the network's input, at the loop rate
        positions = [low_pass(r["actual"], loop_dt, self.input_filter_hz) for r in recordings]
        envelope = Envelope.covering(positions, loop_dt)
        voltages = np.concatenate([r["voltage"] for r in recordings])
        trained = (float(voltages.min()), float(voltages.max()))
        if not trained[1] > trained[0]:
            raise DataError(f"the training voltages are all {trained[0]:g} V; an open-loop inverse needs them to vary")
        # Recordings: the clamp is the range of their voltages unless voltage_V was given;
        # a plant: the excitation's designed range (voltage_V or -20..150 V) within the amplifier's.
        clamp = trained if self.voltage_V is None and not from_plant else self._voltage_range()
        if from_plant:
            amp_lo, amp_hi = plant.limits.voltage_V
            clamp = (max(clamp[0], amp_lo), min(clamp[1], amp_hi))
        self._adopt(
            InverseModel(
                network=net,
                spec=spec,
                loop_dt=loop_dt,
                stroke_um=envelope.stroke_um,
                rate_limit_um_s=envelope.velocity_um_s,
                envelope=envelope,
                meta=training_meta(
                    METHOD,
                    train,
                    self.input_filter_hz,
                    recordings,
                    history,
                    output="voltage_V",
                    voltage_V=[float(clamp[0]), float(clamp[1])],
                    trained_voltage_V=[trained[0], trained[1]],
                ),
            ),
            history,
        )
        return self

    @classmethod
    def from_model(cls, model: InverseModel) -> OpenLSTM:
        """Wrap a loaded Open-LSTM model (``meta["method"] == "open_lstm"``) as a fitted method."""
        if model.meta.get("method") not in (METHOD, *OLDER_METHODS):
            raise DataError(
                f"this model was trained as {model.meta.get('method')!r}, not as an "
                f"Open-LSTM ({METHOD!r}); it does not predict voltages"
            )
        lo, hi = model.meta.get("voltage_V") or model.meta["trained_voltage_V"]
        net = model.network
        method = cls(
            network=net.kind,
            features=model.spec,
            input_filter_hz=model.meta.get("input_filter_hz"),
            voltage_V=(float(lo), float(hi)),
            **network_shape(net),
        )
        method._adopt(model)
        return method

    def feedforward(
        self,
        desired_um: np.ndarray,
        *,
        allow_extrapolation: bool = False,
        smooth_hz: float | None = None,
        initial_state: str = "auto",
        final_state: str = "auto",
        dt: float | None = None,
    ) -> np.ndarray:
        """The network's voltage (V, shape (n,)) for desired positions (µm, shape (n,), loop rate).

        Absolute, clamped to the model's ``meta["voltage_V"]`` (the training voltages' range
        unless ``voltage_V`` was given; within the amplifier's range); :meth:`track` takes it
        relative to its first sample beside a closed loop. Outside the
        training envelope raises EnvelopeError unless ``allow_extrapolation``.

        Parameters
        ----------
        desired_um : ndarray of shape (n,), µm
        allow_extrapolation : bool
        smooth_hz : float, optional
            A further zero-phase low-pass (Hz) of the desired positions (for a measured
            displacement with sensor noise), over the trajectory with its lead-in and
            continuation, so the filter's own ends fall outside it. The training input
            filter (``input_filter_hz``, the low-pass the training positions went through)
            is always applied first, so the network and the envelope check see the desired
            positions as training saw the measured ones.
        initial_state, final_state : {"auto", "rest", "cycle"}
            The motion before the first and after the last sample (see :data:`END_STATES`): by
            default a trajectory that starts moving (mid-cycle) is preceded by its own first cycle
            (:func:`lead_in`; the network's outputs there are discarded), with a warning, and one
            that ends moving is continued by its own last cycle (:func:`continuation`), instead of
            starting the network from rest and stopping its preview dead. ``"rest"`` on both is the
            old behaviour.
        dt : float, optional
            The desired trajectory's sample time, s; must equal the model's loop rate.
        """
        check_fitted(self, "model_")
        for name, value in (("initial_state", initial_state), ("final_state", final_state)):
            if value not in END_STATES:
                raise ConfigError(f"{name} must be one of {', '.join(END_STATES)}, got {value!r}")
        model = self.model_
        raw = np.asarray(desired_um, dtype=float)
        if raw.ndim != 1 or raw.size < 2:
            raise DataError(f"a desired trajectory must be a 1-D array of at least 2 samples, got shape {raw.shape}")
        if dt is not None and not np.isclose(dt, model.loop_dt, rtol=1e-6):
            model.check_desired(raw, dt=dt, allow_extrapolation=True)  # raises the explanation
        if not np.isfinite(raw).all():
            model.check_desired(raw, allow_extrapolation=True)  # raises the explanation

        # One signal path: the network learnt from positions low-passed at input_filter_hz, so the
        # desired positions go through that same low-pass (then through smooth_hz's, if asked for)
        def smooth(y: np.ndarray) -> np.ndarray:
            y = low_pass(y, model.loop_dt, self.input_filter_hz)
            return low_pass(y, model.loop_dt, smooth_hz) if smooth_hz else y

        corners = [c for c in (smooth_hz, self.input_filter_hz) if c]
        slowest = min(corners) if corners else None  # the filter that settles slowest sets the ends' length
        # where the motion is judged and the cycles found: smoothed over the trajectory's point mirrors
        # at both ends, so the low-pass's own ends do not bend it
        pad = min(raw.size - 1, self._end_samples(slowest))
        detect = smooth(np.concatenate([_mirror(raw, pad, None), raw, _mirror(raw[::-1], pad, None)[::-1]]))
        detect = detect[pad : pad + raw.size]
        lead = tail = np.zeros(0)
        samples = self._end_samples(slowest)
        stroke = model.envelope.stroke_um
        horizon = self._horizon(slowest)
        moving = starts_mid_cycle(detect) or ends_moving(detect[::-1], horizon)
        if initial_state == "cycle" or (initial_state == "auto" and moving):
            lead, kind = lead_in(raw, samples, step=model.spec.decimation, detect=detect, stroke_um=stroke)
            if initial_state == "auto":
                logger.warning(
                    "the desired trajectory starts mid-cycle (moving at %.4g µm); the network's state cannot know "
                    "the motion before it, so it is first run over %s (%.3g s, its voltage discarded). Start the "
                    "trajectory from rest, or set initial_state='rest' or 'cycle' to choose",
                    detect[0],
                    "the trajectory's own first cycle" if kind == "cycle" else "the trajectory's point mirror",
                    lead.size * model.loop_dt,
                )
        if final_state == "cycle" or (final_state == "auto" and ends_moving(detect, horizon)):
            tail, kind = continuation(raw, samples, detect=detect, stroke_um=stroke)
            logger.info(
                "the desired trajectory ends moving; its preview continues it by %s (%.3g s)",
                "its own last cycle" if kind == "cycle" else "its point mirror",
                tail.size * model.loop_dt,
            )
        z = smooth(np.concatenate([lead, raw, tail]))
        yd = z[lead.size : lead.size + raw.size]
        try:
            model.check_desired(yd, allow_extrapolation=allow_extrapolation)
        except EnvelopeRangeError as exc:
            raise _feedforward_envelope_error(exc, self.input_filter_hz) from None
        return self.voltage_of(z)[lead.size : lead.size + raw.size]

    def _horizon(self, smooth_hz: float | None) -> int:
        """Loop samples past its end that reach a trajectory's last sample: the preview, and the low-pass's."""
        spec = self.model_.spec
        reach = spec.decimation * (spec.future + 2) + spec.filter_half
        if smooth_hz:
            reach += int(np.ceil(5 / (2 * np.pi * smooth_hz * self.model_.loop_dt)))
        return reach

    def _end_samples(self, smooth_hz: float | None) -> int:
        """Loop samples of lead-in and continuation: :data:`END_STEPS` model steps, and the low-pass's settling."""
        model = self.model_
        samples = END_STEPS * model.spec.decimation
        if smooth_hz:
            samples = max(samples, int(np.ceil(END_SMOOTHING_TAUS / (2 * np.pi * smooth_hz * model.loop_dt))))
        return samples

    def voltage_of(self, positions_um: np.ndarray) -> np.ndarray:
        """The network's clamped voltage (V, shape (n,)) for positions (µm, loop rate), unchecked.

        :meth:`feedforward` without the envelope checks (for scoring on measured positions).
        """
        check_fitted(self, "model_")
        model = self.model_
        yd = np.asarray(positions_um, dtype=float)
        # The same prediction as Closed-LSTM's (InverseModel.predict_output), without the warm-up at rest
        # that Closed-LSTM uses, as Open-LSTM's published figures were measured.
        out = model.predict_output(yd, warmup_steps=0)
        v = correction_to_loop_rate(out, yd.size, model.spec.decimation)
        lo, hi = model.meta["voltage_V"]
        return np.clip(v, lo, hi)

    def track(self, plant: Plant, desired: Trajectory, *, allow_extrapolation: bool = False) -> Trajectory:
        """Play ``desired`` with the network's feed-forward beside the plant's own feedback.

        A closed-loop plant gets ``ff = v - v(0)`` (its reference is the
        desired trajectory); an open-loop twin gets the absolute voltage.
        Returns the recording with ``desired`` and ``feedforward`` added.
        """
        check_fitted(self, "model_")

        def voltage(yd: np.ndarray) -> np.ndarray:
            v = self.feedforward(yd, allow_extrapolation=allow_extrapolation)
            return v if plant.feedback == "open" else v - v[0]

        return play_feedforward(self, plant, desired, voltage)
