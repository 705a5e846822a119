"""Every registered method keeps the estimator manners of piezotrack.methods."""

from __future__ import annotations

import inspect

import pytest

from piezotrack.baselines import METHODS, NotFittedError, TrackingMethod
from piezotrack.errors import PiezotrackError
from piezotrack.methods import Trials, register

BASELINES = ["ilc", "pi_pismc", "rbf_ilc"]


def test_the_baselines_are_registered_by_name():
    for name in BASELINES:
        assert METHODS[name].name == name


def test_a_name_cannot_be_taken_twice():
    with pytest.raises(ValueError, match="already registered"):
        register("ilc")(type("Other", (), {}))


@pytest.mark.parametrize("name", BASELINES)
def test_constructor_stores_hyper_parameters_only(name):
    cls = METHODS[name]
    params = inspect.signature(cls).parameters
    method = cls()
    assert isinstance(method, TrackingMethod)
    assert not [k for k in vars(method) if k.endswith("_")]  # nothing learned yet
    for key, param in params.items():
        assert getattr(method, key) == param.default
    # no validation in the constructor: nonsense is stored and only fit complains
    odd = cls(**{key: "nonsense" for key in params})
    assert all(getattr(odd, key) == "nonsense" for key in params)


@pytest.mark.parametrize("name", BASELINES)
def test_track_before_fit_is_a_clear_error(name, twin, short_desired):
    with pytest.raises(NotFittedError, match="fit") as info:
        METHODS[name]().track(twin, short_desired)
    assert isinstance(info.value, PiezotrackError) and isinstance(info.value, ValueError)


@pytest.mark.parametrize("name", BASELINES)
def test_fit_returns_the_method_with_learned_attributes(name, twin, short_desired):
    cls = METHODS[name]
    if name == "pi_pismc":
        method = cls(identification_hz=2.0, identification_cycles=3, skip_s=0.5)
        fitted = method.fit(twin)
    else:
        method = cls(trials=2)
        fitted = method.fit(Trials(twin, short_desired))
    assert fitted is method
    assert [k for k in vars(method) if k.endswith("_")]
    run = method.track(twin, short_desired)
    assert "desired" in run and run.n == short_desired.n
