"""The light names of the heavy registries match the registries."""

from piezotrack.baselines.identify import METHODS
from piezotrack.learn.networks import NETWORKS
from piezotrack.registry_names import IDENTIFY_METHODS, NETWORK_NAMES


def test_network_names_are_the_network_registry_in_its_order():
    assert tuple(NETWORKS) == NETWORK_NAMES


def test_identify_methods_are_the_identify_registry():
    assert tuple(METHODS) == IDENTIFY_METHODS
