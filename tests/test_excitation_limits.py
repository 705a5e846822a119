"""The excitation stays inside the plant's declared velocity limit (issue 13: slow_creep's seed 2
reached 3233 µm/s against its declared 3000 and the twin refused the recording)."""

import numpy as np
import pytest

from piezotrack.errors import ConfigError
from piezotrack.motion import MotionRange, derivatives
from piezotrack.trajectories.excitation import excitation_references, limit_options
from piezotrack.twin import TwinPlant


def _fastest(refs):
    return max(float(np.abs(derivatives(r, 1e-4)[0]).max()) for r in refs)


def test_the_fastest_sample_is_capped_at_the_plants_limit():
    free = excitation_references(5, 1.0, 1e4, seed=2)
    assert _fastest(free) > 2500.0  # without the cap, this batch is faster than the limit below
    capped = excitation_references(5, 1.0, 1e4, seed=2, max_velocity_um_s=2500.0)
    assert _fastest(capped) <= 2500.0 * (1 + 1e-9)
    assert len(capped) == 5


def test_the_reference_twins_limit_leaves_its_excitation_bit_identical():
    free = excitation_references(5, 1.0, 1e4, seed=2)
    capped = excitation_references(5, 1.0, 1e4, seed=2, **limit_options(TwinPlant().limits))
    for a, b in zip(free, capped, strict=True):
        np.testing.assert_array_equal(a, b)


def test_a_speed_at_or_above_the_limit_is_refused_naming_both():
    with pytest.raises(ConfigError, match=r"3000 µm/s .*declared limit 3000 µm/s"):
        excitation_references(2, 1.0, 1e4, velocity_um_s=3000.0, max_velocity_um_s=3000.0)


def test_limit_options_reads_a_plants_limits():
    assert limit_options(MotionRange((0.0, 10.0), 800.0, 2e5)) == {
        "max_velocity_um_s": 800.0,
        "max_acceleration_um_s2": 2e5,
    }


def test_the_acceleration_stays_under_a_plant_limit_below_the_default():
    # a plant limit under the fast specs' default max(4e5, 250 v) (slow_creep: 4e5 against 5e5)
    free = excitation_references(10, 2.0, 1e4, seed=3)
    assert max(float(np.abs(derivatives(r, 1e-4)[1]).max()) for r in free) > 4.2e5
    capped = excitation_references(10, 2.0, 1e4, seed=3, max_velocity_um_s=3000.0, max_acceleration_um_s2=4.2e5)
    assert max(float(np.abs(derivatives(r, 1e-4)[1]).max()) for r in capped) <= 4.2e5 * (1 + 1e-9)
    assert _fastest(capped) <= 3000.0 * (1 + 1e-9)
