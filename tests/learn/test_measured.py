"""Glitches in measured data are found by sample and repaired; sensor noise is not a glitch."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from piezotrack.learn.features import FeatureSpec
from piezotrack.learn.measured import find_glitches, repair_glitches
from piezotrack.learn.training import training_pairs
from piezotrack.trajectories.excitation import excitation_references, record
from piezotrack.twin import TwinPlant


@pytest.fixture(scope="module")
def recordings():
    plant = TwinPlant()
    plant.reset(4)
    return record(plant, excitation_references(3, 1.0, 1 / plant.dt, seed=4))


def test_twin_noise_and_fast_motion_are_not_glitches(recordings):
    for rec in recordings:
        for name in ("actual", "true", "reference"):
            assert find_glitches(rec[name]).size == 0, (rec.name, name)


def test_glitches_are_found_where_they_are_and_repaired(recordings):
    y = recordings[0]["actual"].copy()
    y[4321] += 2.5
    y[7000] -= 40.0
    assert find_glitches(y).tolist() == [4321, 7000]
    fixed, where = repair_glitches(y)
    clean = recordings[0]["actual"]
    assert where.tolist() == [4321, 7000]
    assert abs(fixed[4321] - clean[4321]) < 0.3 and abs(fixed[7000] - clean[7000]) < 0.3
    untouched = np.setdiff1d(np.arange(y.size), where)
    assert np.array_equal(fixed[untouched], y[untouched])


def test_training_reports_a_glitch_by_sample(recordings, caplog):
    rec = recordings[0]
    bad = rec.with_signals(actual=np.where(np.arange(rec.n) == 5555, rec["actual"] + 30.0, rec["actual"]))
    spec = FeatureSpec("pos+vel", 4, 4, 10)
    with caplog.at_level(logging.WARNING, logger="piezotrack.learn.training"):
        ((x_bad, _),) = training_pairs([bad], spec, 250.0)
    assert "sample 5555" in caplog.text and "glitch" in caplog.text
    ((x_clean, _),) = training_pairs([rec], spec, 250.0)
    assert np.max(np.abs(x_bad - x_clean)[:, :9]) < 0.5  # positions: the 30 um spike did not reach the features
