"""Baseline tracking methods, all with the estimator manners of :mod:`piezotrack.methods`.

Reference methods (rewrite the loop's reference):

* :class:`PID` — the identity: the desired trajectory as the reference;
* :class:`ILC` — a standard ILC on the reference (the strong reference);
* :class:`RBFILC` — the seed paper's RBF-network ILC (its Eq. 21).

Feed-forward methods (add a voltage beside the loop):

* :class:`PIPISMC` — inverse Prandtl-Ishlinskii feed-forward plus PI
  sliding-mode feedback (the seed paper's PI-PISMC);
* :class:`OpenLSTM` — an LSTM inverse of the open-loop plant (imported on
  first use: it needs torch).

:class:`PrandtlIshlinskii` is the hysteresis model PI-PISMC inverts.

>>> sorted(name for name in METHODS if name in {"ilc", "pi_pismc", "rbf_ilc", "pid"})
['ilc', 'pi_pismc', 'pid', 'rbf_ilc']
"""

from typing import Any

from piezotrack.baselines.ilc import ILC, RBFILC
from piezotrack.baselines.pid import PID
from piezotrack.baselines.pismc import PIPISMC, identification_voltage, pismc_config
from piezotrack.baselines.prandtl_ishlinskii import PrandtlIshlinskii, inverse_parameters, play
from piezotrack.methods.contract import METHODS, NotFittedError, TrackingMethod, UnsupportedPlantError, register

__all__ = [
    "ILC",
    "METHODS",
    "PID",
    "PIPISMC",
    "RBFILC",
    "NotFittedError",
    "OpenLSTM",
    "PrandtlIshlinskii",
    "TrackingMethod",
    "UnsupportedPlantError",
    "identification_voltage",
    "inverse_parameters",
    "pismc_config",
    "play",
    "register",
]


def __getattr__(name: str) -> Any:
    if name == "OpenLSTM":  # torch is imported only by who uses it
        from piezotrack.baselines.open_lstm import OpenLSTM

        return OpenLSTM
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
