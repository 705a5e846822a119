"""The end of a desired trajectory: continued, decelerated to rest, compensated without a jump."""

import numpy as np
import pytest

from piezotrack.deploy.streaming import StreamingCompensator, preview_samples, stream_end_tail
from piezotrack.errors import ConfigError
from piezotrack.learn.features import END_DECELERATION_FRACTION, FeatureSpec, end_samples, end_tail, extend_end
from piezotrack.twin import TwinPlant

DT = 1e-4


@pytest.mark.parametrize(
    "spec",
    [FeatureSpec(), FeatureSpec("pos", future=3, decimation=5), FeatureSpec("pos+vel+acc", future=0, decimation=1)],
)
def test_end_samples_is_the_streaming_preview(spec):
    assert end_samples(spec) == preview_samples(spec)


def test_a_moving_end_continues_then_decelerates_uniformly_to_rest():
    v, a = 1000.0, 2e5  # stops after 5 ms = 50 samples, 2.5 um further
    yd = 20.0 + v * DT * np.arange(100)
    ext = extend_end(yd, DT, 100, deceleration_um_s2=a, stroke_um=(0.0, 60.0))
    assert ext.shape == (200,) and np.array_equal(ext[:100], yd)
    step = np.diff(ext)
    assert step[99] == pytest.approx(v * DT - 0.5 * a * DT**2)  # the first new step: still moving
    assert np.all(np.diff(step[99:]) <= 1e-12)  # never speeds up
    acc = np.diff(step[99:]) / DT**2
    assert np.abs(acc).max() <= a * (1 + 1e-6)  # no harder than asked
    assert ext[-1] == pytest.approx(yd[-1] + v**2 / (2 * a))
    assert np.all(ext[150:] == ext[-1])  # at rest after the stop


def test_the_continuation_stops_at_the_position_bound_when_room_is_short():
    v = 1000.0
    yd = 55.0 + v * DT * np.arange(50)  # ends at 59.9 um, 0.1 um below the bound
    ext = extend_end(yd, DT, 100, deceleration_um_s2=1e5, stroke_um=(0.0, 60.0))
    assert ext.max() <= 60.0 + 1e-9 and ext[-1] == pytest.approx(60.0)
    assert np.all(np.diff(ext) >= -1e-12)  # no reversal
    down = extend_end(yd[::-1] - 55.0, DT, 100, deceleration_um_s2=1e5, stroke_um=(0.0, 60.0))
    assert down.min() >= 0.0 and down[-1] == pytest.approx(0.0)


def test_an_end_at_rest_or_beyond_the_range_is_held():
    at_rest = np.r_[np.linspace(10, 20, 50), np.full(5, 20.0)]
    assert np.all(extend_end(at_rest, DT, 30, deceleration_um_s2=1e5, stroke_um=(0, 60))[55:] == 20.0)
    beyond = np.linspace(50, 70, 50)
    assert np.all(extend_end(beyond, DT, 30, deceleration_um_s2=1e5, stroke_um=(0, 60))[50:] == 70.0)
    assert np.all(end_tail(30.0, 500.0, DT, 0, deceleration_um_s2=1e5, stroke_um=(0, 60)).shape == (0,))


def test_a_bad_deceleration_is_refused_by_name():
    with pytest.raises(ConfigError, match="deceleration_um_s2"):
        extend_end(np.arange(3.0), DT, 5, deceleration_um_s2=0.0, stroke_um=(0, 60))


def ramp_that_ends_moving(v_um_s: float, start_um: float = 10.0, end_um: float = 46.0) -> np.ndarray:
    """At rest, a 40 ms ramp-up of the speed (within the tiny model's envelope), then v until it ends."""
    n = int((0.05 + (end_um - start_um) / v_um_s) / DT)  # the speed ramp costs 20 ms of travel
    t = np.arange(n) * DT
    speed = v_um_s * np.clip((t - 0.03) / 0.04, 0, 1)
    return start_um + np.cumsum(speed) * DT


def test_a_ramp_that_ends_moving_is_compensated_without_a_jump_and_tracked_to_its_end(tiny_model):
    model = tiny_model.model_
    v = 400.0
    yd = ramp_that_ends_moving(v)
    assert not model.envelope.findings(yd, DT)  # inside what the model was trained on
    r = model.compensate(yd)
    P = preview_samples(model.spec)
    mid = slice(yd.size // 2, yd.size - 2 * P)
    correction = r - yd
    # over the last preview window the correction changes smoothly: at most a quarter of the
    # desired's own step per sample (a dead stop in the preview made it ~0.9 x the step)
    assert np.abs(np.diff(correction[-P:])).max() <= 0.25 * v * DT
    # hence the reference's steps stay near the ramp's, far inside the slew limit
    assert np.abs(np.diff(r[-P:])).max() <= 1.25 * v * DT < model.rate_limit_um_s * DT
    plant = TwinPlant()
    plant.reset(seed=3)
    e = plant.run(r)["actual"] - yd
    rms_mid, rms_end = np.sqrt(np.mean(e[mid] ** 2)), np.sqrt(np.mean(e[-P:] ** 2))
    # the tracking error over the last preview window is not worse than 1.5 x mid-ramp's
    assert rms_end <= 1.5 * rms_mid, (rms_end, rms_mid)
    assert np.abs(e[-P:]).max() <= 2.0 * np.abs(e[mid]).max(), (np.abs(e[-P:]).max(), np.abs(e[mid]).max())


def test_streaming_ends_the_same_way(tiny_model):
    model = tiny_model.model_
    yd = ramp_that_ends_moving(400.0)
    offline = model.compensate(yd)
    comp = StreamingCompensator(model)
    streamed = comp.run(yd)
    assert np.abs(streamed - offline).max() <= 1e-5
    # the tail the stream fed is the offline continuation
    np.testing.assert_allclose(stream_end_tail(model, yd), model.extend_end(yd)[yd.size :], rtol=0, atol=1e-12)
    comp.reset(yd[0])
    for value in yd:
        comp.step(value)
    np.testing.assert_allclose(comp.end_tail(), model.extend_end(yd)[yd.size :], rtol=0, atol=1e-12)


def test_the_continuation_decelerates_within_the_envelope(tiny_model):
    model = tiny_model.model_
    yd = ramp_that_ends_moving(400.0)
    tail = model.extend_end(yd)[yd.size - 1 :]
    acc = np.diff(tail, 2) / DT**2
    assert np.abs(acc).max() <= END_DECELERATION_FRACTION * model.envelope.acceleration_um_s2 * (1 + 1e-6)
    assert not model.envelope.findings(model.extend_end(yd), DT)


def test_an_envelope_without_acceleration_stops_at_once(tiny_model):
    import dataclasses

    model = tiny_model.model_
    still = dataclasses.replace(model, envelope=dataclasses.replace(model.envelope, acceleration_um_s2=0.0))
    yd = ramp_that_ends_moving(400.0)
    assert np.all(still.extend_end(yd)[yd.size :] == yd[-1])
    assert np.all(stream_end_tail(still, yd) == yd[-1])
