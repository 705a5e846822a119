import numpy as np
import pytest

from piezotrack.errors import ConfigError
from piezotrack.learn.features import FeatureSpec, correction_to_loop_rate, window_features


def test_window_positions_and_velocities_of_a_ramp():
    spec = FeatureSpec("pos+vel", past=2, future=3, decimation=1)
    y = 2.0 * np.arange(20.0)
    f = window_features(y, spec, dt_m=0.5)
    assert f.shape == (20, spec.n_inputs) == (20, 12)
    np.testing.assert_array_equal(f[10, :6], y[8:14])
    np.testing.assert_allclose(f[10, 6:], 4.0)  # 2 um per 0.5 s


def test_acceleration_of_a_parabola_and_edge_padding():
    spec = FeatureSpec("pos+vel+acc", past=1, future=1, decimation=1)
    y = np.arange(10.0) ** 2
    f = window_features(y, spec, dt_m=1.0)
    np.testing.assert_allclose(f[5, 6:], 2.0)
    np.testing.assert_array_equal(f[0, :3], [0.0, 0.0, 1.0])  # rest before the start


def test_interpolation_hits_model_steps_and_is_linear_between():
    c_m = np.array([0.0, 1.0, 3.0])
    c = correction_to_loop_rate(c_m, 25, 10)
    assert c[0] == 0 and c[10] == 1 and c[20] == 3
    assert c[5] == pytest.approx(0.5) and c[15] == pytest.approx(2.0) and c[24] == 3


def test_bad_specs_name_the_setting():
    with pytest.raises(ConfigError, match="features"):
        FeatureSpec("pos+jerk").validate()
    with pytest.raises(ConfigError, match="past"):
        FeatureSpec(past=-1).validate()
    with pytest.raises(ConfigError, match="decimation"):
        FeatureSpec(decimation=0).validate()
