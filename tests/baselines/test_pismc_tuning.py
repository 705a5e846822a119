"""PI-PISMC's gains tuned on a plant (piezotrack.baselines.pismc_tuning), at a tiny size."""

from __future__ import annotations

import numpy as np
import pytest

from piezotrack.analysis.metrics import tracking_errors
from piezotrack.baselines.pismc import PIPISMC
from piezotrack.baselines.pismc_tuning import (
    GAINS,
    REFUSED_LOSS,
    best_tuning,
    tracking_loss,
    tune_pismc_gains,
    tune_pismc_gains_from,
    tuning_multisine,
    tuning_references,
)
from piezotrack.methods.contract import UnsupportedPlantError
from piezotrack.twin import TwinPlant

#: A detuned start: almost no sliding-mode term (K small, phi wide).
DETUNED = (300.0, 0.5, 50.0)
SKIP_S = 0.1


@pytest.fixture(scope="module")
def identified() -> PIPISMC:
    """PI-PISMC identified on the reference twin with a short drive (two 1 Hz cycles)."""
    return PIPISMC(identification_cycles=2, seed=0).fit(TwinPlant())


def erms_at(gains: dict[str, float], identified: PIPISMC, desired) -> float:
    """The rms erms of a fresh PI-PISMC at ``gains`` (the identified model), computed here, not by the module."""
    method = PIPISMC(identification_cycles=2, seed=0, **gains)
    method.model_ = identified.model_
    squares = []
    for d in desired:
        run = method.track(TwinPlant(), d)
        squares.append(tracking_errors(d["desired"], run["actual"], dt=d.dt, skip_s=SKIP_S).erms_um ** 2)
    return float(np.sqrt(np.mean(squares)))


def test_tuning_beats_the_starting_gains(identified, short_desired, other_desired):
    desired = [short_desired, other_desired]
    found = tune_pismc_gains(TwinPlant(), desired, start=DETUNED, evals=25, skip_s=SKIP_S, method=identified)
    assert set(found.gains) == set(GAINS) and all(v > 0 for v in found.gains.values())
    assert found.start == dict(zip(GAINS, DETUNED, strict=True))
    assert 1 < found.evaluations <= 25
    before, after = erms_at(found.start, identified, desired), erms_at(found.gains, identified, desired)
    assert found.start_erms_um == pytest.approx(before, rel=1e-9)
    assert found.erms_um == pytest.approx(after, rel=1e-9)  # the figure is the gains' own, run again
    assert after < 0.95 * before, (before, after, found.gains)
    # the method given is copied, not changed
    assert [getattr(identified, g) for g in GAINS] == [getattr(PIPISMC(), g) for g in GAINS]


def test_the_default_start_is_the_methods_gains(identified, short_desired):
    found = tune_pismc_gains(TwinPlant(), [short_desired], evals=1, skip_s=SKIP_S, method=identified)
    assert found.start == {g: getattr(PIPISMC(), g) for g in GAINS}
    assert found.start_erms_um == pytest.approx(tracking_loss(identified, TwinPlant(), [short_desired], skip_s=SKIP_S))


def test_several_starts_and_the_best(identified, short_desired):
    starts = [DETUNED, (3000.0, 5.0, 20.0)]
    found = tune_pismc_gains_from(TwinPlant(), [short_desired], starts, method=identified, evals=6, skip_s=SKIP_S)
    assert [t.start for t in found] == [dict(zip(GAINS, s, strict=True)) for s in starts]
    assert best_tuning(found).erms_um == min(t.erms_um for t in found)


def test_gains_the_plant_refuses_score_the_refused_loss(identified, short_desired):
    chattering = PIPISMC(smc_gain_V=1000.0, smc_boundary_um=1e-3, seed=0)
    chattering.model_ = identified.model_
    assert tracking_loss(chattering, TwinPlant(), [short_desired]) == REFUSED_LOSS


class FixedPlant:
    """A plant that cannot rebuild itself with other gains (no ``with_feedback``)."""

    def __init__(self) -> None:
        self._twin = TwinPlant()
        self.dt, self.limits, self.inputs, self.feedback = (
            self._twin.dt,
            self._twin.limits,
            self._twin.inputs,
            "pismc",
        )

    def reset(self, seed=None):
        self._twin.reset(seed)

    def run(self, reference, **inputs):
        return self._twin.run(reference, **inputs)

    def run_batch(self, references, **inputs):
        return self._twin.run_batch(references, **inputs)


def test_a_plant_that_cannot_change_its_gains_is_refused(identified, short_desired):
    with pytest.raises(UnsupportedPlantError, match="with_feedback"):
        tune_pismc_gains(FixedPlant(), [short_desired], method=identified)
    with pytest.raises(ValueError, match="tuning trajectory"):
        tune_pismc_gains(TwinPlant(), [], method=identified)
    with pytest.raises(ValueError, match="positive gains"):
        tune_pismc_gains(TwinPlant(), [short_desired], start=(1.0, -1.0, 1.0), method=identified)


def test_tuning_trajectories_are_on_the_plants_range_and_no_sine():
    plant = TwinPlant()
    refs = tuning_references(plant, count=2, duration_s=0.5)
    assert [r.n for r in refs] == [5000, 5000] and all(r.dt == plant.dt for r in refs)
    lo, hi = plant.limits.stroke_um
    for r in refs:
        y = r["desired"]
        assert lo <= y.min() and y.max() <= hi and np.ptp(y) > 5
        assert np.max(np.abs(np.diff(y))) / plant.dt <= plant.limits.velocity_um_s * (1 + 1e-9)
    assert not np.allclose(refs[0]["desired"], refs[1]["desired"])
    multisine = tuning_multisine(plant, duration_s=0.5)
    assert multisine.n == 5000 and 5 <= multisine["desired"].min() and multisine["desired"].max() <= 55
