"""The reproduction's settings, the paper's numbers it is compared with, and its results.

:class:`ReproduceSettings` sizes a run (:data:`FULL`, :data:`QUICK`);
:class:`Reproduction` holds what :func:`~piezotrack.experiments.reproduce.run_reproduction`
measured. Kept apart from the running and the report so that both can
import it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

from piezotrack.analysis.metrics import TrackingErrors
from piezotrack.baselines.open_lstm import OpenLSTM
from piezotrack.baselines.pismc import PIPISMC
from piezotrack.errors import ConfigError
from piezotrack.experiments import feasibility, paper
from piezotrack.experiments.model_cache import CacheEntry
from piezotrack.experiments.plant_scale import StrokeScale
from piezotrack.experiments.reproduce_bandwidth import BandwidthSection
from piezotrack.experiments.seed_stats import SeedTable, learned_seeds
from piezotrack.experiments.stages import SineTest
from piezotrack.learn.closed_lstm import ClosedLSTM
from piezotrack.learn.feature_evaluation import ModellingComparison
from piezotrack.learn.features import FeatureSpec
from piezotrack.trajectory import Trajectory
from piezotrack.twin import PlantConfig

OMEGAS: tuple[float, ...] = paper.SINE_OMEGAS_RAD_S

#: Table 3's methods, best first as in the paper.
METHODS_TABLE3: tuple[str, ...] = paper.TABLE3_METHODS

#: The paper's full Table 3: (emax µm, erms µm, eaver %) by w (rad/s) and method.
PAPER_TABLE3: Mapping[float, Mapping[str, tuple[float, float, float]]] = paper.TABLE3

#: The paper's Table 4 (emax µm, erms µm, eaver %); its ILC is the RBF-ILC of Eq. 21.
PAPER_TABLE4: Mapping[str, tuple[float, float, float]] = paper.TABLE4

#: The test names of the per-seed figures of Fig. 13 and Table 4 (see :class:`~.seed_stats.SeedTable`).
FIG13_TEST = "Fig. 13 modelling tests"
TABLE4_TEST = "Table 4 NURBS 1"
TABLE4_SECOND = "Table 4 NURBS 2 (not retrained)"

FEATURE_LABELS: Mapping[str, str] = {"pos": "Pos", "pos+vel": "Pos+Vel", "pos+vel+acc": "Pos+Vel+Acc"}


# --------------------------------------------------------------------------- settings


@dataclasses.dataclass(frozen=True)
class TrainingSize:
    """One training data set and its training: ``count`` recordings of ``duration_s`` s, ``epochs``."""

    count: int
    duration_s: float
    epochs: int


@dataclasses.dataclass(frozen=True)
class ReproduceSettings:
    """Sizes and seeds of a reproduction.

    Parameters
    ----------
    seed : int
        Every seed of the run is derived from it (see :meth:`seeds`).
    closed : TrainingSize
        Closed-loop excitation and training of the Closed-LSTM of Tables 3 and 4.
    open_loop : TrainingSize
        Open-loop excitation and training of the Open-LSTM.
    comparison : TrainingSize
        Closed-loop excitation and training of the Table 2 and Fig. 13 models
        (all five on the same recordings and for the same epochs).
    velocity_um_s : float
        Fastest closed-loop excitation speed (99th percentile of |v|), µm/s.
    open_slew_V_s : float
        Fastest open-loop excitation slew rate (99th percentile), V/s.
    hidden : int
        Width of the LSTM and GRU layers (the paper: 64).
    features : FeatureSpec
        Window and model rate of every network (its feature set is varied for Table 2).
    seq_len : int
        Training chunk length, model steps.
    modelling_tests : int
        Fresh random NURBS test recordings of Table 2 and Fig. 13.
    periods : int
        Periods of each sine of Table 3 (the first skipped).
    ilc_trials, rbf_trials : int
        Trials of the standard ILC and of the RBF-ILC on the Table 4 trajectory.
    nurbs_duration_s, nurbs_velocity_um_s : float
        Length and speed (99th percentile of |v|) of the random NURBS desired
        trajectories of Table 4.
    repeats, repeat_duration_s : int, float
        The repeatability check (Fig. 10).
    pismc_cycles : int
        Cycles of PI-PISMC's open-loop identification drive.
    threads : int or None
        Torch threads for training (None: the library default, 1).
    variant : str
        Its name in the report ("full", "quick", ...).
    quick : bool
        The report says it is the quick variant.
    n_seeds : int
        The learned methods are trained from ``seed, seed + 1, ..., seed + n_seeds - 1``
        (each its own training seed and the data seed of its recordings); the
        deterministic baselines run once (see :meth:`learned_seeds`).
    bandwidth : bool
        Run the section beyond the paper, tracking against frequency
        (:mod:`.reproduce_bandwidth`; its fast Closed-LSTM sized by ``closed``);
        False skips it (``--no-bandwidth``) and the report says so.
    """

    seed: int = 0
    closed: TrainingSize = TrainingSize(48, 4.0, 60)
    open_loop: TrainingSize = TrainingSize(32, 4.0, 30)
    comparison: TrainingSize = TrainingSize(24, 3.0, 20)
    velocity_um_s: float = 1600.0
    open_slew_V_s: float = 4000.0
    hidden: int = 64
    features: FeatureSpec = FeatureSpec()
    seq_len: int = 200
    modelling_tests: int = 4
    periods: int = 4
    ilc_trials: int = 5
    rbf_trials: int = 5
    nurbs_duration_s: float = 2.0
    nurbs_velocity_um_s: float = 600.0
    repeats: int = 20
    repeat_duration_s: float = 2.0
    pismc_cycles: int = 6
    threads: int | None = None
    variant: str = "full"
    quick: bool = False
    n_seeds: int = 1
    bandwidth: bool = True

    def validate(self) -> ReproduceSettings:
        for name in ("closed", "open_loop", "comparison"):
            size = getattr(self, name)
            if size.count < 2 or size.duration_s <= 0 or size.epochs < 1:
                raise ConfigError(f"{name}: needs count >= 2, duration_s > 0 and epochs >= 1, got {size}")
        for name in ("modelling_tests", "ilc_trials", "rbf_trials", "periods"):
            if int(getattr(self, name)) < 1:
                raise ConfigError(f"{name} must be >= 1, got {getattr(self, name)!r}")
        if self.periods < 2:
            raise ConfigError(f"periods must be >= 2 (the first is skipped), got {self.periods}")
        if int(self.seed) != self.seed or self.seed < 0:
            raise ConfigError(f"seed must be a whole number >= 0, got {self.seed!r}")
        self.features.validate()
        self.learned_seeds()
        return self

    def learned_seeds(self) -> tuple[int, ...]:
        """The seeds the learned methods are trained from: ``seed .. seed + n_seeds - 1``."""
        return learned_seeds(self.seed, self.n_seeds)

    def seeds(self) -> dict[str, int]:
        """Every seed of the run, derived from ``seed``."""
        s = int(self.seed)
        return {
            "feasibility": s,
            "closed-loop excitation and its twin noise": s,
            "training (weights, shuffling, dropout)": s,
            "modelling test references": s + 1000,
            "open-loop excitation and its twin noise": s + 500,
            "PI-PISMC identification and PISMC twin": s + 3,
            "tracking tests' twin noise": s + 1,
            "Table 4 NURBS desired trajectory": s + 2000,
            "second NURBS desired trajectory": s + 2001,
        }


#: The full reproduction (at most an hour on a 2-core CPU).
FULL = ReproduceSettings()

#: The quick variant (at most ten minutes on a 2-core CPU): smaller data, fewer epochs.
QUICK = ReproduceSettings(
    closed=TrainingSize(20, 3.0, 15),
    open_loop=TrainingSize(12, 3.0, 12),
    comparison=TrainingSize(8, 2.0, 8),
    modelling_tests=2,
    variant="quick",
    quick=True,
)


# --------------------------------------------------------------------------- results


@dataclasses.dataclass(frozen=True, eq=False)
class IlcTest:
    """Table 4: the methods on one random NURBS desired trajectory.

    Attributes
    ----------
    desired : Trajectory
    runs : dict of str to Trajectory
        The evaluated run of each method (for an ILC: its last trial's
        reference, replayed).
    errors : dict of str to TrackingErrors
        Measured output, after ``skip_s`` and before the tail.
    trials : dict of str to int
        Runs of the plant on this trajectory each method needed.
    history : dict of str to ndarray
        Erms (µm, whole trajectory) per trial of each ILC.
    second_name : str
    second_errors : dict of str to TrackingErrors
        On a second NURBS trajectory: Closed-LSTM without retraining, PID.
    ilc_refusal : str
        What an ILC fitted on the first trajectory says when asked to track the second.
    """

    desired: Trajectory
    runs: dict[str, Trajectory]
    errors: dict[str, TrackingErrors]
    trials: dict[str, int]
    history: dict[str, np.ndarray]
    skip_s: float
    second_name: str
    second_errors: dict[str, TrackingErrors]
    ilc_refusal: str


@dataclasses.dataclass(frozen=True, eq=False)
class Reproduction:
    """Everything :func:`run_reproduction` measured.

    The learned models and the runs in ``sines``, ``ilc``, ``table2`` and
    ``fig13`` are those of the first seed; ``spread`` holds the learned
    methods' figures for every seed (Table 3's Open-LSTM and Closed-LSTM,
    Table 4's Closed-LSTM, Fig. 13's networks); ``scale`` how the tests were
    mapped to the plant's stroke; ``bandwidth`` the section beyond the paper
    (tracking against frequency), or why it was skipped.
    """

    settings: ReproduceSettings
    plant_config: PlantConfig
    feasibility: feasibility.FeasibilityResult
    table2: ModellingComparison
    fig13: ModellingComparison
    closed: ClosedLSTM
    open_lstm: OpenLSTM
    pismc: PIPISMC
    sines: dict[float, SineTest]
    ilc: IlcTest
    cache: list[CacheEntry]
    timings_s: dict[str, float]
    notes: list[str]
    started: str
    machine: dict[str, Any]
    spread: SeedTable
    scale: StrokeScale
    bandwidth: BandwidthSection = BandwidthSection({}, skipped="not run")
