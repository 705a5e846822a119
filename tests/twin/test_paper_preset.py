"""The ``paper`` preset reproduces the paper's PID row of Table 3 within 5 % (measured-output erms)."""

from __future__ import annotations

import numpy as np
import pytest

from piezotrack.analysis.metrics import tracking_errors
from piezotrack.experiments import paper
from piezotrack.experiments.stages import TAIL_S, sine_desired
from piezotrack.twin import TwinPlant, presets


@pytest.fixture(scope="module")
def pid_row():
    config = presets.load("paper")
    plant = TwinPlant(config)
    plant.reset(seed=0)
    out = {}
    for w in paper.SINE_OMEGAS_RAD_S:
        desired = sine_desired(w, config.sampling.rate_hz, 4)
        end = desired.n - int(round(TAIL_S * config.sampling.rate_hz))
        yd = desired["desired"]
        run = plant.run(yd)
        out[w] = tracking_errors(yd[:end], run["actual"][:end], dt=desired.dt, skip_s=2 * np.pi / w).erms_um
    return out


@pytest.mark.parametrize("omega", paper.SINE_OMEGAS_RAD_S)
def test_plain_pi_on_the_paper_preset_reproduces_the_papers_pid_row(pid_row, omega):
    expected = paper.TABLE3[omega]["PID"][1]
    assert pid_row[omega] == pytest.approx(expected, rel=0.05), f"PID erms at {omega} rad/s"


def test_the_paper_preset_uses_the_rate_dependent_physics():
    c = presets.load("paper")
    assert c.hysteresis.alpha_rate_s_per_V > 0
    assert c != presets.load("reference")
