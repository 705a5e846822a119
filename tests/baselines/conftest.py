"""Shared fixtures of the baseline tests: a seeded twin and short trajectories."""

from __future__ import annotations

import numpy as np
import pytest

from piezotrack.trajectory import Trajectory
from piezotrack.twin import TwinPlant

DT = 1e-4


@pytest.fixture
def twin() -> TwinPlant:
    plant = TwinPlant()
    plant.reset(seed=7)
    return plant


@pytest.fixture
def short_desired() -> Trajectory:
    """0.5 s of a smooth two-tone trajectory that starts and ends at rest-like speed."""
    t = np.arange(5000) * DT
    yd = 30 + 8 * np.sin(2 * np.pi * 4 * t - np.pi / 2) + 4 * np.sin(2 * np.pi * 10 * t)
    return Trajectory(DT, {"desired": yd}, name="two-tone")


@pytest.fixture
def other_desired(short_desired: Trajectory) -> Trajectory:
    return short_desired.with_signals(desired=short_desired["desired"] + 1.0)
