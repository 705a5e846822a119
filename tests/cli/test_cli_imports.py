"""Commands import only what they use: the light ones start without torch (and numba)."""

import json
import subprocess
import sys

import numpy as np
import pytest

from piezotrack.io import write_trajectories
from piezotrack.trajectory import Trajectory


def loaded_after(argv, preload=""):
    """Run ``piezotrack ARGV`` in a fresh interpreter; (exit code, heavy modules it loaded)."""
    code = (
        f"import json, sys{', ' + preload if preload else ''}\n"
        "from piezotrack.cli import main\n"
        "try:\n"
        f"    rc = main({argv!r})\n"
        "except SystemExit as exc:\n"
        "    rc = exc.code\n"
        "heavy = ['torch', 'numba', 'scipy', 'onnx', 'onnxruntime', 'h5py', 'matplotlib']\n"
        "sys.stdout.write('\\n' + json.dumps([rc, [m for m in heavy if m in sys.modules]]))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    rc, loaded = json.loads(out.splitlines()[-1])
    return rc, set(loaded)


@pytest.fixture
def run_file(tmp_path):
    t = np.arange(200) * 1e-3
    desired = 30 + 30 * np.sin(2 * np.pi * 5 * t)
    path = tmp_path / "run.csv"
    write_trajectories(path, [Trajectory(1e-3, {"desired": desired, "actual": desired + 0.1})])
    return str(path)


def test_plant_show_imports_neither_torch_nor_numba():
    rc, loaded = loaded_after(["plant", "show"])
    assert rc == 0
    assert loaded.isdisjoint({"torch", "numba", "scipy"}), loaded


def test_simulate_help_does_not_import_torch():
    rc, loaded = loaded_after(["simulate", "--help"])
    assert rc == 0
    assert "torch" not in loaded and "numba" not in loaded, loaded


def test_evaluate_does_not_import_torch(run_file):
    rc, loaded = loaded_after(["evaluate", "--desired", run_file, "--actual", run_file])
    assert rc == 0
    assert "torch" not in loaded, loaded


def test_the_probe_sees_torch_when_it_is_loaded():
    """The checks above can fail: the probe reports torch once something imported it."""
    rc, loaded = loaded_after(["plant", "show"], preload="torch")
    assert rc == 0
    assert "torch" in loaded
