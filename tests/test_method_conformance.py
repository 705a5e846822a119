"""Every registered tracking method passes one conformance suite (like scikit-learn's check_estimator).

For each name in METHODS: construct with defaults, get_params / set_params /
clone, refuse track before fit, fit on a tiny twin source, track and score,
and refuse a plant that lacks what the method commands before playing
anything on it. A method registered without an entry in ``TINY`` fails here:
add its tiny settings (parameters, a source built from a twin, track options).
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest

from piezotrack.deploy.rig import RigPlant
from piezotrack.errors import ConfigError, NotFittedError
from piezotrack.estimator import Estimator
from piezotrack.learn.features import FeatureSpec
from piezotrack.learn.training import TrainConfig
from piezotrack.methods import (
    METHODS,
    FeedforwardMethod,
    TrackingMethod,
    Trials,
    UnsupportedPlantError,
    load_methods,
    make,
    score,
)
from piezotrack.plant import FEEDFORWARD, REFERENCE, PlantLimits
from piezotrack.trajectories.excitation import excitation_references, record
from piezotrack.trajectory import Trajectory
from piezotrack.twin import TwinPlant

DT = 1e-4
load_methods()


def _desired() -> Trajectory:
    t = np.arange(3000) * DT
    return Trajectory(DT, {"desired": 30 + 5 * np.sin(2 * np.pi * 5 * t - np.pi / 2)}, name="conformance")


def _twin() -> TwinPlant:
    plant = TwinPlant()
    plant.reset(seed=5)
    return plant


def _closed_loop_recordings() -> list[Trajectory]:
    return record(_twin(), excitation_references(4, 0.6, 1 / DT, seed=2, velocity_um_s=600.0))


_TINY_NET = dict(
    hidden=8,
    layers=1,
    features=FeatureSpec("pos+vel", 2, 2, 10),
    train=TrainConfig(epochs=1, seq_len=40, burn_in=5, batch_size=8, seed=0, threads=1),
)


@dataclass(frozen=True)
class Tiny:
    """A method's tiny settings: parameters, its fit source (built from a twin), fit and track options."""

    params: dict[str, Any] = field(default_factory=dict)
    source: Callable[[], Any] = _twin
    fit_options: dict[str, Any] = field(default_factory=dict)
    track_options: dict[str, Any] = field(default_factory=dict)


TINY: dict[str, Tiny] = {
    "pid": Tiny(),
    "ilc": Tiny({"trials": 2}, lambda: Trials(_twin(), _desired())),
    "rbf_ilc": Tiny({"trials": 2}, lambda: Trials(_twin(), _desired())),
    "pi_pismc": Tiny({"identification_hz": 2.0, "identification_cycles": 3, "skip_s": 0.5, "seed": 3}),
    "closed_lstm": Tiny(_TINY_NET, _closed_loop_recordings, {"progress": False}, {"allow_extrapolation": True}),
    "open_lstm": Tiny(
        {**_TINY_NET, "count": 2, "duration_s": 0.6, "slew_V_s": 800.0, "seed": 3},
        _twin,
        {"progress": False},
        {"allow_extrapolation": True},
    ),
}

NAMES = sorted(METHODS)


class CountingRig(RigPlant):
    """A rig that records whether anything was played; feedback and feed-forward as declared."""

    def __init__(self, *, feedback: str = "pi", feedforward: bool = False) -> None:
        super().__init__(DT, PlantLimits(), feedback=feedback)
        self.accepts_feedforward = feedforward
        self.played = 0

    def play(self, reference, **inputs):
        self.played += 1
        return reference.copy()


@pytest.fixture(scope="module")
def fitted() -> dict[str, Any]:
    """Each method fitted once on its tiny source (shared by the tests below)."""
    out = {}
    for name in NAMES:
        tiny = TINY[name]
        method = METHODS[name](**tiny.params)
        out[name] = (method, method.fit(tiny.source(), **tiny.fit_options))
    return out


def test_every_registered_method_has_tiny_settings():
    assert {"pid", "ilc", "rbf_ilc", "pi_pismc", "closed_lstm", "open_lstm"} <= set(METHODS)
    assert set(METHODS) <= set(TINY), f"add tiny settings for {sorted(set(METHODS) - set(TINY))}"


@pytest.mark.parametrize("name", NAMES)
def test_constructs_with_defaults_and_declares_what_it_commands(name):
    cls = METHODS[name]
    method = cls()
    assert isinstance(method, TrackingMethod) and isinstance(method, Estimator)
    assert method.name == name and cls.commands in (REFERENCE, FEEDFORWARD)
    assert isinstance(method, FeedforwardMethod) == (cls.commands == FEEDFORWARD)
    assert not method.is_fitted()
    assert make(name, **TINY[name].params).get_params() == cls(**TINY[name].params).get_params()


@pytest.mark.parametrize("name", NAMES)
def test_get_params_are_the_constructor_arguments(name):
    cls = METHODS[name]
    signature = inspect.signature(cls).parameters
    params = cls().get_params()
    assert list(params) == list(signature)
    assert all(params[k] == p.default for k, p in signature.items())
    tuned = cls(**TINY[name].params).get_params()
    assert all(tuned[k] == v for k, v in TINY[name].params.items())
    with pytest.raises(ConfigError, match=f"{cls.__name__} has no parameter 'no_such_setting'"):
        cls().set_params(no_such_setting=1)


@pytest.mark.parametrize("name", NAMES)
def test_clone_has_equal_params_and_is_independent(name, fitted):
    method, _ = fitted[name]
    copy = method.clone()
    assert copy is not method and type(copy) is type(method)
    assert copy.get_params() == method.get_params()
    assert method.is_fitted() and not copy.is_fitted()
    for key, value in copy.get_params().items():  # no shared mutable parameter
        if isinstance(value, (list, dict, np.ndarray)) or hasattr(value, "__dict__"):
            assert value is not method.get_params()[key], key
    if copy.get_params():
        key = next(iter(copy.get_params()))
        copy.set_params(**{key: "changed"})
        assert method.get_params()[key] != "changed"


@pytest.mark.parametrize("name", NAMES)
def test_track_before_fit_is_refused(name):
    with pytest.raises(NotFittedError, match="fit") as info:
        METHODS[name](**TINY[name].params).track(_twin(), _desired(), **TINY[name].track_options)
    assert isinstance(info.value, ValueError)  # catchable without importing piezotrack


@pytest.mark.parametrize("name", NAMES)
def test_fit_returns_the_method_and_it_tracks(name, fitted):
    method, result = fitted[name]
    assert result is method and method.is_fitted()
    run, errors = score(method, _twin(), _desired(), skip_s=0.05, **TINY[name].track_options)
    assert run.n == _desired().n
    np.testing.assert_array_equal(run["desired"], _desired()["desired"])
    assert np.isfinite(errors.erms_um) and errors.erms_um < 10.0  # a 5 um sine stays within reach


@pytest.mark.parametrize("name", NAMES)
def test_a_plant_lacking_what_the_method_needs_is_refused_before_it_runs(name, fitted):
    method, _ = fitted[name]
    if type(method).commands == REFERENCE:
        plant = CountingRig(feedback="open", feedforward=True)  # no closed loop to give a reference to
        needs = "rewrites the reference of a closed loop"
    else:
        plant = CountingRig(feedback="pi", feedforward=False)  # no feed-forward input
        needs = "adds a feed-forward voltage and needs the input 'feedforward_V'"
    with pytest.raises(UnsupportedPlantError, match=needs) as info:
        method.track(plant, _desired(), **TINY[name].track_options)
    assert "CountingRig declares inputs" in str(info.value)
    assert plant.played == 0


@pytest.mark.parametrize("name", NAMES)
def test_a_rig_declaring_what_the_method_needs_runs_it(name, fitted):
    method, _ = fitted[name]
    cls = type(method)
    laws = cls.needs_feedback or ("pi",)
    rig = CountingRig(feedback=laws[0], feedforward=cls.commands == FEEDFORWARD)
    run = method.track(rig, _desired(), **TINY[name].track_options)
    assert rig.played == 1 and run.n == _desired().n
    assert ("feedforward" in run) == (cls.commands == FEEDFORWARD)


@pytest.mark.parametrize("name", NAMES)
def test_the_constructor_only_stores_its_arguments(name):
    cls = METHODS[name]
    params = inspect.signature(cls).parameters
    odd = cls(**{key: "nonsense" for key in params})  # no validation in the constructor: fit complains
    assert all(getattr(odd, key) == "nonsense" for key in params)
    assert not odd.is_fitted()
