"""The default twin under plain PI reproduces the paper's PID tracking errors (Table 3)."""

import math

import numpy as np
import pytest

from piezotrack.analysis.metrics import tracking_errors
from piezotrack.experiments import paper
from piezotrack.twin import TwinPlant

#: The paper's PID row of Table 3: erms (µm) of 30 + 30 sin(w t) µm, by w (rad/s).
PAPER_PID_ERMS_UM = {w: row["PID"][1] for w, row in paper.TABLE3.items()}


@pytest.fixture(scope="module")
def plant():
    return TwinPlant()


@pytest.mark.parametrize("omega", sorted(PAPER_PID_ERMS_UM))
def test_pi_tracking_error_matches_the_paper(plant, omega):
    plant.reset(seed=0)
    period = int(round(2 * math.pi / omega / plant.dt))
    t = np.arange(4 * period) * plant.dt
    desired = 30.0 + 30.0 * np.sin(omega * t)
    run = plant.run(desired)  # plain PI: the desired trajectory is the reference
    # skip the first period, evaluate the next three, on the measured output
    erms = tracking_errors(desired, run["actual"], skip_samples=period).erms_um
    assert erms == pytest.approx(PAPER_PID_ERMS_UM[omega], rel=0.05)


def test_error_grows_like_a_pure_delay(plant):
    # the closed loop behaves like a ~3.5 ms delay: erms ~ 30/sqrt(2) * w * delay
    plant.reset(seed=0)
    delays = []
    for omega in (15.0, 50.0):
        period = int(round(2 * math.pi / omega / plant.dt))
        t = np.arange(4 * period) * plant.dt
        desired = 30.0 + 30.0 * np.sin(omega * t)
        erms = tracking_errors(desired, plant.run(desired)["true"], skip_samples=period).erms_um
        delays.append(erms / (30.0 / math.sqrt(2) * omega))
    assert delays[0] == pytest.approx(3.5e-3, rel=0.1)
    assert delays[1] == pytest.approx(delays[0], rel=0.05)
