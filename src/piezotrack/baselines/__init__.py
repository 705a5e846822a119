"""Baseline tracking methods, all with the estimator manners of :mod:`.base`.

* :class:`PIPISMC` — inverse Prandtl-Ishlinskii feed-forward plus PI
  sliding-mode feedback (the seed paper's PI-PISMC);
* :class:`ILC` — a standard ILC on the reference (the strong reference);
* :class:`RBFILC` — the seed paper's RBF-network ILC (its Eq. 21);
* :class:`PrandtlIshlinskii` — the hysteresis model PI-PISMC inverts.

>>> sorted(name for name in METHODS if name in {"ilc", "pi_pismc", "rbf_ilc"})
['ilc', 'pi_pismc', 'rbf_ilc']
"""

from piezotrack.baselines.ilc import ILC, RBFILC
from piezotrack.baselines.open_lstm import OpenLSTM  # noqa: F401  (registers "open_lstm")
from piezotrack.baselines.pismc import PIPISMC, identification_voltage, pismc_config
from piezotrack.baselines.prandtl_ishlinskii import PrandtlIshlinskii, inverse_parameters, play
from piezotrack.methods import (
    METHODS,
    NotFittedError,
    TrackingMethod,
    UnsupportedPlantError,
    register,
)

__all__ = [
    "ILC",
    "METHODS",
    "PIPISMC",
    "RBFILC",
    "NotFittedError",
    "PrandtlIshlinskii",
    "TrackingMethod",
    "UnsupportedPlantError",
    "identification_voltage",
    "inverse_parameters",
    "pismc_config",
    "play",
    "register",
]
