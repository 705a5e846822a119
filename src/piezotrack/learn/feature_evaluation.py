"""How well a fitted inverse model estimates the reference that was played (Table 2, Fig. 13).

A Closed-LSTM model maps the closed loop's measured output back to the
reference that produced it. On closed-loop test recordings (``reference``
played, ``actual`` measured), :func:`estimated_reference` gives the model's
estimate, :func:`modelling_on` its modelling errors (εmax, εrms, εaver;
:func:`piezotrack.analysis.metrics.modelling_errors`) after the first ``skip_s`` of
each test, and :func:`evaluate_modelling` does so for several models on the
same tests, returning one frozen :class:`ModellingComparison`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence

import numpy as np

from piezotrack.analysis.metrics import ModellingErrors, modelling_errors
from piezotrack.errors import DataError
from piezotrack.learn.closed_lstm import ClosedLSTM
from piezotrack.learn.features import decimate
from piezotrack.learn.training import model_rate_input
from piezotrack.trajectory import Trajectory

__all__ = ["ModellingComparison", "estimated_reference", "evaluate_modelling", "modelling_on"]


@dataclasses.dataclass(frozen=True, eq=False)
class ModellingComparison:
    """Modelling errors of several inverse models on the same test recordings.

    Attributes
    ----------
    errors : dict of str to ModellingErrors
        Over all tests (each after its first ``skip_s``), by model name.
    traces : dict of str to ndarray of shape (T,), µm
        Each model's estimated reference of the first test, model rate.
    reference : ndarray of shape (T,), µm
        The reference played in the first test, model rate.
    actual : ndarray of shape (T,), µm
        The measured output of the first test, model rate.
    dt : float
        Model sample time, s.
    skip_s : float
        Start of each test left out, s.
    settings : dict
        Sizes and seeds.
    train_s : dict of str to float
        Training time per model, s (0 for one loaded from a cache).
    """

    errors: dict[str, ModellingErrors]
    traces: dict[str, np.ndarray]
    reference: np.ndarray
    actual: np.ndarray
    dt: float
    skip_s: float
    settings: dict
    train_s: dict[str, float]


def estimated_reference(estimator: ClosedLSTM, actual: np.ndarray) -> np.ndarray:
    """The model's estimate (model rate) of the reference that produced a measured trajectory."""
    model = estimator.model_
    y_m = model_rate_input(actual, model.loop_dt, model.spec, model.meta.get("input_filter_hz"))
    return y_m + model.correction_at_model_rate(y_m)


def modelling_on(
    estimator: ClosedLSTM, tests: Sequence[Trajectory], *, skip_s: float = 0.1
) -> tuple[ModellingErrors, np.ndarray]:
    """Modelling errors of a fitted estimator on closed-loop test recordings.

    The start of each test (``skip_s``, the state warming up) is left out.
    Returns the errors over all tests and the first test's estimated
    reference (model rate, µm).
    """
    d = estimator.model_.spec.decimation
    skip = int(round(skip_s / (tests[0].dt * d)))
    hats = [estimated_reference(estimator, rec["actual"]) for rec in tests]
    refs = [decimate(rec["reference"], d) for rec in tests]
    errors = modelling_errors(np.concatenate([h[skip:] for h in hats]), np.concatenate([r[skip:] for r in refs]))
    return errors, hats[0]


def evaluate_modelling(
    estimators: Mapping[str, ClosedLSTM],
    tests: Sequence[Trajectory],
    *,
    skip_s: float = 0.1,
    settings: dict | None = None,
    train_s: Mapping[str, float] | None = None,
) -> ModellingComparison:
    """Modelling errors of fitted estimators on closed-loop test recordings.

    Parameters
    ----------
    estimators : mapping of str to fitted ClosedLSTM
    tests : sequence of Trajectory
        Closed-loop recordings with ``reference`` and measured ``actual``.
    skip_s : float
        Start of each test left out (the model's state warms up), s.
    settings, train_s
        Stored in the result as they are.
    """
    if not tests:
        raise DataError("evaluate_modelling: no test recordings; give at least one closed-loop recording")
    if not estimators:
        raise DataError("evaluate_modelling: no estimators; give at least one fitted model by name")
    errors, traces = {}, {}
    for name, est in estimators.items():
        errors[name], traces[name] = modelling_on(est, tests, skip_s=skip_s)
    first = next(iter(estimators.values()))
    d = first.model_.spec.decimation
    return ModellingComparison(
        errors=errors,
        traces=traces,
        reference=decimate(tests[0]["reference"], d),
        actual=decimate(tests[0]["actual"], d),
        dt=tests[0].dt * d,
        skip_s=float(skip_s),
        settings=dict(settings or {}),
        train_s=dict(train_s or {}),
    )
