"""Identify an open-loop feed-forward model from voltage/position recordings, save and load it.

Open-loop recordings (``voltage`` in V and the measured ``actual`` in µm,
uniformly sampled) are the most common piezo data set. Two models map a
desired position trajectory to the amplifier voltage that produces it:

* ``"pi"`` — a Prandtl-Ishlinskii model (:class:`PrandtlIshlinskii`) fitted
  on all recordings at once, used through its analytic inverse;
* ``"open-lstm"`` — an :class:`~piezotrack.baselines.open_lstm.OpenLSTM`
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

from piezotrack.baselines.open_lstm import OpenLSTM
from piezotrack.baselines.pi_model_file import KIND as PI_KIND
from piezotrack.baselines.pi_model_file import load_pi_model, save_pi_model
from piezotrack.baselines.prandtl_ishlinskii import PrandtlIshlinskii
from piezotrack.errors import ConfigError, DataError
from piezotrack.learn.model_file import MAPS_VOLTAGE, check_maps, load_model, read_description, save_model
from piezotrack.names import IDENTIFY_METHODS
from piezotrack.trajectory import Trajectory

__all__ = ["METHODS", "FeedForwardModel", "identify", "load_feedforward", "pi_thresholds", "save_feedforward"]

log = logging.getLogger(__name__)

#: The identification methods (named in :mod:`piezotrack.names`, which ``--help`` reads without this module).
METHODS = IDENTIFY_METHODS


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


def identify(
    recordings: Sequence[Trajectory],
    method: str,
    *,
    operators: int = 10,
    skip_s: float = 0.0,
    open_lstm: dict[str, Any] | None = None,
    progress: bool = False,
) -> PrandtlIshlinskii | OpenLSTM:
    """Fit a feed-forward model on open-loop recordings.

    Parameters
    ----------
    recordings : sequence of Trajectory
        With ``voltage`` (V) and ``actual`` (µm), all at one rate.
    method : {"pi", "open-lstm"}
    operators : int
        PI: number of play operators (thresholds from :func:`pi_thresholds`).
    skip_s : float
        PI: leading seconds of each recording left out of the least squares.
    open_lstm : dict, optional
        Open-LSTM: keyword arguments of :class:`OpenLSTM` (network size, features, train, ...).
    progress : bool
        Open-LSTM: show the training progress bar.
    """
    _check_recordings(recordings)
    if method == "pi":
        if not (np.isfinite(skip_s) and skip_s >= 0):
            raise ConfigError(f"skip_s must be a number of seconds >= 0, got {skip_s!r}")
        volts = [r["voltage"] for r in recordings]
        model = PrandtlIshlinskii(pi_thresholds(volts, operators))
        model.fit_many(volts, [r["actual"] for r in recordings], skip=int(round(skip_s / recordings[0].dt)))
        model.loop_dt_ = recordings[0].dt
        log.info("PI model: weights %s um/V, residual %.3f um rms", np.round(model.weights_, 4), model.rms_residual_)
        return model
    if method == "open-lstm":
        return OpenLSTM(**(open_lstm or {})).fit(list(recordings), progress=progress)
    raise ConfigError(f"unknown identification method {method!r}; choose one of {', '.join(METHODS)}")


def save_feedforward(
    path: str | os.PathLike, fitted: PrandtlIshlinskii | OpenLSTM, *, meta: dict | None = None
) -> None:
    """Write an identified PI model or a fitted Open-LSTM as a model file (atomically)."""
    if isinstance(fitted, PrandtlIshlinskii):
        save_pi_model(path, fitted, loop_dt=getattr(fitted, "loop_dt_", None), meta=meta)
    elif isinstance(fitted, OpenLSTM):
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
    kind : {"pi", "open-lstm"}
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

    def feedforward(self, desired_um: np.ndarray, *, allow_extrapolation: bool = False) -> np.ndarray:
        """Voltage (V, shape (n,)) for desired positions (µm, shape (n,))."""
        return self.method.feedforward(desired_um, allow_extrapolation=allow_extrapolation)


def load_feedforward(path: str | os.PathLike) -> FeedForwardModel:
    """Read a feed-forward model file (PI or Open-LSTM); a closed-loop inverse is refused."""
    desc = read_description(path)
    check_maps(desc, MAPS_VOLTAGE, f"model file {os.fspath(path)}")
    if desc.get("kind") == PI_KIND:
        pi = load_pi_model(path)
        return FeedForwardModel("pi", pi, pi.loop_dt_, tuple(pi.voltage_range_))
    method = OpenLSTM.from_model(load_model(path, expect=MAPS_VOLTAGE))
    lo, hi = method.model_.meta["voltage_V"]
    return FeedForwardModel("open-lstm", method, method.model_.loop_dt, (float(lo), float(hi)))
