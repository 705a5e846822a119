"""Saving and loading an identified Prandtl-Ishlinskii model in the model-file format.

The same versioned, pickle-free, digest-checked ``.ptk`` container as the
learned inverses (:mod:`piezotrack.learn.model_file`), with ``kind``
``"prandtl-ishlinskii"`` and ``maps`` ``"position->voltage"`` (its analytic
inverse is a feed-forward model, used by ``piezotrack feedforward``). The
description holds the offset, the fitted voltage and position ranges (the
feed-forward's clamp and envelope), the recordings' loop rate and metadata;
the arrays are ``w/thresholds_V`` and ``w/weights_um_per_V`` (float64, so a
loaded model predicts and inverts bit-identically). The inverse parameters
are recomputed on loading.
"""

from __future__ import annotations

import os

import numpy as np

from piezotrack import __version__
from piezotrack.baselines.prandtl_ishlinskii import PrandtlIshlinskii, inverse_parameters
from piezotrack.errors import ModelFileError
from piezotrack.learn.model_file import (
    MAPS_VOLTAGE,
    check_maps,
    field_float,
    field_int,
    field_pair,
    field_rate,
    read_model_file,
    write_model_file,
)
from piezotrack.methods.contract import check_fitted

__all__ = ["KIND", "MAX_OPERATORS", "load_pi_model", "save_pi_model"]

KIND = "prandtl-ishlinskii"
MAX_OPERATORS = 1000


def save_pi_model(
    path: str | os.PathLike, model: PrandtlIshlinskii, *, loop_dt: float | None = None, meta: dict | None = None
) -> None:
    """Write a fitted PI model to ``path`` atomically.

    Parameters
    ----------
    path : path-like
    model : PrandtlIshlinskii
        Fitted (``weights_`` set) with an inverse (``weights_[0] > 0``).
    loop_dt : float, optional
        Sample time of the recordings it was fitted on, s (recorded for reference;
        the PI model itself is rate-independent).
    meta : dict, optional
        Anything JSON-serialisable (data description, fitting settings).
    """
    check_fitted(model, "weights_")
    inverse_parameters(model.weights_, model.thresholds_)  # refuses a model without an inverse
    desc = {
        "kind": KIND,
        "maps": MAPS_VOLTAGE,
        "package_version": __version__,
        "operators": int(model.thresholds_.size),
        "offset_um": float(model.offset_),
        "fit_offset": bool(model.fit_offset),
        "rms_residual_um": float(model.rms_residual_),
        "voltage_V": [float(v) for v in model.voltage_range_],
        "position_um": [float(v) for v in model.position_range_],
        "loop_rate_hz": None if loop_dt is None else 1.0 / float(loop_dt),
        "meta": dict(meta or {}),
    }
    arrays = {
        "thresholds_V": np.asarray(model.thresholds_, dtype=np.float64),
        "weights_um_per_V": np.asarray(model.weights_, dtype=np.float64),
    }
    write_model_file(path, desc, arrays)


def _validate(desc: dict, where: str, expect: str | None):
    if desc.get("kind") != KIND:
        check_maps(desc, expect, where)
        raise ModelFileError(
            f"{where}: model.json field kind is {desc.get('kind')!r}, not {KIND!r}; load a network "
            "model with piezotrack.learn.model_file.load_model"
        )
    check_maps(desc, expect, where)
    m = field_int(desc, "operators", where, 1, MAX_OPERATORS)
    field_float(desc, "offset_um", where)
    field_float(desc, "rms_residual_um", where, 0.0)
    if not isinstance(desc.get("fit_offset"), bool):
        raise ModelFileError(f"{where}: model.json field fit_offset is {desc.get('fit_offset')!r}; true or false")
    field_pair(desc, "voltage_V", where)
    field_pair(desc, "position_um", where, strict=False)
    if desc.get("loop_rate_hz", None) is not None:
        field_rate(desc, "loop_rate_hz", where)
    if not isinstance(desc.get("meta", {}), dict):
        raise ModelFileError(f"{where}: model.json field meta must be an object")
    return {"thresholds_V": ((m,), np.float64), "weights_um_per_V": ((m,), np.float64)}


def load_pi_model(path: str | os.PathLike, *, expect: str | None = MAPS_VOLTAGE) -> PrandtlIshlinskii:
    """Read and check a PI model file; returns a fitted :class:`PrandtlIshlinskii`.

    Besides the container checks (see :mod:`piezotrack.learn.model_file`):
    thresholds strictly increasing from 0 V, weights >= 0 with the first > 0
    (so the inverse exists). The returned model has ``loop_dt_`` (s or None)
    and ``meta_`` too.
    """
    where = f"model file {os.fspath(path)}"
    desc, arrays = read_model_file(path, lambda d, w: _validate(d, w, expect))
    r, w = arrays["thresholds_V"], arrays["weights_um_per_V"]
    if r[0] != 0 or (np.diff(r) <= 0).any():
        raise ModelFileError(f"{where}: weight thresholds_V must increase strictly from 0 V, got {r}")
    if (w < 0).any() or not w[0] > 0:
        raise ModelFileError(
            f"{where}: weight weights_um_per_V must be >= 0 with the first > 0 (an invertible PI model), got {w}"
        )
    model = PrandtlIshlinskii(thresholds=tuple(float(v) for v in r), fit_offset=desc["fit_offset"])
    model.thresholds_ = r
    model.weights_ = w
    model.offset_ = float(desc["offset_um"])
    model.rms_residual_ = float(desc["rms_residual_um"])
    model.voltage_range_ = tuple(float(v) for v in desc["voltage_V"])
    model.position_range_ = tuple(float(v) for v in desc["position_um"])
    model.inverse_weights_, model.inverse_thresholds_ = inverse_parameters(w, r)
    rate = desc.get("loop_rate_hz")
    model.loop_dt_ = None if rate is None else 1.0 / float(rate)
    model.meta_ = desc.get("meta", {})
    return model
