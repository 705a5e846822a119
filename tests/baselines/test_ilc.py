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
