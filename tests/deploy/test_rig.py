"""The rig base class and the plant conformance checker."""

from __future__ import annotations

import numpy as np
import pytest

from piezotrack.checks import PlantConformanceError, check_plant
from piezotrack.deploy.rig import RigPlant
from piezotrack.errors import DataError
from piezotrack.plant import PlantLimits, as_reference_array
from piezotrack.trajectory import Trajectory
from piezotrack.twin import TwinPlant


def test_the_twin_meets_the_contract():
    report = check_plant(TwinPlant(), n=500)
    assert report.ok and not report.skipped
    assert len(report.passed) >= 20
    assert "run_batch equals run one by one" in report.passed


class LagPlant:
    """A first-order lag with seeded noise; ``broken`` switches one contract rule off."""

    def __init__(self, broken: str = "") -> None:
        self.broken = broken
        self.reset(0)

    @property
    def inputs(self):
        return frozenset({"reference", "feedforward_V"} if self.broken == "claims-feedforward" else {"reference"})

    @property
    def feedback(self):
        return "magic" if self.broken == "feedback" else "pi"

    @property
    def dt(self):
        return -1e-4 if self.broken == "dt" else 1e-4

    @property
    def limits(self):
        if self.broken == "limits":
            return PlantLimits(stroke_um=(60.0, 0.0))
        return PlantLimits()

    def reset(self, seed=None):
        self.seed, self.runs = seed, 0

    def _rng(self):
        if self.broken == "reproducible":
            return np.random.default_rng()
        return np.random.default_rng([self.seed or 0, self.runs])

    def run(self, reference, **inputs):
        if inputs and self.broken not in ("ignores-feedforward", "claims-feedforward"):
            raise DataError(f"LagPlant takes no {sorted(inputs)}")
        if inputs and self.broken == "claims-feedforward":
            raise DataError("declared, but refused")
        if self.broken == "validation":
            ref = np.asarray(reference["reference"] if isinstance(reference, Trajectory) else reference, float).ravel()
        elif self.broken == "error-type" and np.ndim(reference) == 2:
            raise TypeError("2-D")
        else:
            ref = as_reference_array(reference, self.limits, 1e-4)
        actual = np.empty_like(ref)
        y = ref[0] if ref.size else 0.0
        for k, r in enumerate(ref):
            y += 0.3 * (r - y)
            actual[k] = y
        actual = actual + 1e-3 * self._rng().standard_normal(ref.size)
        self.runs += 1
        if self.broken == "length":
            actual = actual[:-1]
            ref = ref[:-1]
        if self.broken == "mutates":
            reference[...] = 0.0
        return Trajectory(1e-4, {"reference": ref, "actual": actual})

    def run_batch(self, references, **inputs):
        out = [self.run(r) for r in np.asarray(references, float)]
        if self.broken == "batch":
            out = [t.with_signals(actual=t["actual"] + 1.0) for t in out]
        return out


def test_a_correct_simple_plant_passes():
    assert check_plant(LagPlant(), n=300).ok


@pytest.mark.parametrize(
    ("broken", "expected"),
    [
        ("dt", "dt is a finite positive number"),
        ("limits", "stroke_um is finite with min < max"),
        ("reproducible", "reset(seed) makes run repeat exactly"),
        ("batch", "run_batch equals run one by one"),
        ("length", "one sample per reference sample"),
        ("mutates", "run does not modify its input"),
        ("validation", "run rejects a NaN sample"),
        ("error-type", "run rejects a 2-D array: raised TypeError"),
        ("feedback", "feedback is one of pi, pismc, open, other: got 'magic'"),
        ("ignores-feedforward", "run rejects feedforward_V (not declared in inputs): it was accepted"),
        ("claims-feedforward", "run(reference, feedforward_V=...) (declared in inputs): raised DataError"),
    ],
)
def test_a_broken_plant_is_reported(broken, expected):
    with pytest.raises(PlantConformanceError) as info:
        check_plant(LagPlant(broken), n=300)
    assert expected in str(info.value)
    report = check_plant(LagPlant(broken), n=300, raise_on_failure=False)
    assert not report.ok
    assert any(f.startswith(expected) or expected in f for f in report.failures)
    assert "FAIL" in str(report)


def test_an_object_that_is_no_plant_is_reported():
    with pytest.raises(PlantConformanceError, match="missing inputs, feedback, run, run_batch"):
        check_plant(type("NoPlant", (), {"dt": 1e-4, "limits": PlantLimits(), "reset": lambda self, seed=None: None})())


class MyRig(RigPlant):
    """What a user writes: a few lines around the hardware call."""

    def __init__(self, gain: float = 1.0, shape_bug: bool = False):
        super().__init__(dt=1e-4, limits=PlantLimits(stroke_um=(0.0, 60.0), velocity_um_s=5000.0))
        self.gain, self.shape_bug, self.played = gain, shape_bug, []

    def play(self, reference):
        self.played.append(reference)
        if self.shape_bug:
            return reference[:-1]
        return {"actual": self.gain * reference, "voltage": reference / 10}


def test_a_rig_subclass_is_a_plant_and_passes_the_checker():
    rig = MyRig()
    report = check_plant(rig, n=400)
    assert report.ok
    assert any("reproducible = False" in s for s in report.skipped)
    run = rig.run(np.full(50, 30.0))
    assert sorted(run.signals) == ["actual", "reference", "voltage"]
    assert run.name.startswith("rig")


def test_the_rig_refuses_before_playing():
    rig = MyRig()
    with pytest.raises(DataError, match="velocity"):
        rig.run(np.r_[np.full(10, 10.0), np.full(10, 20.0)])
    with pytest.raises(DataError, match="outside the stroke"):
        rig.run(np.full(10, 70.0))
    with pytest.raises(DataError, match="takes no inputs beside the reference, got feedforward_V.*accepts_feedforward"):
        rig.run(np.full(10, 30.0), feedforward_V=np.zeros(10))
    assert rig.played == []


class FeedforwardRig(MyRig):
    """A rig whose driver adds a voltage to its controller output."""

    accepts_feedforward = True

    def play(self, reference, feedforward_V=None):
        self.played.append((reference, feedforward_V))
        ff = np.zeros_like(reference) if feedforward_V is None else feedforward_V
        return {"actual": self.gain * reference + 0.01 * ff}


def test_the_rig_declares_its_inputs_and_feedback():
    assert MyRig().inputs == {"reference"} and MyRig().feedback == "pi"
    rig = FeedforwardRig()
    assert rig.inputs == {"reference", "feedforward_V"}
    assert check_plant(rig, n=400).ok
    run = rig.run(np.full(10, 30.0), feedforward_V=np.full(10, 2.0))
    np.testing.assert_allclose(run["actual"], 30.02)
    np.testing.assert_array_equal(run["feedforward"], 2.0)
    batch = rig.run_batch(np.full((2, 10), 30.0), feedforward_V=np.stack([np.zeros(10), np.ones(10)]))
    np.testing.assert_allclose([b["actual"][0] for b in batch], [30.0, 30.01])
    with pytest.raises(DataError, match="feedforward_V must be 10 finite samples"):
        rig.run(np.full(10, 30.0), feedforward_V=np.full(9, 2.0))
    assert RigPlant(1e-4, PlantLimits(), feedback="open").feedback == "open"


def test_the_twin_declares_its_inputs_and_feedback():
    twin = TwinPlant()
    assert twin.feedback == "pi" and {"reference", "feedforward_V"} <= twin.inputs
    open_loop = twin.with_feedback("open")
    assert open_loop.feedback == "open" and "reference" not in open_loop.inputs
    assert check_plant(open_loop, n=300).ok


def test_a_wrong_measurement_shape_is_an_error():
    with pytest.raises(DataError, match="expected"):
        MyRig(shape_bug=True).run(np.full(10, 30.0))


def test_play_must_be_implemented():
    rig = RigPlant(1e-4, PlantLimits())
    with pytest.raises(NotImplementedError, match="play"):
        rig.run(np.full(5, 30.0))
