"""piezotrack.characterize on a rig written in a few lines (not the twin), on recordings, and its errors."""

import json
import math

import numpy as np
import pytest
from scipy.signal import freqz, lfilter

from piezotrack import characterize as ch
from piezotrack.deploy.rig import RigPlant
from piezotrack.errors import ConfigError, DataError
from piezotrack.plant import PlantLimits
from piezotrack.trajectory import Trajectory

CORNER_HZ, DT, NOISE_UM = 40.0, 1e-4, 0.02


class LagLoop(RigPlant):
    """A first-order closed loop (40 Hz corner) with sensor noise; ``disturbance`` adds a disturbance input."""

    def __init__(self, disturbance: bool = False):
        super().__init__(dt=DT, limits=PlantLimits(stroke_um=(0.0, 60.0)), name="lag")
        self.disturbance, self.rng = disturbance, np.random.default_rng(0)

    @property
    def inputs(self):
        return super().inputs | ({"disturbance_um"} if self.disturbance else set())

    def on_reset(self, seed):
        self.rng = np.random.default_rng(seed)

    def play(self, reference, disturbance_um=None):
        pole = math.exp(-2 * math.pi * CORNER_HZ * DT)

        def lag(x):
            return lfilter([1 - pole], [1, -pole], x, zi=[pole * x[0]])[0]

        d = np.zeros(reference.size) if disturbance_um is None else disturbance_um  # at the output, rejected
        return lag(reference) + d - lag(d) + self.rng.normal(0, NOISE_UM, reference.size)


def exact_bandwidth_hz() -> float:
    pole = math.exp(-2 * math.pi * CORNER_HZ * DT)
    f = np.linspace(1.0, 200.0, 200001)
    _, h = freqz([1 - pole], [1, -pole], worN=f, fs=1 / DT)
    return float(f[np.argmax(20 * np.log10(np.abs(h)) < -3.0)])


def test_frequency_response_of_a_rig_finds_its_bandwidth():
    rig = LagLoop()
    fr = ch.frequency_response(rig, seed=1)
    assert fr.bandwidth_hz == pytest.approx(exact_bandwidth_hz(), rel=0.03)
    assert fr.coherent.all() and (fr.coherence > 0.99).all()
    assert fr.phase_deg[0] > -5 and fr.phase_deg[-1] < -60  # a lag
    out = json.loads(json.dumps(fr.to_dict(), allow_nan=False))
    assert out["bandwidth_hz"] == pytest.approx(fr.bandwidth_hz) and len(out["points"]) == fr.frequency_hz.size
    axes = fr.plot()
    assert len(axes) == 3 and axes[0].figure is axes[2].figure


def test_a_recording_of_the_rig_gives_the_same_bandwidth_and_low_coherence_where_unexcited():
    rig = LagLoop()
    excitation = ch.multisine_excitation(rig)
    rig.reset(2)
    recording = rig.run(excitation["reference"])
    fr = ch.frequency_response(recording)
    assert fr.method == "h1" and fr.bandwidth_hz == pytest.approx(exact_bandwidth_hz(), rel=0.03)
    assert fr.coherent.sum() == 18  # the multisine's lines, nothing between them
    assert np.median(fr.coherence[~fr.coherent]) < 0.5
    # excited only up to 20 Hz: the bandwidth cannot be told, and says so
    slow = ch.multisine_excitation(rig, frequencies_hz=(2, 4, 6, 8, 10, 14, 20))
    low = ch.frequency_response(rig.run(slow["reference"]))
    assert math.isnan(low.bandwidth_hz) and "not reached" in low.bandwidth_note and "20 Hz" in low.bandwidth_note
    assert low.coherent_band_hz == (2.0, 20.0)
    assert not low.coherent[low.frequency_hz > 21].any()


def test_a_gap_in_the_excitation_leaves_the_bandwidth_undetermined():
    rig = LagLoop()
    gap = ch.multisine_excitation(rig, frequencies_hz=(2, 4, 6, 8, 10, 100, 150))
    fr = ch.frequency_response(rig.run(gap["reference"]))
    assert math.isnan(fr.bandwidth_hz) and "between 10 and 100 Hz" in fr.bandwidth_note


def test_a_random_recording_is_estimated_with_hann_windows():
    rig = LagLoop()
    rng = np.random.default_rng(3)
    ref = 30 + np.cumsum(rng.normal(0, 0.02, 60000))  # a random walk: broadband, not periodic
    ref = 30 + 10 * (ref - ref.mean()) / np.ptp(ref)
    fr = ch.frequency_response(rig.run(ref), min_coherence=0.8)
    assert fr.bandwidth_hz == pytest.approx(exact_bandwidth_hz(), rel=0.1)


def test_step_repeatability_and_loops_on_the_rig():
    rig = LagLoop()
    step = ch.step_response(rig, seed=0)
    assert (step.start_um, step.end_um) == (20.0, 40.0) and step.true_um is None and step.output == "actual"
    tau, speed = 1 / (2 * math.pi * CORNER_HZ), rig.limits.velocity_um_s
    ramp = 20.0 / speed  # the step rises at the declared speed, then the lag catches up
    assert math.log(9) * tau < step.rise_time_s < math.log(9) * tau + ramp
    behind = speed * tau * (1 - math.exp(-ramp / tau))  # how far the output lags at the end of the ramp
    assert step.settling_time_s == pytest.approx(ramp + tau * math.log(behind / step.band_um), rel=0.1)
    assert step.overshoot_percent < 1.0
    assert json.dumps(step.to_dict(), allow_nan=False)
    step.plot()
    rig.reset(0)  # the same run as a recording, ramp and all: the same step and figures
    recorded = ch.step_response(rig.run(step.reference_um))
    assert (recorded.start_um, recorded.end_um, recorded.t_step_s) == (20.0, 40.0, step.t_step_s)
    assert recorded.settling_time_s == step.settling_time_s and recorded.rise_time_s == step.rise_time_s
    repeat = ch.repeatability_test(rig, np.full(2000, 30.0), n_repeats=5)
    assert repeat.stats.n_repeats == 5 and repeat.stats.mean_variance_um2 == pytest.approx(
        NOISE_UM**2 * 4 / 5, rel=0.1
    )  # 1/n of 5
    loops = ch.hysteresis_loops(rig, amplitudes=(20.0, 40.0), frequencies_hz=(2.0,))
    assert [loop.input_name for loop in loops] == ["reference", "reference"]
    lag = math.atan(2.0 / CORNER_HZ)  # a lag opens a linear loop into an ellipse of about sin(phase) of its span
    assert loops[1].width_percent == pytest.approx(100 * math.sin(lag), rel=0.2)
    loops.plot()


def test_disturbance_rejection_needs_a_declared_disturbance_input():
    with pytest.raises(ConfigError, match="disturbance input.*LagLoop declares inputs reference"):
        ch.disturbance_rejection(LagLoop())
    d = ch.disturbance_rejection(LagLoop(disturbance=True), size=1.0, seed=0)
    assert d.input == "disturbance_um" and d.unit == "um" and math.isnan(d.peak_deviation_true_um)
    assert 0.5 < d.peak_deviation_um <= 1.05
    assert d.recovery_time_s < 0.05
    d.plot()


def test_open_loop_hysteresis_needs_the_feedforward_input():
    with pytest.raises(ConfigError, match="feedforward_V"):
        ch.hysteresis_loops(LagLoop(), input="feedforward_V")


def test_bad_recordings_are_refused_clearly():
    t = np.arange(30000) * DT
    good = {"reference": 30 + np.sin(2 * np.pi * 5 * t), "actual": 30 + np.sin(2 * np.pi * 5 * t - 0.1)}
    nan = dict(good, actual=np.where(t == t[1234], np.nan, good["actual"]))
    with pytest.raises(DataError, match=r"actual_um is nan at sample 1234 \(t = 0.1234 s\)"):
        ch.frequency_response(Trajectory(DT, nan, name="run"))
    with pytest.raises(DataError, match="no actual_um column"):
        ch.frequency_response(Trajectory(DT, {"reference": good["reference"]}))
    with pytest.raises(DataError, match="too short"):
        ch.frequency_response(Trajectory(DT, good)[:3000])
    with pytest.raises(DataError, match="does not move"):
        ch.frequency_response(Trajectory(DT, dict(good, reference=np.full(t.size, 30.0))))
    noise = np.random.default_rng(0).normal(size=t.size)
    with pytest.raises(DataError, match="coherence"):
        ch.frequency_response(Trajectory(DT, dict(good, actual=noise)))
    with pytest.raises(ConfigError, match="takes a plant"):
        ch.frequency_response(object())
    with pytest.raises(DataError, match="no step"):
        ch.step_response(Trajectory(DT, good))


def test_open_loop_loops_of_the_twin_and_of_its_recording_agree():
    from piezotrack.twin import TwinPlant

    open_twin = TwinPlant().with_feedback("open")
    (played,) = ch.hysteresis_loops(open_twin, output="true", seed=0).loops  # 0-150 V at 1 Hz, as feasibility
    assert (played.input_name, played.amplitude) == ("voltage", 150.0) and 10 < played.width_percent < 15
    t = np.arange(30000) * open_twin.dt
    volts = 75 - 75 * np.cos(2 * np.pi * t)
    open_twin.reset(0)
    recording = open_twin.run(np.zeros(t.size), feedforward_V=volts).with_signals(voltage=volts)
    (loop,) = ch.hysteresis_loops(recording, output="true", skip_s=2.0).loops
    assert loop.input_name == "voltage" and math.isnan(loop.frequency_hz)
    assert loop.width_percent == pytest.approx(played.width_percent, rel=1e-6)


def test_repeatability_of_recordings():
    rig = LagLoop()
    runs = [rig.run(np.full(3000, 30.0)) for _ in range(4)]
    test = ch.repeatability_test(runs)
    assert test.stats.n_repeats == 4 and test.stats.mean_variance_um2 == pytest.approx(NOISE_UM**2 * 3 / 4, rel=0.1)
    with pytest.raises(DataError, match="another reference"):
        ch.repeatability_test([runs[0], rig.run(np.full(3000, 31.0))])
