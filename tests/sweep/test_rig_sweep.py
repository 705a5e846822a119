"""A sweep runs on a rig, not only on the twin: a RigPlant written in under 30 lines."""

from __future__ import annotations

import math

import numpy as np

from piezotrack.deploy.rig import RigPlant
from piezotrack.plant import PlantLimits
from piezotrack.sweep.spec import parse_spec
from piezotrack.sweep.trial import run_trials


class LagRig(RigPlant):
    """A stand-in rig: a discrete first-order loop (30 Hz bandwidth) with a little sensor noise."""

    noise_rms_um = 0.01

    def __init__(self) -> None:
        super().__init__(1e-3, PlantLimits(stroke_um=(0.0, 20.0), velocity_um_s=2000.0, acceleration_um_s2=1e6))
        self.rng = np.random.default_rng(0)

    def reset(self, seed=None) -> None:
        self.rng = np.random.default_rng(seed)

    def play(self, reference):
        a = math.exp(-2 * math.pi * 30.0 * self.dt)
        y = np.empty_like(reference)
        x = reference[0]
        for k, r in enumerate(reference):
            x = a * x + (1 - a) * r
            y[k] = x
        return y + self.noise_rms_um * self.rng.standard_normal(y.size)


SPEC = {
    "plants": ["reference"],
    "seeds": [0],
    "excitation": {"count": 4, "duration_s": 1.0},
    "methods": [
        {"name": "pid"},
        {"name": "ilc", "params": {"trials": 3, "lead_samples": 2, "q_cutoff_hz": 100.0}},
        {"name": "closed_lstm", "params": {"hidden": 8, "layers": 1, "train.epochs": 2, "timing.past_ms": 8.0}},
    ],
    "trajectories": {"sines": [5.0, 30.0], "periods": 2},
}


def test_a_sweep_runs_every_method_on_a_rig_plant():
    rig = LagRig()
    results = run_trials(parse_spec(SPEC).trials(), rig)
    assert [r["status"] for r in results] == ["ok"] * 3, [r.get("error") for r in results]
    rows = {(r["method"], r["trajectory"]): r for res in results for r in res["rows"]}
    assert len(rows) == 6
    for row in rows.values():
        assert math.isfinite(row["erms_um"]) and row["erms_um"] > 0
        assert math.isnan(row["true_erms_um"])  # a rig measures; it has no true position
        assert row["noise_rms_um"] == rig.noise_rms_um
    # the sines are scaled to the rig's own envelope (0..20 um stroke), and ILC beats the lagging loop
    for w in ("sine 5 rad/s", "sine 30 rad/s"):
        assert rows["ilc", w]["erms_um"] < 0.5 * rows["pid", w]["erms_um"]
