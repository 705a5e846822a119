"""The ``reference_fast`` preset: the reference twin's physics, with limits for tracking above its bandwidth."""

import numpy as np
import pytest

from piezotrack.errors import RangeError
from piezotrack.twin import TwinPlant, presets


def _sine(f_hz, amplitude_um, n=3000):
    t = np.arange(n) * 1e-4
    return 30.0 + amplitude_um * np.sin(2 * np.pi * f_hz * t)


def test_it_takes_the_fast_tests_the_reference_refuses():
    x = _sine(150.0, 5.0)  # 4712 um/s, 4.4e6 um/s^2
    with pytest.raises(RangeError, match="acceleration"):
        TwinPlant(presets.load("reference")).limits.require(x, 1e-4)
    TwinPlant(presets.load("reference_fast")).limits.require(x, 1e-4)


def test_below_its_amplifiers_slew_it_is_the_reference_twin_exactly():
    fast, ref = TwinPlant(presets.load("reference_fast")), TwinPlant(presets.load("reference"))
    x = _sine(20.0, 10.0)  # inside both twins' limits
    fast.reset(seed=4)
    ref.reset(seed=4)
    np.testing.assert_array_equal(fast.run(x)["actual"], ref.run(x)["actual"])


def test_its_amplifier_slews_at_most_i_over_c():
    config = presets.load("reference_fast")
    slew_V_s = config.amplifier.current_max_mA * 1e-3 / (config.amplifier.capacitance_uF * 1e-6)
    assert config.limits.velocity_um_s < slew_V_s * config.hysteresis.d_p  # the declared speed it can reach
