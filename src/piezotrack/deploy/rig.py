"""Driving a real rig from Python.

:class:`RigPlant` turns "play this reference, give me the measurement" into a
full :class:`~piezotrack.plant.Plant`: subclass it, declare ``dt`` and
``limits``, implement :meth:`RigPlant.play`. Validation (rate, NaN, stroke,
slew rate), the :class:`~piezotrack.trajectory.Trajectory` result and the
batched form come from the base class::

    class MyRig(RigPlant):
        def __init__(self, daq):
            super().__init__(dt=1e-4, limits=PlantLimits(stroke_um=(0.0, 60.0)))
            self.daq = daq

        def play(self, reference):
            return self.daq.play_and_record(reference)   # measured position, µm

A rig declares, as every plant does, the inputs it accepts and the feedback
law that runs inside it (``inputs``, ``feedback``): by default the reference
only, under a PI loop (``feedback="pi"``). A rig whose driver can add a
voltage to its controller's output sets ``accepts_feedforward = True`` and
takes it in ``play(reference, feedforward_V=...)``; feed-forward methods
(PI-PISMC, Open-LSTM) then run on it.

The digital twin (:class:`piezotrack.twin.TwinPlant`) is the reference
implementation of the contract. :func:`piezotrack.checks.check_plant` runs the
conformance checks (like Gymnasium's ``check_env``) on any plant, a rig among them.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from piezotrack.errors import DataError
from piezotrack.plant import FEEDFORWARD, REFERENCE, PlantLimits, as_reference_array
from piezotrack.trajectory import Trajectory


class RigPlant:
    """Base class for a plant played on real hardware (or anything external).

    Parameters
    ----------
    dt : float
        Sample time of the servo loop the reference is played at, s.
    limits : PlantLimits
        What the rig can take; references outside the stroke or faster than
        ``limits.velocity_um_s`` are refused before anything is played.
    name : str
        Prefix of the returned trajectories' names.
    feedback : str
        The feedback law running in the rig's controller, one of
        :data:`piezotrack.plant.FEEDBACK_LAWS` (``"other"`` for one
        piezotrack does not know).

    Notes
    -----
    A rig is not reproducible (``reproducible = False``): ``reset(seed)``
    only records the seed and calls :meth:`on_reset`. ``run_batch`` plays the
    references one after another.
    """

    #: Whether reset(seed) makes runs repeat exactly (a real rig cannot promise it).
    reproducible = False
    #: Refuse references faster than ``limits.velocity_um_s`` (a hardware safety net).
    check_velocity = True
    #: Whether :meth:`play` takes ``feedforward_V`` (V, added to the controller output); set in a subclass.
    accepts_feedforward = False

    def __init__(self, dt: float, limits: PlantLimits, *, name: str = "rig", feedback: str = "pi") -> None:
        self._dt = dt
        self._limits = limits
        self._feedback = feedback
        self.name = name
        self.seed: int | None = None
        self.runs = 0

    @property
    def dt(self) -> float:
        return self._dt

    @property
    def limits(self) -> PlantLimits:
        return self._limits

    @property
    def inputs(self) -> frozenset[str]:
        """``{"reference"}``, with ``"feedforward_V"`` where ``accepts_feedforward``."""
        return frozenset({REFERENCE, FEEDFORWARD} if self.accepts_feedforward else {REFERENCE})

    @property
    def feedback(self) -> str:
        return self._feedback

    def play(self, reference: np.ndarray, **inputs: np.ndarray) -> np.ndarray | Mapping[str, np.ndarray]:
        """Play ``reference`` (n,) µm at ``dt`` and return what was measured.

        Return the measured position (n,) µm, or a mapping with at least
        ``"actual"`` and optionally ``"voltage"`` (V), ``"true"`` (µm) or other
        recorded signals, each (n,). Implement this in a subclass. A rig with
        ``accepts_feedforward = True`` is also given ``feedforward_V`` (n,), V.
        """
        raise NotImplementedError(f"{type(self).__name__} must implement play(reference)")

    def on_reset(self, seed: int | None) -> None:
        """Hook called by :meth:`reset` (e.g. home the stage); does nothing by default."""

    def reset(self, seed: int | None = None) -> None:
        """Start a new sequence of runs; ``seed`` is recorded for the metadata."""
        self.seed = seed
        self.runs = 0
        self.on_reset(seed)

    def run(self, reference: np.ndarray | Trajectory, **inputs: np.ndarray) -> Trajectory:
        """Validate and play one reference; returns reference, actual and what ``play`` gave."""
        takes = sorted(self.inputs - {REFERENCE})
        unknown = sorted(set(inputs) - set(takes))
        if unknown:
            hint = (
                " (a subclass whose play() takes feedforward_V sets accepts_feedforward = True)"
                if FEEDFORWARD in unknown
                else ""
            )
            raise DataError(
                f"{type(self).__name__} takes {', '.join(takes) or 'no inputs'} beside the "
                f"reference, got {', '.join(unknown)}{hint}"
            )
        ref = as_reference_array(reference, self.limits, self.dt)
        extra = {}
        for key, value in inputs.items():
            arr = np.asarray(value, dtype=float)
            if arr.shape != ref.shape or not np.isfinite(arr).all():
                raise DataError(
                    f"{key} must be {ref.shape[0]} finite samples, one per reference sample, "
                    f"got shape {arr.shape}" + ("" if arr.shape != ref.shape else " with NaN or inf")
                )
            extra[key] = arr.copy()
        if self.check_velocity and ref.size > 1:
            self.limits.widened(1e-9).require(
                ref,
                self.dt,
                quantities=("velocity",),
                what="the reference",
                advice="slow the trajectory down, or raise limits.velocity_um_s if the rig can take it",
            )
        measured = self.play(ref.copy(), **extra)
        signals: dict[str, Any]
        if isinstance(measured, Mapping):
            signals = dict(measured)
            if "actual" not in signals:
                raise DataError(
                    f"{type(self).__name__}.play returned {sorted(signals)}; "
                    "it must include 'actual' (the measured position, µm)"
                )
        else:
            signals = {"actual": measured}
        for key, value in signals.items():
            arr = np.asarray(value, dtype=float)
            if arr.shape != ref.shape:
                raise DataError(
                    f"{type(self).__name__}.play returned {key!r} of shape "
                    f"{arr.shape}; expected {ref.shape}, one sample per reference "
                    "sample"
                )
            signals[key] = arr
        signals["reference"] = ref
        if FEEDFORWARD in extra:
            signals.setdefault("feedforward", extra[FEEDFORWARD])
        self.runs += 1
        return Trajectory(self.dt, signals, name=f"{self.name}{self.runs - 1}")

    def run_batch(self, references: np.ndarray, **inputs: np.ndarray) -> list[Trajectory]:
        """Play references (b, n) one after another."""
        refs = np.asarray(references, dtype=float)
        if refs.ndim != 2:
            raise DataError(f"references must have shape (batch, samples), got {refs.shape}")
        rows = {}
        for key, value in inputs.items():
            arr = np.asarray(value, dtype=float)
            if arr.shape != refs.shape:
                raise DataError(f"{key} must have the shape of the references {refs.shape}, got {arr.shape}")
            rows[key] = arr
        return [self.run(row, **{k: v[i] for k, v in rows.items()}) for i, row in enumerate(refs)]
