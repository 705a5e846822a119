"""Loop width, settling and recovery time on hand-made signals with known answers."""

import math

import numpy as np
import pytest

from piezotrack.analysis.response_metrics import loop_width, recovery_time, settling_time
from piezotrack.errors import DataError


def test_loop_width_of_a_parallelogram():
    # rising along y = u, falling along y = u + 2: width 2 everywhere
    u = np.concatenate([np.linspace(0, 10, 101), np.linspace(10, 0, 101)[1:]])
    y = np.concatenate([u[:101], u[101:] + 2.0])
    width, _ = loop_width(u, y)
    assert width == pytest.approx(2.0, abs=1e-9)
    with pytest.raises(DataError):
        loop_width(np.linspace(0, 1, 10), np.zeros(10))  # never falls


def test_settling_time_edge_cases():
    t = np.arange(10) * 0.1
    assert settling_time(t, np.ones(10), t_step=0.0, target=1.0, band=0.1) == 0.0
    assert settling_time(t, np.zeros(10), t_step=0.0, target=1.0, band=0.1) == math.inf
    y = np.array([0, 0, 0.5, 1.5, 0.95, 1.0, 1.0, 1.0, 1.0, 1.0])
    assert settling_time(t, y, t_step=0.1, target=1.0, band=0.1) == pytest.approx(0.3)


def test_recovery_time_needs_to_stay_in_the_band():
    t = np.arange(200) * 1e-3
    d = np.where(t >= 0.05, 1.0, 0.0)
    d[100] = 0.0  # one sample back in the band is not a recovery
    d[120:] = 0.0
    assert recovery_time(t, d, t_onset=0.05, band=0.1, hold_s=0.005) == pytest.approx(0.07)
    assert recovery_time(t, np.where(t >= 0.05, 1.0, 0.0), t_onset=0.05, band=0.1, hold_s=0.005) == math.inf


# --------------------------------------------------------------------------- report and figures
