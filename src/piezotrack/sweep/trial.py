"""One sweep trial, without Ray: record training data, fit a method, score it on each trajectory.

:func:`run_trial` takes a trial's parameters (:attr:`piezotrack.sweep.spec.Trial.params`)
and returns its result as JSON-ready data: one row per trajectory with the
measured and true errors, plain PID's on the same trajectory and the
plant's sensor-noise floor. A trial that raises is returned as
``status = "failed"`` with the error, so one bad grid point never stops a sweep.

The training data follow ``piezotrack excite``: references and sensor noise
from two independent streams spawned from the trial's seed, the references
:func:`~piezotrack.trajectories.excitation.plant_references` makes (speeds up to
``velocity_um_s``); a method with a ``stroke_um`` parameter left unset gets the
plant's declared stroke, as ``piezotrack train --plant`` gives it.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
import traceback
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

__all__ = ["COLUMNS", "failed_result", "run_trial", "run_trials"]

log = logging.getLogger(__name__)

#: The columns of a result row, in the order of the results table.
COLUMNS: tuple[str, ...] = (
    "key",
    "status",
    "plant",
    "seed",
    "method",
    "label",
    "settings",
    "trajectory",
    "omega_rad_s",
    "erms_um",
    "emax_um",
    "eaver_percent",
    "true_erms_um",
    "true_emax_um",
    "true_eaver_percent",
    "pid_erms_um",
    "pid_true_erms_um",
    "ratio_to_pid",
    "noise_rms_um",
    "erms_over_noise",
    "extrapolated",
    "fit_s",
    "error",
)


def _nan(x: float | None) -> float:
    return float("nan") if x is None else float(x)


def _training_data(plant: Any, excitation: Mapping[str, Any], seed: int) -> list:
    from piezotrack.trajectories.excitation import plant_references, record_batches

    refs_seed, noise_seed = np.random.SeedSequence(seed).spawn(2)
    refs = plant_references(
        int(excitation["count"]),
        float(excitation["duration_s"]),
        1 / plant.dt,
        plant.limits,
        seed=refs_seed,
        velocity_um_s=excitation["velocity_um_s"],
    )
    plant.reset(seed=int(noise_seed.generate_state(1)[0]))
    return record_batches(plant, refs)


def _scenario(entry: Mapping[str, Any], envelope: Any, rate_hz: float) -> Any:
    """A trajectory entry as a :class:`~piezotrack.envelope.Scenario` on this plant's envelope."""
    from piezotrack import trajectories
    from piezotrack.envelope import TAIL_S, Scenario
    from piezotrack.trajectory import Trajectory

    if entry["kind"] == "sine":
        sine = Scenario.paper_sine(envelope, entry["omega_rad_s"], rate_hz=rate_hz, periods=entry["periods"])
        return dataclasses.replace(sine, desired=dataclasses.replace(sine.desired, name=entry["name"]))
    x = trajectories.make(
        entry["family"], duration_s=entry["duration_s"] + TAIL_S, rate_hz=rate_hz, **entry["settings"]
    )
    if entry["scale"]:
        x = envelope.scale_paper(x)
    return Scenario(Trajectory(1 / rate_hz, {"desired": x}, name=entry["name"]), skip_s=entry["skip_s"])


def failed_result(params: Mapping[str, Any], key: str, error: str) -> dict[str, Any]:
    """A trial's result when it raised (or its worker died): one failed row per trajectory."""
    rows = [
        _row(params, key, t["name"], t.get("omega_rad_s"), status="failed", error=error) for t in params["trajectories"]
    ]
    return {"key": key, "status": "failed", "error": error, "params": dict(params), "rows": rows}


def _row(params: Mapping[str, Any], key: str, trajectory: str, omega: float | None, **values: Any) -> dict:
    import json

    row = {c: float("nan") for c in COLUMNS}
    row.update(
        key=key,
        plant=params["plant"],
        seed=params["seed"],
        method=params["method"],
        label=params["label"],
        settings=json.dumps(params["settings"], sort_keys=True),
        trajectory=trajectory,
        omega_rad_s=_nan(omega),
        extrapolated=False,
        error="",
        status="ok",
    )
    row.update(values)
    return row


def run_trial(params: Mapping[str, Any], key: str, *, plant: Any = None) -> dict[str, Any]:
    """Run one trial and return its result (never raises for a trial's own failure).

    Parameters
    ----------
    params : mapping
        A :class:`~piezotrack.sweep.spec.Trial`'s parameters.
    key : str
        Its cache key (carried into every row).
    plant : Plant, optional
        The plant to run on (a rig, say); default: the twin of ``params["plant_config"]``.

    Returns
    -------
    dict
        ``{"key", "status" ("ok" or "failed"), "error", "params", "rows", "fit_s"}``.
    """
    try:
        return _run(params, key, plant)
    except Exception as exc:  # a trial's failure is data: recorded, the sweep goes on
        log.warning(
            "trial %s (%s on %s, seed %s) failed: %s",
            key,
            params.get("label"),
            params.get("plant"),
            params.get("seed"),
            exc,
        )
        error = f"{type(exc).__name__}: {exc}"
        result = failed_result(params, key, error)
        result["traceback"] = traceback.format_exc(limit=8)
        return result


def run_trials(trials: Iterable[Any], plant: Any) -> list[dict[str, Any]]:
    """Every trial (:meth:`~piezotrack.sweep.spec.SweepSpec.trials`) on one ``plant``, in order, without Ray.

    For a plant that cannot travel to Ray workers (a rig behind its driver): the spec's
    ``plants`` entry then only names the rows; methods, seeds and trajectories are the spec's,
    scaled to the plant's declared envelope. Returns the results :func:`run_trial` gives.
    """
    return [run_trial(t.params, t.key, plant=plant) for t in trials]


def _run(params: Mapping[str, Any], key: str, plant: Any = None) -> dict[str, Any]:
    from piezotrack.envelope import Envelope
    from piezotrack.experiments.stages import score
    from piezotrack.methods import RECORDINGS, fit_method, make, tags

    if plant is None:
        from piezotrack.twin import TwinPlant
        from piezotrack.twin.config import from_dict

        plant = TwinPlant(from_dict(params["plant_config"], source=f"plant {params['plant']!r}"))
    envelope = Envelope.from_plant(plant)
    seed = int(params["seed"])
    name = params["method"]
    method_params = dict(params["params"])
    if "train" in _param_names(name) and "train" not in method_params:
        method_params.setdefault("train.seed", seed)
    method = make(name, **method_params)
    declared = tags(method)
    start = time.perf_counter()
    # what it fits on comes first: recordings are made only for a method that learns from them
    recordings = _training_data(plant, params["excitation"], seed) if declared.fits_on[0] == RECORDINGS else None
    if not declared.fits_per_trajectory:
        method = fit_method(method, plant=plant, recordings=recordings)
    fit_s = time.perf_counter() - start
    noise = float(getattr(plant, "noise_rms_um", math.nan))  # a plant may declare its sensor noise
    rows = []
    for j, entry in enumerate(params["trajectories"]):
        scenario = _scenario(entry, envelope, 1 / plant.dt)
        desired, skip = scenario.desired, scenario.skip_s
        test_seed = int(np.random.SeedSequence([seed, 1, j]).generate_state(1)[0])
        plant.reset(seed=test_seed)
        pid = score(None, plant, desired, skip_s=skip)
        fitted = method
        if declared.fits_per_trajectory:
            t0 = time.perf_counter()
            fitted = fit_method(method.clone(), plant=plant, desired=desired)
            fit_s += time.perf_counter() - t0
        plant.reset(seed=test_seed)
        notes: list[str] = []
        s = score(fitted, plant, desired, skip_s=skip, notes=notes)
        true = s.true_errors
        erms = s.errors.erms_um
        rows.append(
            _row(
                params,
                key,
                entry["name"],
                entry.get("omega_rad_s"),
                erms_um=erms,
                emax_um=s.errors.emax_um,
                eaver_percent=s.errors.eaver_ratio_of_means_percent,
                true_erms_um=_nan(true and true.erms_um),
                true_emax_um=_nan(true and true.emax_um),
                true_eaver_percent=_nan(true and true.eaver_ratio_of_means_percent),
                pid_erms_um=pid.errors.erms_um,
                pid_true_erms_um=_nan(pid.true_errors and pid.true_errors.erms_um),
                ratio_to_pid=erms / pid.errors.erms_um if pid.errors.erms_um > 0 else math.nan,
                noise_rms_um=noise,
                erms_over_noise=erms / noise if noise > 0 else math.nan,
                extrapolated=bool(notes),
            )
        )
    for row in rows:
        row["fit_s"] = fit_s
    return {"key": key, "status": "ok", "error": "", "params": dict(params), "rows": rows, "fit_s": fit_s}


def _param_names(name: str) -> list[str]:
    from piezotrack.estimator import param_names
    from piezotrack.methods import load_methods

    return param_names(load_methods()[name])
