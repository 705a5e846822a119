"""The two ILCs learn on a short trajectory and refuse to track another one."""

from __future__ import annotations

import numpy as np
import pytest

from piezotrack.baselines import ILC, RBFILC
from piezotrack.errors import DataError
from piezotrack.methods import Trials


def test_ilc_converges_to_the_noise_level(twin, short_desired):
    ilc = ILC(trials=4).fit(Trials(twin, short_desired))
    h = ilc.history_
    assert h.shape == (4,)
    assert h[0] > 0.2  # plain PI on this trajectory
    assert (np.diff(h[:3]) < 0).all()
    assert h[-1] < 0.08  # the sensor noise alone is 0.05 um rms


def test_ilc_lead_matters(twin, short_desired):
    with_lead = ILC(trials=2).fit(Trials(twin, short_desired)).history_[-1]
    without = ILC(trials=2, lead_samples=0).fit(Trials(twin, short_desired)).history_[-1]
    assert with_lead < 0.7 * without


def test_rbf_ilc_error_decreases_over_trials(twin, short_desired):
    rbf = RBFILC(trials=4).fit(Trials(twin, short_desired))
    assert (np.diff(rbf.history_) < 0).all()
    assert rbf.history_[-1] < 0.8 * rbf.history_[0]
    assert 0 < rbf.stability_ < 2
    assert rbf.weights_.shape == (rbf.centres**2,)


def test_rbf_ilc_refuses_a_diverging_learning_rate(twin, short_desired):
    with pytest.raises(DataError, match="diverge"):
        RBFILC(learning_rate=1e-2).fit(Trials(twin, short_desired))


@pytest.mark.parametrize("method", [ILC(trials=2), RBFILC(trials=2)], ids=["ilc", "rbf_ilc"])
def test_track_replays_only_the_fitted_trajectory(method, twin, short_desired, other_desired):
    method.fit(Trials(twin, short_desired))
    run = method.track(twin, short_desired)
    np.testing.assert_array_equal(run["reference"], method.reference_)
    np.testing.assert_array_equal(run["desired"], short_desired["desired"])
    with pytest.raises(DataError, match="re-run"):
        method.track(twin, other_desired)
    with pytest.raises(DataError, match="re-run"):
        method.track(twin, short_desired[:-10])


def test_bad_hyper_parameters_fail_at_fit(twin, short_desired):
    with pytest.raises(DataError, match="trials"):
        ILC(trials=0).fit(Trials(twin, short_desired))
    with pytest.raises(DataError, match="lead_samples"):
        ILC(lead_samples=-1).fit(Trials(twin, short_desired))
    with pytest.raises(DataError, match="q_cutoff_hz"):
        ILC(q_cutoff_hz=9000.0).fit(Trials(twin, short_desired))


def test_ilc_keeps_its_learned_reference_inside_the_plants_declared_speed(short_desired, caplog):
    """Near a stage's reach the learned reference outruns the plant's declared speed: every trial and the
    replay are slew-limited to it (with a warning) instead of the plant refusing the run mid-learning."""
    import dataclasses

    from piezotrack.motion import derivatives
    from piezotrack.twin import PlantConfig, TwinPlant

    desired_speed = float(np.abs(derivatives(short_desired["desired"], short_desired.dt)[0]).max())
    free = TwinPlant()
    free.reset(seed=7)
    learned = ILC(trials=3).fit(Trials(free, short_desired)).reference_
    learned_speed = float(np.abs(derivatives(learned, short_desired.dt)[0]).max())
    limit = 0.5 * (desired_speed + learned_speed)
    assert desired_speed < limit < learned_speed  # the desired trajectory fits; what the ILC learns does not
    config = PlantConfig()
    plant = TwinPlant(dataclasses.replace(config, limits=dataclasses.replace(config.limits, velocity_um_s=limit)))
    plant.reset(seed=7)
    with caplog.at_level("WARNING", logger="piezotrack.plant"):
        ilc = ILC(trials=3).fit(Trials(plant, short_desired))
        run = ilc.track(plant, short_desired)
    assert np.abs(derivatives(ilc.reference_, short_desired.dt)[0]).max() <= limit * (1 + 1e-9)
    assert np.abs(derivatives(run["reference"], short_desired.dt)[0]).max() <= limit * (1 + 1e-9)
    assert "the ILC reference" in caplog.text and "slew-limited" in caplog.text
    assert ilc.history_[-1] < 0.5 * ilc.history_[0]  # it still learns


def test_ilc_started_from_a_good_reference_needs_fewer_trials(twin, short_desired):
    plain = ILC(trials=4).fit(Trials(twin, short_desired))
    # a reference near the converged one (as a learned inverse gives): the second trial's
    warm = ILC(trials=2).fit(Trials(twin, short_desired))
    started = ILC(trials=2).fit(Trials(twin, short_desired, start=warm.reference_))
    assert started.history_[0] < 0.5 * plain.history_[0]  # its first trial already plays the good reference
    assert started.history_[-1] <= 1.2 * plain.history_[-1]  # two trials reach what plain ILC needs four for
    with pytest.raises(DataError, match="Trials.start"):
        ILC(trials=2).fit(Trials(twin, short_desired, start=warm.reference_[:-1]))
