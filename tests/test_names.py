"""The light names of the heavy registries match the registries, in one spelling."""

import pytest

from piezotrack.baselines.identify import identify_open_loop
from piezotrack.errors import ConfigError
from piezotrack.learn.networks import NETWORKS
from piezotrack.methods import load_methods
from piezotrack.registry_names import IDENTIFY_METHODS, NETWORK_NAMES, identify_method_name
from piezotrack.trajectory import Trajectory


def test_network_names_are_the_network_registry_in_its_order():
    assert tuple(NETWORKS) == NETWORK_NAMES


def test_identify_names_open_lstm_as_the_method_registry_does():
    assert "open_lstm" in IDENTIFY_METHODS and "open_lstm" in load_methods()
    assert identify_method_name("open-lstm") == "open_lstm"  # the older spelling still reads
    assert set(IDENTIFY_METHODS) - {"pi", "linear"} <= set(load_methods())


def test_identify_refuses_a_name_it_does_not_list():
    rec = Trajectory(1e-3, {"voltage": [0.0, 1.0, 2.0], "actual": [0.0, 1.0, 2.0]}, name="r")
    with pytest.raises(ConfigError, match="choose one of pi, open_lstm, linear"):
        identify_open_loop([rec], "gru")
