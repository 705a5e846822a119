"""The parameter handling every method inherits, and the model cache's key built on it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from piezotrack.errors import ConfigError
from piezotrack.estimator import Estimator, json_params


@dataclasses.dataclass(frozen=True)
class Settings:
    epochs: int = 2


class Toy(Estimator):
    def __init__(self, gain=1.0, *, window=(1, 2), settings=None, weights=None):
        self.gain = gain
        self.window = window
        self.settings = settings
        self.weights = weights

    def fit(self, source=None):
        self.coef_ = 2.0
        return self


def test_params_come_from_the_signature():
    toy = Toy(3.0, settings=Settings())
    assert toy.get_params() == {"gain": 3.0, "window": (1, 2), "settings": Settings(), "weights": None}
    assert json_params(toy) == {"gain": 3.0, "window": [1, 2], "settings": {"epochs": 2}, "weights": None}
    assert repr(toy) == "Toy(gain=3.0, settings=Settings(epochs=2))"


def test_set_params_refuses_an_unknown_name_and_names_the_known_ones():
    toy = Toy()
    assert toy.set_params(gain=5.0) is toy and toy.gain == 5.0
    expected = "Toy has no parameter 'gian'; its parameters are gain, window, settings, weights"
    with pytest.raises(ConfigError, match=expected):
        toy.set_params(gian=1.0)


def test_clone_is_unfitted_with_copied_params():
    toy = Toy(weights=[1.0, 2.0]).fit()
    copy = toy.clone()
    assert toy.is_fitted() and not copy.is_fitted()
    assert copy.get_params() == toy.get_params()
    copy.weights.append(3.0)
    assert toy.weights == [1.0, 2.0]


def test_the_model_cache_key_follows_the_params(tmp_path):
    from piezotrack.experiments.model_cache import ModelCache
    from piezotrack.learn.closed_lstm import ClosedLSTM
    from piezotrack.learn.training import TrainConfig
    from piezotrack.twin import PlantConfig

    cache = ModelCache(tmp_path, PlantConfig())
    est = ClosedLSTM(train=TrainConfig(epochs=3))
    key = cache.key(est, {"n": np.int64(3)})
    assert cache.key(est.clone(), {"n": 3}) == key
    assert cache.key(est.clone().set_params(hidden=32), {"n": 3}) != key
    assert cache.key(ClosedLSTM(train=TrainConfig(epochs=4)), {"n": 3}) != key
