"""Shared fixtures of the baseline tests: a seeded twin and short trajectories."""

from __future__ import annotations

import numpy as np
import pytest

from piezotrack.deploy.rig import RigPlant
from piezotrack.plant import PlantLimits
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


class OpenRig(RigPlant):
    """A rig in open loop driven by voltage alone: a linear 0.4 µm/V actuator."""

    accepts_feedforward = True

    def __init__(self, feedback: str = "open") -> None:
        limits = PlantLimits(stroke_um=(0.0, 60.0), velocity_um_s=1e5, acceleration_um_s2=1e9, voltage_V=(0.0, 150.0))
        super().__init__(1e-4, limits, feedback=feedback)

    def play(self, reference, feedforward_V=None):
        return 0.4 * np.asarray(feedforward_V)


@pytest.fixture
def open_rig() -> type[OpenRig]:
    """The class of a rig in open loop (called with ``feedback="pi"`` for one that cannot open)."""
    return OpenRig
