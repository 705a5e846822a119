import numpy as np
import pytest

from piezotrack.learn.closed_lstm import ClosedLSTM
from piezotrack.learn.features import FeatureSpec
from piezotrack.learn.training import TrainConfig
from piezotrack.trajectories.excitation import excitation_references, record
from piezotrack.twin import TwinPlant


@pytest.fixture(scope="session")
def twin_recordings():
    """Eight short closed-loop recordings of random NURBS references on the twin."""
    plant = TwinPlant()
    plant.reset(seed=11)
    refs = excitation_references(8, 1.5, 1e4, seed=5, velocity_um_s=600.0)
    return record(plant, refs)


@pytest.fixture(scope="session")
def tiny_model(twin_recordings):
    """A small LSTM trained for a few epochs (seconds on a CPU)."""
    est = ClosedLSTM(
        network="lstm",
        hidden=16,
        features=FeatureSpec("pos+vel", 4, 4, 10),
        train=TrainConfig(epochs=6, seq_len=100, burn_in=10, batch_size=16, seed=0, threads=1),
        stroke_um=(-5.0, 65.0),
    )
    return est.fit(twin_recordings, progress=False)


@pytest.fixture
def slow_sine():
    t = np.arange(12000) * 1e-4
    return 30 + 15 * np.sin(2 * np.pi * 1.0 * t)
