"""Open-LSTM's feed-forward at the start and the end of a trajectory that starts and ends moving.

A small Open-LSTM is fitted on an open-loop bipolar twin driven by a 1 Hz sine; the held-out
part's measured displacement (which starts and ends mid-cycle) is fed forward and compared
with the voltage that was applied. The first and last 0.2 s must be as good as those of the network
run over the whole recording (its real past and future): the network's state is first run over
the trajectory's own first cycle and its preview continues the last one. From rest and stopped
dead (the old behaviour) the ends miss by several times more.
"""

from __future__ import annotations

import logging

import numpy as np
import pytest

from piezotrack.baselines.open_lstm import OpenLSTM, continuation, ends_moving, lead_in, own_cycle
from piezotrack.errors import ConfigError
from piezotrack.learn.features import FeatureSpec
from piezotrack.learn.training import TrainConfig, low_pass
from piezotrack.trajectory import Trajectory
from piezotrack.twin import TwinPlant

RATE = 5000.0
TRAIN_S = 4.0
EDGE = 1000  # 0.2 s
SMOOTH_HZ = 20.0


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


@pytest.fixture(scope="module")
def sine_run() -> tuple[np.ndarray, np.ndarray]:
    """Applied voltage (V) and measured displacement (um) of a bipolar open-loop twin, 1 Hz +-150 V, 6 s."""
    config = TwinPlant().config.replace(
        controller={"kind": "open", "u_min": -150.0, "u_max": 150.0},
        amplifier={"v_min": -150.0, "v_max": 150.0},
        sampling={"rate_hz": RATE},
        limits={"stroke_min_um": -80.0, "stroke_max_um": 80.0},
    )
    twin = TwinPlant(config)
    twin.reset(seed=2)
    t = np.arange(int(6 * RATE)) / RATE
    u = 150.0 * np.sin(2 * np.pi * t)
    run = twin.run(np.zeros(t.size), feedforward_V=u)
    return np.asarray(run["voltage"]), np.asarray(run["actual"])


@pytest.fixture(scope="module")
def fitted(sine_run) -> OpenLSTM:
    v, y = sine_run
    k = int(TRAIN_S * RATE)
    rec = Trajectory(1 / RATE, {"voltage": v[:k], "actual": y[:k]}, name="sine")
    method = OpenLSTM(
        hidden=8,
        layers=1,
        dropout=0.0,
        features=FeatureSpec("pos+vel", 4, 4, 10),
        input_filter_hz=125.0,
        train=TrainConfig(epochs=6, seq_len=100, burn_in=10, batch_size=8, seed=0, threads=1),
    )
    return method.fit([rec], progress=False)


@pytest.fixture(scope="module")
def context(fitted, sine_run) -> np.ndarray:
    """The voltage of the network run over the whole recording from rest: its real past and future."""
    _, y = sine_run
    return fitted.voltage_of(low_pass(y, 1 / RATE, SMOOTH_HZ))


def window(sine_run, context, start_s: float, end_s: float):
    v, y = sine_run
    a, b = int(round(start_s * RATE)), int(round(end_s * RATE))
    return v[a:b], y[a:b], context[a:b]


@pytest.fixture(scope="module")
def held_out(sine_run, context):
    """4.05-5.6 s: starts and ends moving, away from the sine's zero crossings and turning points."""
    return window(sine_run, context, 4.05, 5.6)


def parts(error: np.ndarray) -> tuple[float, float, float]:
    """Rms of the first 0.2 s, the middle and the last 0.2 s."""
    return rms(error[:EDGE]), rms(error[EDGE:-EDGE]), rms(error[-EDGE:])


def test_the_ends_are_as_good_as_with_the_real_past_and_future(fitted, held_out):
    applied, measured, in_context = held_out
    first, middle, last = parts(fitted.feedforward(measured, smooth_hz=SMOOTH_HZ) - applied)
    ideal_first, _, ideal_last = parts(in_context - applied)
    # measured (twin seed 2, training seed 0, 6 epochs, 8 units): first 2.08 V rms (2.07 with the real
    # past), middle 2.32, last 1.89 (1.84 with the real future)
    assert first < 1.15 * ideal_first + 0.1 and last < 1.15 * ideal_last + 0.1, (first, last, ideal_first, ideal_last)
    assert first < 2.0 * middle and last < 2.0 * middle, (first, middle, last)
    # from rest and stopped dead (the old behaviour) the ends miss by several times more (6.85, 7.34)
    old_first, old_middle, old_last = parts(
        fitted.feedforward(measured, smooth_hz=SMOOTH_HZ, initial_state="rest", final_state="rest") - applied
    )
    assert old_middle == pytest.approx(middle, rel=1e-6)
    assert old_first > 2.5 * ideal_first and old_last > 2.5 * ideal_last, (old_first, old_last)


def test_each_end_alone(fitted, held_out):
    applied, measured, in_context = held_out
    ideal_first, _, ideal_last = parts(in_context - applied)
    lead_only = parts(fitted.feedforward(measured, smooth_hz=SMOOTH_HZ, final_state="rest") - applied)
    tail_only = parts(fitted.feedforward(measured, smooth_hz=SMOOTH_HZ, initial_state="rest") - applied)
    assert lead_only[0] < 1.15 * ideal_first + 0.1 and lead_only[2] > 2.5 * ideal_last
    assert tail_only[2] < 1.15 * ideal_last + 0.1 and tail_only[0] > 2.5 * ideal_first


def test_a_start_and_an_end_at_turning_points_are_continued(fitted, sine_run, context):
    applied, measured, in_context = window(sine_run, context, 4.25, 5.25)  # the sine's maximum, then minimum
    first, _, last = parts(fitted.feedforward(measured, smooth_hz=SMOOTH_HZ) - applied)
    ideal_first, _, ideal_last = parts(in_context - applied)
    assert first < 1.15 * ideal_first + 0.1 and last < 1.15 * ideal_last + 0.1, (first, last, ideal_first, ideal_last)


def test_the_old_behaviour_is_rest_rest(fitted, held_out):
    _, measured, _ = held_out
    # the training input filter first (one signal path), then the smoothing asked for
    smoothed = low_pass(low_pass(measured, 1 / RATE, fitted.input_filter_hz), 1 / RATE, SMOOTH_HZ)
    np.testing.assert_array_equal(
        fitted.feedforward(measured, smooth_hz=SMOOTH_HZ, initial_state="rest", final_state="rest"),
        fitted.voltage_of(smoothed),
    )


def test_mid_cycle_start_warns_unless_chosen(fitted, held_out, caplog):
    _, measured, _ = held_out
    with caplog.at_level(logging.WARNING, logger="piezotrack.baselines.open_lstm"):
        fitted.feedforward(measured, smooth_hz=SMOOTH_HZ)
    assert "starts mid-cycle" in caplog.text and "own first cycle" in caplog.text
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="piezotrack.baselines.open_lstm"):
        fitted.feedforward(measured, smooth_hz=SMOOTH_HZ, initial_state="cycle")
        fitted.feedforward(measured, smooth_hz=SMOOTH_HZ, initial_state="rest")
    assert "mid-cycle" not in caplog.text


def test_bad_states_are_refused(fitted, held_out):
    _, measured, _ = held_out
    with pytest.raises(ConfigError, match="initial_state must be one of auto, rest, cycle"):
        fitted.feedforward(measured, initial_state="steady")
    with pytest.raises(ConfigError, match="final_state"):
        fitted.feedforward(measured, final_state="stop")


def test_own_cycle_of_a_noisy_sine_and_of_a_ramp():
    t = np.arange(3500) / 1000
    noisy = np.sin(2 * np.pi * t + 1.0) + np.random.default_rng(0).normal(0, 0.01, t.size)
    assert abs(own_cycle(low_pass(noisy, 1e-3, 50)) - 1000) <= 2
    assert own_cycle(t) is None
    assert own_cycle(np.zeros(100)) is None


def test_lead_in_joins_the_trajectory_without_a_jump():
    t = np.arange(2600) / 1000
    x = 20 * np.sin(2 * np.pi * t + 0.7)
    lead, kind = lead_in(x, 1234, step=10)
    assert kind == "cycle" and lead.size % 10 == 0 and lead.size >= 1234
    step = np.abs(np.diff(x)).max()
    assert abs(x[0] - lead[-1]) <= 1.01 * step
    assert np.abs(np.diff(lead)).max() <= 1.01 * step  # the repeated cycle joins itself too


def test_a_trajectory_without_a_cycle_is_mirrored_within_the_stroke():
    x = np.linspace(0.0, 10.0, 500) ** 1.5  # accelerating, no turning point
    lead, kind = lead_in(x, 300, step=10, stroke_um=(-10.0, 40.0))
    assert kind == "mirror" and lead.size == 300
    np.testing.assert_allclose(lead[-1] - x[0], -(x[1] - x[0]))  # the velocity continues
    assert lead.min() == pytest.approx(-10.0)
    tail, kind = continuation(x, 300, stroke_um=(0.0, 40.0))
    assert kind == "mirror" and tail.size == 300 and tail.max() <= 40.0
    np.testing.assert_allclose(tail[0] - x[-1], x[-1] - x[-2])


def test_ends_moving_counts_a_turning_point_and_not_a_rest():
    t = np.arange(1250) / 1000
    assert ends_moving(np.sin(2 * np.pi * t), 60)  # ends at the maximum
    assert not ends_moving(np.concatenate([np.sin(2 * np.pi * t), np.ones(200)]), 60)
