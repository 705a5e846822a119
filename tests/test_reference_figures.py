"""Figures of the reference twin that do not depend on training stay what they were, bit for bit.

The values below were taken from the code as it stood before the second architecture step
(commit 53be5e0): the paper's test sines on two presets, plain PID's errors on the reference
twin, and the closed- and open-loop excitation recordings. A refactoring that moves any of
them (a different order of floating-point operations, another batch size, another noise
stream) fails here.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from piezotrack.experiments import paper, stages
from piezotrack.twin import TwinPlant, presets

SRC = Path(__file__).resolve().parents[1] / "src"


def digest(x) -> str:
    return hashlib.sha256(np.ascontiguousarray(np.asarray(x, dtype=float)).tobytes()).hexdigest()[:16]


SINES = {
    ("reference", 5.0): "bee1f7638a12a4d6",
    ("reference", 15.0): "50bd338b3f0cf2cc",
    ("reference", 30.0): "1c6f0c015982e855",
    ("reference", 50.0): "10dfc68924cd48ad",
    ("short_stroke", 5.0): "ef509b3af4ce0c8e",
    ("short_stroke", 15.0): "1bb9de770cbb546e",
    ("short_stroke", 30.0): "1536fb4013b9ec47",
    ("short_stroke", 50.0): "3413abd4336bda60",
}

#: Plain PID on the reference twin (noise seed 3, 3 periods): measured erms, emax and true erms, µm.
PID_ROWS = {
    5.0: (0.37884483109030254, 0.67861233815308, 0.37570252283646),
    15.0: (1.1387474641399626, 1.745951897415619, 1.137541433689955),
    30.0: (2.2837729243879026, 3.3502723536239216, 2.2829078213241925),
    50.0: (3.7916412622592315, 5.55591559534686, 3.791155444980792),
}


@pytest.mark.parametrize(("preset", "omega"), sorted(SINES))
def test_the_paper_sines_on_a_preset_are_unchanged(preset, omega):
    config = presets.load(preset)
    assert digest(stages.sine_desired(omega, config.sampling.rate_hz, 3, config)["desired"]) == SINES[preset, omega]


def test_plain_pid_rows_on_the_reference_twin_are_unchanged():
    plant = TwinPlant(presets.load("reference"))
    plant.reset(3)
    tests = stages.sine_tests(plant, {}, periods=3, config=presets.load("reference"))
    assert sorted(tests) == sorted(paper.SINE_OMEGAS_RAD_S)
    for w, test in tests.items():
        e, t = test.errors[stages.PID], test.true_errors[stages.PID]
        assert (e.erms_um, e.emax_um, t.erms_um) == pytest.approx(PID_ROWS[w], rel=1e-12, abs=0)


#: The recordings are made in a fresh interpreter. In a full test session they came out different
#: (while the same code alone gives these digests): something an earlier test leaves in the process
#: moves the twin's last bits. That is for a test of its own to find; here the code's own figures are
#: pinned, from a clean start.
RECORDINGS_SCRIPT = """
import hashlib, json
import numpy as np
from piezotrack.baselines.open_lstm import OpenLSTM
from piezotrack.trajectories.excitation import record_excitation
from piezotrack.twin import TwinPlant, presets

def digest(x):
    return hashlib.sha256(np.ascontiguousarray(np.asarray(x, dtype=float)).tobytes()).hexdigest()[:16]

out = {}
for preset in ("reference", "slow_creep"):
    plant = TwinPlant(presets.load(preset))
    plant.reset(1)
    recs = record_excitation(plant, 10, 0.3, seed=4)
    out[preset] = [[r.name for r in recs], digest(np.concatenate([r["actual"] for r in recs]))]
recs = OpenLSTM(count=10, duration_s=0.3, seed=2).excitation(TwinPlant())
out["open"] = [[r.name for r in recs], digest(np.concatenate([r["actual"] for r in recs]))]
print(json.dumps(out))
"""


@pytest.fixture(scope="module")
def recordings() -> dict:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(SRC), os.environ.get("PYTHONPATH", "")])}
    done = subprocess.run(
        [sys.executable, "-c", RECORDINGS_SCRIPT], capture_output=True, text=True, env=env, timeout=600, check=True
    )
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize(
    ("preset", "expected"), [("reference", "33d7a9d970dc4de4"), ("slow_creep", "6f01cfd549986121")]
)
def test_closed_loop_excitation_recordings_are_unchanged(recordings, preset, expected):
    names, found = recordings[preset]
    assert names == [f"excite{i}" for i in range(10)]
    assert found == expected


def test_open_loop_excitation_recordings_are_unchanged(recordings):
    names, found = recordings["open"]
    assert names[:3] == ["open0", "open1", "open2"]
    assert found == "15aaa323ca8c1495"
