"""Tracking, modelling and repeatability figures (the paper's Eqs. 13–20).

* Tracking error ``e = y - yd`` (Eqs. 18–20): :func:`tracking_errors`.
* Modelling error ``eps = yr_hat - yr`` (Eqs. 15–17), the inverse model's
  predicted reference against the one that produced the data:
  :func:`modelling_errors`. Both are the same three figures: the largest
  ``|error|``, its root mean square, and the mean of ``|error| / |truth|`` in
  percent, where the truth is ``yd`` or ``yr`` (and beside it the ratio of means
  ``sum|error| / sum|truth|``, the form of the paper's Table 3).
* Repeatability over repeated runs of one reference (Eqs. 13–14):
  :func:`repeatability`.

Relative error near zero
------------------------
Eqs. 17 and 20 divide by the true position, which the paper's sine tests
(``30 + 30 sin(w t)``) bring to 0 µm. Samples whose ``|truth|`` is at or
below ``zero_floor_um`` are left out of the relative figure (and only of it);
``n_relative`` says how many samples it averages, and if none is left it is
NaN. The default floor, :data:`ZERO_FLOOR_UM` = 0.1 µm, is twice the
displacement sensor's noise (0.05 µm), below which a position is
indistinguishable from zero; it is absolute, not a fraction of the span, so
the figure of a trajectory does not change when it is cut into pieces.
Positions within 0.1 µm of zero still divide by a small number: near the
bottom of the stroke the relative figure is dominated by a few samples, as
it is in the paper's definition.

Which relative figure matches the paper
---------------------------------------
``eaver_percent`` (and ``epsaver_percent``) is Eq. 20 (Eq. 17) read
literally, the mean of the per-sample ratios ``|e| / |yd|``. On the paper's
sines ``30 + 30 sin(w t)`` it is dominated by the samples near 0 µm, and
comes out about three times the paper's Table 3 at the same ``erms``.
The paper's Table 3 matches the **ratio of means** instead,
``sum|e| / sum|yd| * 100`` (``eaver_ratio_of_means_percent``;
``epsaver_ratio_of_means_percent`` for the modelling error): for each of
its 16 rows, a sinusoidal error of the row's ``erms`` gives 0.83–1.0 times
the row's ``eaver`` by the ratio of means and 2.7–3.3 times by the literal
mean (tests/test_metrics.py checks every row). Compare with the paper using
the ratio of means; the literal figure is kept for continuity. The ratio of
means needs no zero floor (it divides by the sum over all kept samples) and
is NaN only when every ``|truth|`` is 0.
"""

from __future__ import annotations

import dataclasses
import math
from typing import ClassVar

import numpy as np

from piezotrack.errors import ConfigError, DataError

__all__ = [
    "ZERO_FLOOR_UM",
    "ModellingErrors",
    "Repeatability",
    "TrackingErrors",
    "modelling_errors",
    "repeatability",
    "AT_LIMIT_WARN_SHARE",
    "share_at_limits",
    "tracking_errors",
]

#: Default floor of the relative error's denominator, µm (see the module notes).
ZERO_FLOOR_UM = 0.1


def _json_ready(fields: dict[str, float | int]) -> dict[str, float | int | None]:
    """Floats as floats, NaN as None (so ``json.dumps(..., allow_nan=False)`` works)."""
    out: dict[str, float | int | None] = {}
    for key, value in fields.items():
        if isinstance(value, float) and math.isnan(value):
            out[key] = None
        else:
            out[key] = value
    return out


@dataclasses.dataclass(frozen=True)
class _ErrorFigures:
    """What the tracking and the modelling error tables share: the sample counts and the JSON form.

    Attributes
    ----------
    n : int
        Samples compared (after the skipped start).
    n_relative : int
        Samples in the relative (percent) figure.
    """

    #: The names of the three figures of a JSON report, then of the ratio-of-means form.
    REPORTED: ClassVar[tuple[str, str, str, str]]

    n: int
    n_relative: int

    def as_dict(self, *, ratio_of_means: bool = False) -> dict[str, float | None]:
        """The three figures of :attr:`REPORTED` for a JSON report (NaN as None).

        With ``ratio_of_means`` also the ratio-of-means form (the fourth).
        """
        names = self.REPORTED if ratio_of_means else self.REPORTED[:3]
        return _json_ready({name: getattr(self, name) for name in names})


@dataclasses.dataclass(frozen=True)
class TrackingErrors(_ErrorFigures):
    """Tracking error figures, Eqs. 18–20 (and the counts ``n``, ``n_relative``).

    Attributes
    ----------
    emax_um : float
        ``max |y - yd|``, µm.
    erms_um : float
        ``sqrt(mean((y - yd)**2))``, µm.
    eaver_percent : float
        ``mean(|y - yd| / |yd|) * 100`` over samples with ``|yd| > zero_floor_um``, %;
        NaN if there are none.
    eaver_ratio_of_means_percent : float
        ``sum|y - yd| / sum|yd| * 100`` over all compared samples, %; the
        figure that matches the paper's Table 3 (see the module notes); NaN
        if every ``yd`` is 0.
    """

    REPORTED = ("emax_um", "erms_um", "eaver_percent", "eaver_ratio_of_means_percent")

    emax_um: float
    erms_um: float
    eaver_percent: float
    eaver_ratio_of_means_percent: float = math.nan


@dataclasses.dataclass(frozen=True)
class ModellingErrors(_ErrorFigures):
    """Modelling error figures, Eqs. 15–17 (and the counts ``n``, ``n_relative``).

    Attributes
    ----------
    epsmax_um : float
        ``max |yr_hat - yr|``, µm.
    epsrms_um : float
        ``sqrt(mean((yr_hat - yr)**2))``, µm.
    epsaver_percent : float
        ``mean(|yr_hat - yr| / |yr|) * 100`` over samples with ``|yr| > zero_floor_um``, %;
        NaN if there are none.
    epsaver_ratio_of_means_percent : float
        ``sum|yr_hat - yr| / sum|yr| * 100`` over all compared samples, %
        (the form that matches the paper's tables, see the module notes); NaN
        if every ``yr`` is 0.
    """

    REPORTED = ("epsmax_um", "epsrms_um", "epsaver_percent", "epsaver_ratio_of_means_percent")

    epsmax_um: float
    epsrms_um: float
    epsaver_percent: float
    epsaver_ratio_of_means_percent: float = math.nan


def _signal(name: str, x: object, ndim: int = 1) -> np.ndarray:
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise DataError(f"{name} must be an array of numbers, got {type(x).__name__}") from None
    if arr.ndim != ndim:
        want = "(n,)" if ndim == 1 else "(n_repeats, n)"
        raise DataError(f"{name} must have shape {want}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = int(np.size(arr) - np.count_nonzero(np.isfinite(arr)))
        raise DataError(f"{name} contains {bad} NaN or infinite value(s); all must be finite")
    return arr


def _start(n: int, dt: float | None, skip_s: float, skip_samples: int) -> int:
    """Index of the first sample kept after skipping a settling interval."""
    if int(skip_samples) != skip_samples or skip_samples < 0:
        raise ConfigError(f"skip_samples must be a non-negative integer, got {skip_samples!r}")
    if not (math.isfinite(skip_s) and skip_s >= 0):
        raise ConfigError(f"skip_s must be a non-negative number of seconds, got {skip_s!r}")
    start = int(skip_samples)
    if skip_s > 0:
        if start:
            raise ConfigError("give skip_s or skip_samples, not both")
        if dt is None or not (math.isfinite(dt) and dt > 0):
            raise ConfigError(f"skip_s needs the sample time dt (s, > 0), got dt={dt!r}")
        start = int(round(skip_s / dt))
    if start >= n:
        raise DataError(f"skipping {start} samples leaves nothing of a signal of {n} samples")
    return start


def _figures(
    truth: object,
    estimate: object,
    names: tuple[str, str],
    dt: float | None,
    skip_s: float,
    skip_samples: int,
    zero_floor_um: float,
) -> tuple[float, float, float, int, int, float]:
    """Max, RMS, mean relative (%) error, sample counts and ratio of means (%) of ``estimate`` against ``truth``."""
    truth_arr, est_arr = _signal(names[0], truth), _signal(names[1], estimate)
    if truth_arr.shape != est_arr.shape:
        raise DataError(
            f"{names[0]} and {names[1]} must have the same length, got {truth_arr.size} and {est_arr.size} samples"
        )
    if not (math.isfinite(zero_floor_um) and zero_floor_um >= 0):
        raise ConfigError(f"zero_floor_um must be a non-negative number, got {zero_floor_um!r}")
    start = _start(truth_arr.size, dt, skip_s, skip_samples)
    truth_arr, est_arr = truth_arr[start:], est_arr[start:]
    err = np.abs(est_arr - truth_arr)
    used = np.abs(truth_arr) > zero_floor_um
    n_rel = int(np.count_nonzero(used))
    aver = float(np.mean(err[used] / np.abs(truth_arr[used])) * 100.0) if n_rel else math.nan
    total = float(np.sum(np.abs(truth_arr)))
    of_means = float(np.sum(err) / total * 100.0) if total > 0 else math.nan
    return float(err.max()), float(np.sqrt(np.mean(err**2))), aver, int(err.size), n_rel, of_means


def tracking_errors(
    desired: np.ndarray,
    actual: np.ndarray,
    *,
    dt: float | None = None,
    skip_s: float = 0.0,
    skip_samples: int = 0,
    zero_floor_um: float = ZERO_FLOOR_UM,
) -> TrackingErrors:
    """Tracking error figures of ``actual`` against ``desired`` (Eqs. 18–20).

    Parameters
    ----------
    desired : ndarray of shape (n,), µm
        The desired trajectory ``yd``.
    actual : ndarray of shape (n,), µm
        The measured position ``y``.
    dt : float, optional
        Sample time, s; needed only with ``skip_s``.
    skip_s : float
        Leave out the first ``skip_s`` seconds (a settling interval).
    skip_samples : int
        Or the first ``skip_samples`` samples (not both).
    zero_floor_um : float
        Samples with ``|yd| <= zero_floor_um`` are left out of ``eaver_percent``
        (see the module notes); 0 leaves out only exact zeros. The ratio of
        means uses every sample.

    Returns
    -------
    TrackingErrors

    Raises
    ------
    DataError
        If the signals are not 1-D, differ in length, hold NaN or infinity,
        or the skip leaves nothing.

    Examples
    --------
    >>> yd = np.array([10.0, 20.0, 40.0, 0.0])
    >>> r = tracking_errors(yd, yd + 0.5)
    >>> r.emax_um, r.erms_um, r.eaver_percent, r.n_relative
    (0.5, 0.5, 2.916666666666667, 3)
    >>> r.eaver_ratio_of_means_percent  # 4 x 0.5 / (10 + 20 + 40 + 0)
    2.857142857142857
    >>> r.as_dict()
    {'emax_um': 0.5, 'erms_um': 0.5, 'eaver_percent': 2.916666666666667}
    """
    emax, erms, eaver, n, n_rel, of_means = _figures(
        desired, actual, ("desired", "actual"), dt, skip_s, skip_samples, zero_floor_um
    )
    return TrackingErrors(n, n_rel, emax, erms, eaver, of_means)  # the counts first (_ErrorFigures)


def modelling_errors(
    reference_hat: np.ndarray,
    reference: np.ndarray,
    *,
    dt: float | None = None,
    skip_s: float = 0.0,
    skip_samples: int = 0,
    zero_floor_um: float = ZERO_FLOOR_UM,
) -> ModellingErrors:
    """Modelling error figures of ``reference_hat`` against ``reference`` (Eqs. 15–17).

    The relative figure divides by the true reference ``yr`` (the second
    argument); otherwise as :func:`tracking_errors`.

    Parameters
    ----------
    reference_hat : ndarray of shape (n,), µm
        The model's estimate ``yr_hat``.
    reference : ndarray of shape (n,), µm
        The reference ``yr`` that produced the data.
    dt, skip_s, skip_samples, zero_floor_um
        As in :func:`tracking_errors`.

    Returns
    -------
    ModellingErrors

    Examples
    --------
    >>> r = modelling_errors(np.array([11.0, 19.0]), np.array([10.0, 20.0]))
    >>> r.epsmax_um, r.epsrms_um, round(r.epsaver_percent, 9)
    (1.0, 1.0, 7.5)
    """
    emax, erms, eaver, n, n_rel, of_means = _figures(
        reference, reference_hat, ("reference", "reference_hat"), dt, skip_s, skip_samples, zero_floor_um
    )
    return ModellingErrors(n, n_rel, emax, erms, eaver, of_means)  # the counts first (_ErrorFigures)


@dataclasses.dataclass(frozen=True, eq=False)
class Repeatability:
    """Spread of repeated runs of one reference trajectory (Eqs. 13–14).

    Attributes
    ----------
    repetition_error_um : ndarray of shape (n,), µm
        ``max_i y_i(t) - min_i y_i(t)`` (Eq. 13).
    variance_um2 : ndarray of shape (n,), µm²
        ``mean_i (y_i(t) - mean_i y_i(t))**2`` (Eq. 14, population variance).
    max_repetition_error_um, mean_repetition_error_um : float
        Over time, µm.
    max_variance_um2, mean_variance_um2 : float
        Over time, µm².
    n_repeats : int
        Runs compared.
    n : int
        Samples per run (after the skipped start).
    """

    repetition_error_um: np.ndarray
    variance_um2: np.ndarray
    max_repetition_error_um: float
    mean_repetition_error_um: float
    max_variance_um2: float
    mean_variance_um2: float
    n_repeats: int
    n: int

    def as_dict(self) -> dict[str, float | int]:
        """The summary figures (not the per-sample arrays) for a JSON report."""
        names = (
            "max_repetition_error_um",
            "mean_repetition_error_um",
            "max_variance_um2",
            "mean_variance_um2",
            "n_repeats",
            "n",
        )
        return {name: getattr(self, name) for name in names}


def repeatability(
    runs: np.ndarray, *, dt: float | None = None, skip_s: float = 0.0, skip_samples: int = 0
) -> Repeatability:
    """Repetition error and variance of repeated runs (Eqs. 13–14).

    Parameters
    ----------
    runs : ndarray of shape (n_repeats, n), µm
        The measured positions of ``n_repeats >= 2`` runs of the same reference,
        aligned sample by sample.
    dt, skip_s, skip_samples
        Leave out a settling interval, as in :func:`tracking_errors`.

    Returns
    -------
    Repeatability

    Examples
    --------
    >>> r = repeatability(np.array([[1.0, 2.0, 3.0], [1.0, 2.2, 2.0]]))
    >>> r.repetition_error_um.round(6), r.variance_um2.round(6)
    (array([0. , 0.2, 1. ]), array([0.  , 0.01, 0.25]))
    >>> round(r.max_repetition_error_um, 6), round(r.mean_variance_um2, 6)
    (1.0, 0.086667)
    """
    arr = _signal("runs", runs, ndim=2)
    if arr.shape[0] < 2:
        raise DataError(f"runs must hold at least 2 repeats (rows), got {arr.shape[0]}")
    start = _start(arr.shape[1], dt, skip_s, skip_samples)
    arr = arr[:, start:]
    spread = arr.max(axis=0) - arr.min(axis=0)
    variance = arr.var(axis=0)  # ddof=0: the 1/n of Eq. 14
    spread.setflags(write=False)
    variance.setflags(write=False)
    return Repeatability(
        repetition_error_um=spread,
        variance_um2=variance,
        max_repetition_error_um=float(spread.max()),
        mean_repetition_error_um=float(spread.mean()),
        max_variance_um2=float(variance.max()),
        mean_variance_um2=float(variance.mean()),
        n_repeats=int(arr.shape[0]),
        n=int(arr.shape[1]),
    )


#: A twin run whose commanded voltage sits at a limit for at least this share of its time is warned
#: about (``piezotrack excite`` and ``simulate``) or noted (``piezotrack reproduce``).
AT_LIMIT_WARN_SHARE = 0.01


def share_at_limits(values: object, low: float, high: float) -> float:
    """The share of samples of ``values`` at or beyond ``low`` or ``high`` (e.g. a voltage at its limits).

    0 for no samples. With :meth:`PlantConfig.voltage_range
    <piezotrack.twin.config.PlantConfig.voltage_range>` it says how long a twin
    run's commanded voltage sat at a limit, where the stage could not follow.

    >>> share_at_limits(np.array([-30.0, 0.0, 75.0, 150.0]), -30.0, 150.0)
    0.5
    """
    v = np.asarray(values, dtype=float)
    return float(np.mean((v <= low + 1e-6) | (v >= high - 1e-6))) if v.size else 0.0
