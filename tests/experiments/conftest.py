"""Shared settings of the experiment tests: the tiny reproduction."""

from __future__ import annotations

import pytest

from piezotrack.experiments.reproduce import ReproduceSettings, TrainingSize
from piezotrack.learn.features import FeatureSpec


@pytest.fixture(scope="session")
def tiny_reproduce() -> ReproduceSettings:
    """The smallest reproduction the tests run (seconds per model)."""
    return ReproduceSettings(
        closed=TrainingSize(3, 0.6, 1),
        open_loop=TrainingSize(3, 0.6, 1),
        comparison=TrainingSize(3, 0.5, 1),
        hidden=4,
        features=FeatureSpec("pos+vel", 2, 2, 10),
        seq_len=40,
        modelling_tests=1,
        periods=2,
        ilc_trials=2,
        rbf_trials=2,
        nurbs_duration_s=0.4,
        repeats=2,
        repeat_duration_s=0.4,
        pismc_cycles=2,
        threads=1,
        variant="tiny",
    )
