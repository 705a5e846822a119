"""Every registered tracking method passes one conformance suite, :func:`piezotrack.checks.check_method`.

The suite (like scikit-learn's ``check_estimator``) builds each method from its
own declared ``tiny_params`` and fits it on what it declares it fits on
(``fits_on``), so a new method needs no edit here: it declares its tags and
passes. The tests below that are about the suite itself check that it sees
every built-in and that it reports a method that breaks the contract.
"""

from __future__ import annotations

from typing import Any

import pytest

from piezotrack.baselines import PID, PIPISMC
from piezotrack.checks import MethodConformanceError, check_method
from piezotrack.errors import ConfigError
from piezotrack.learn.closed_lstm import ClosedLSTM
from piezotrack.methods import (
    METHODS,
    FeedforwardMethod,
    ReferenceMethod,
    check_fitted,
    desired_signal,
    load_methods,
    tags,
)
from piezotrack.plant import FEEDFORWARD, REFERENCE
from piezotrack.twin import TwinPlant

load_methods()


def test_every_built_in_method_is_registered():
    assert {"pid", "ilc", "rbf_ilc", "pi_pismc", "closed_lstm", "open_lstm"} <= set(METHODS)


@pytest.mark.parametrize("name", sorted(METHODS))
def test_each_registered_method_meets_the_contract(name):
    report = check_method(name)  # raises MethodConformanceError listing every failure
    assert report.ok and not report.skipped, str(report)
    assert "fit returns the method itself, fitted" in report.passed
    assert "score gives finite errors within twice the desired amplitude" in report.passed


def test_isinstance_of_reference_method_is_refused():
    with pytest.raises(TypeError, match="runtime_checkable"):
        isinstance(PIPISMC(), ReferenceMethod)


def test_the_tags_tell_the_kinds_apart():
    assert tags(PIPISMC()).commands == FEEDFORWARD and isinstance(PIPISMC(), FeedforwardMethod)
    assert tags(ClosedLSTM()).commands == REFERENCE and not isinstance(ClosedLSTM(), FeedforwardMethod)


class Gain(PID):
    """A correct toy method: the PI loop alone (PID's fit and track), with two parameters."""

    name = "gain"
    display_name = "Gain"
    tiny_params: dict[str, Any] = {"gain": 2.0}

    def __init__(self, gain: float = 1.0, *, lead: int = 0) -> None:
        self.store_params(locals())


class Validates(Gain):
    def __init__(self, gain: float = 1.0, *, lead: int = 0) -> None:
        self.gain, self.lead = float(gain), lead


class NoFittedCheck(Gain):
    def track(self, plant, desired, *, allow_extrapolation=False):
        self.fitted_ = True
        return super().track(plant, desired)


class NoSupportsCheck(Gain):
    def track(self, plant, desired, *, allow_extrapolation=False):
        check_fitted(self, "fitted_")
        return plant.run(desired_signal(desired, plant)).with_signals(desired=desired["desired"])


class LosesTrack(Gain):
    def track(self, plant, desired, *, allow_extrapolation=False):
        run = super().track(plant, desired)
        return run.with_signals(actual=run["actual"] + 20.0)  # 20 um off a 5 um sine


class UnknownSource(Gain):
    fits_on = ("a_good_guess",)


class UnknownTiny(Gain):
    tiny_params = {"gian": 1.0}


class ClaimsFeedforward(Gain):
    commands = FEEDFORWARD


class ForgetsItIsFitted(Gain):
    def fit(self, source=None, *, progress=False):
        return PID().fit()


@pytest.mark.parametrize(
    ("cls", "expected"),
    [
        (Validates, "the constructor only stores its arguments"),
        (NoFittedCheck, "track before fit raises NotFittedError: it was accepted"),
        (NoSupportsCheck, "a plant lacking what it commands is refused with UnsupportedPlantError: it was accepted"),
        (LosesTrack, "score gives finite errors within twice the desired amplitude"),
        (UnknownSource, "declares its tags (commands, fits_on, display_name): raised TypeError"),
        (UnknownTiny, "set_params(**tiny_params): raised ConfigError"),
        (ClaimsFeedforward, "is a FeedforwardMethod exactly when it commands a feed-forward voltage"),
        (ForgetsItIsFitted, "fit returns the method itself, fitted"),
    ],
)
def test_a_method_breaking_the_contract_is_reported(cls, expected):
    with pytest.raises(MethodConformanceError, match="does not meet the method contract") as info:
        check_method(cls)
    assert expected in str(info.value)
    report = check_method(cls(), raise_on_failure=False)
    assert not report.ok and any(f.startswith(expected) for f in report.failures), str(report)
    assert "FAIL" in str(report)


def test_a_correct_toy_method_passes_and_is_checked_by_name_once_registered(monkeypatch):
    assert check_method(Gain).ok
    monkeypatch.setattr(Gain, "name", "toy_gain")
    monkeypatch.setitem(METHODS, "toy_gain", Gain)
    report = check_method("toy_gain")
    assert report.method == "toy_gain (Gain)" and report.ok
    assert "tiny_params are the parameters it is built with" in report.passed


def test_the_nested_settings_are_checked():
    report = check_method("closed_lstm")
    assert {"set_params resolves features.past", "set_params refuses train.no_such_field"} <= set(report.passed)


def test_an_unknown_name_is_a_config_error():
    with pytest.raises(ConfigError, match="unknown tracking method 'no_such_method'"):
        check_method("no_such_method")


def test_the_method_is_fitted_and_tracked_on_the_plant_given():
    report = check_method("pid", plant=TwinPlant().with_feedback("open"), raise_on_failure=False)
    assert any(f.startswith("track and score: raised UnsupportedPlantError") for f in report.failures), str(report)
