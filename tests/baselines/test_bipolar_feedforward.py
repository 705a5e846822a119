"""A bipolar (±150 V) actuator: the feed-forward clamps default to the trained voltage range, not -20..150 V."""

from __future__ import annotations

import numpy as np
import pytest

from piezotrack.baselines.identify import identify, load_feedforward, save_feedforward
from piezotrack.baselines.prandtl_ishlinskii import play
from piezotrack.learn.features import FeatureSpec
from piezotrack.learn.training import TrainConfig
from piezotrack.trajectory import Trajectory

DT = 1e-4
THRESHOLDS = [0.0, 30.0, 60.0, 90.0]
WEIGHTS = [0.15, 0.05, 0.03, 0.02]  # um/V


def actuator(u: np.ndarray) -> np.ndarray:
    """A synthetic bipolar piezo: a PI hysteresis loop, ±150 V -> about ±35 um."""
    return play(u, THRESHOLDS) @ WEIGHTS


def voltage(seed: int, n: int = 15000) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.arange(n) * DT
    f = rng.uniform(0.5, 3.0, 3)
    phases = rng.uniform(0, 2 * np.pi, 3)
    u = sum(np.sin(2 * np.pi * fi * t + p) for fi, p in zip(f, phases, strict=True))
    u = 148.0 * u / np.max(np.abs(u))
    return u * np.minimum(1.0, t / 0.05)  # from rest


@pytest.fixture(scope="module")
def recordings():
    return [
        Trajectory(DT, {"voltage": u, "actual": actuator(u)}, name=f"r{i}")
        for i, u in enumerate(voltage(s) for s in range(6))
    ]


@pytest.fixture(scope="module")
def held_out():
    u = voltage(99, 10000)
    return u, actuator(u)


def clipped_error(u: np.ndarray) -> float:
    """The rms voltage error the old default clamp (-20..150 V) alone would cause."""
    return float(np.sqrt(np.mean((np.clip(u, -20.0, 150.0) - u) ** 2)))


def test_pi_feedforward_keeps_the_bipolar_range(recordings, held_out, tmp_path):
    u, y = held_out
    pi = identify(recordings, "pi", operators=10)
    save_feedforward(tmp_path / "pi.ptk", pi)
    model = load_feedforward(tmp_path / "pi.ptk")
    lo, hi = model.voltage_range_V
    assert lo < -140.0 and hi > 140.0
    v = model.feedforward(y)
    assert v.min() < -100.0
    rms = float(np.sqrt(np.mean((v - u) ** 2)))
    assert rms < 0.1 * clipped_error(u), (rms, clipped_error(u))


def test_open_lstm_default_clamp_is_the_trained_range(recordings, held_out, tmp_path):
    u, y = held_out
    settings = dict(
        hidden=12,
        features=FeatureSpec("pos+vel", 4, 4, 10),
        train=TrainConfig(epochs=4, seq_len=100, burn_in=10, batch_size=16, seed=0, threads=1),
    )
    lstm = identify(recordings, "open-lstm", open_lstm=settings)
    lo, hi = lstm.model_.meta["voltage_V"]
    trained = np.concatenate([r["voltage"] for r in recordings])
    assert (lo, hi) == (trained.min(), trained.max())
    save_feedforward(tmp_path / "lstm.ptk", lstm)
    model = load_feedforward(tmp_path / "lstm.ptk")
    assert model.kind == "open_lstm" and model.voltage_range_V == (lo, hi)
    v = model.feedforward(y, allow_extrapolation=True)
    assert v.min() < -60.0  # the old default would have clipped every sample at -20 V
    rms = float(np.sqrt(np.mean((v - u) ** 2)))
    assert rms < clipped_error(u), (rms, clipped_error(u))
