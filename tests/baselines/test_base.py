"""The baselines are registered by name (the estimator manners: tests/test_method_conformance.py)."""

from __future__ import annotations

import pytest

from piezotrack.baselines import METHODS
from piezotrack.methods import register

BASELINES = ["ilc", "pi_pismc", "pid", "rbf_ilc"]


def test_the_baselines_are_registered_by_name():
    for name in BASELINES:
        assert METHODS[name].name == name


def test_a_name_cannot_be_taken_twice():
    with pytest.raises(ValueError, match="already registered"):
        register("ilc")(type("Other", (), {}))
