"""Run a few hundred bad inputs through the ``piezotrack`` command line and count what happens.

Every probe is a command line with a bad file, model, argument, plant or path
(and a few good ones beside them), and what a careful tool must do with it:

* ``refuse``: exit with a one-line error (code 2 from a library error, or
  argparse's usage error) and write nothing in place of the output;
* ``accept``: exit 0, and the output passes a check (finite, inside the
  stroke, the right columns).

It prints, per cause of issue 9 and overall, how many probes behaved well,
how many ended in a **traceback** (an exception escaping ``main``) and how
many gave a **silent wrong result** (exit 0 where a refusal was due, or an
output that fails its check). The commands run in this process
(``piezotrack.cli.main``), so a few hundred probes take about a minute.

    python tests/hardening/probe_cli.py            # all probes
    python tests/hardening/probe_cli.py --list     # names only
    python tests/hardening/probe_cli.py --verbose  # every probe's outcome and message
    python tests/hardening/probe_cli.py --only 24  # the probes of one cause (tests/hardening/test_probe_cli.py)

Exit status 1 if any probe gave a traceback or a silent wrong result.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import io
import json
import logging
import os
import resource
import signal
import sys
import tempfile
import time
import traceback
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

from piezotrack.cli import main as cli_main
from piezotrack.io import read_trajectories, write_trajectories
from piezotrack.trajectory import Trajectory

DT = 1e-4
#: A probe still running after this long counts as a hang, s.
PROBE_TIMEOUT_S = 120
#: Address-space cap of this process, so a probe that asks for tens of GiB fails instead of swapping, bytes.
MEMORY_CAP = 16 * 2**30


#: Verdicts that make the run fail.
FAILING = ("traceback", "silent wrong", "hang", "file lost", "unclear")


class ProbeTimeout(Exception):
    pass


def _alarm(signum, frame):
    raise ProbeTimeout(f"still running after {PROBE_TIMEOUT_S} s")


#: A refusal longer than this is no one-line message, characters.
MAX_MESSAGE = 1000


@dataclasses.dataclass
class Probe:
    cause: str
    name: str
    argv: list[str]
    expect: str  # "refuse", "accept" or "either" (a correct result or a clear refusal)
    check: Callable[[], str | None] | None = None  # on exit 0: None if the output is right, else why not
    must_not_change: list[Path] = dataclasses.field(default_factory=list)
    #: A refusal must say this (e.g. the trajectory or the key it is about); else it is "unclear".
    message_has: str | None = None
    #: Entered around the command (e.g. hiding an optional module).
    context: Callable[[], contextlib.AbstractContextManager] | None = None
    #: Files the command must not leave behind (e.g. nothing written on a refusal).
    must_not_exist: list[Path] = dataclasses.field(default_factory=list)


@dataclasses.dataclass
class Outcome:
    probe: Probe
    verdict: str  # "ok", "traceback", "silent wrong"
    code: int | None
    message: str
    seconds: float


def run_probe(p: Probe) -> Outcome:
    before = {f: f.read_bytes() for f in p.must_not_change if f.is_file()}
    out, err = io.StringIO(), io.StringIO()
    start = time.perf_counter()
    code: int | None
    with (
        contextlib.redirect_stdout(out),
        contextlib.redirect_stderr(err),
        p.context() if p.context else contextlib.nullcontext(),
    ):
        signal.alarm(PROBE_TIMEOUT_S)
        try:
            code = cli_main(p.argv)
        except SystemExit as exc:  # argparse
            code = exc.code if isinstance(exc.code, int) else 2
        except ProbeTimeout as exc:
            return Outcome(p, "hang", None, str(exc), time.perf_counter() - start)
        except BaseException:  # noqa: BLE001 - a traceback is what we count
            return Outcome(p, "traceback", None, traceback.format_exc(limit=-3), time.perf_counter() - start)
        finally:
            signal.alarm(0)
    seconds = time.perf_counter() - start
    lines = err.getvalue().strip().splitlines()
    errors = [line for line in lines if ": error: " in line]
    message = (errors or lines or [""])[-1]  # the error line, not the flag hint after it
    changed = [str(f) for f, data in before.items() if not f.is_file() or f.read_bytes() != data]
    if "Traceback (most recent call last)" in err.getvalue():
        return Outcome(p, "traceback", code, err.getvalue()[-400:], seconds)
    if changed:
        return Outcome(p, "file lost", code, f"changed an input: {changed}", seconds)
    left = [str(f) for f in p.must_not_exist if f.exists()]
    if left and code != 0:
        return Outcome(p, "silent wrong", code, f"refused but left {left}", seconds)
    if p.expect == "refuse" or (p.expect == "either" and code != 0):
        if code == 0:
            return Outcome(p, "silent wrong", code, "exit 0: " + out.getvalue().strip()[-200:], seconds)
        if not message:
            return Outcome(p, "silent wrong", code, "refused without a message", seconds)
        if len(message) > MAX_MESSAGE or (p.message_has and p.message_has not in message):
            return Outcome(p, "unclear", code, message[:MAX_MESSAGE], seconds)
        return Outcome(p, "ok", code, message, seconds)
    if code != 0:
        return Outcome(p, "refused good input", code, message, seconds)
    why = p.check() if p.check else None
    return Outcome(p, "silent wrong" if why else "ok", code, why or out.getvalue().strip()[-160:], seconds)


# --------------------------------------------------------------------------- fixtures


class Lab:
    """A temporary folder with a small trained model and good and bad files."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.n = 0

    def path(self, suffix: str) -> Path:
        self.n += 1
        return self.root / f"f{self.n:04d}{suffix}"

    def text(self, content: str, suffix: str = ".csv") -> Path:
        p = self.path(suffix)
        p.write_text(content)
        return p

    def setup(self) -> None:
        quiet = ["--no-progress"]
        self.train_csv = self.root / "train.csv"
        assert (
            cli_main(["excite", "--out", str(self.train_csv), "--count", "6", "--duration", "1.5", "--seed", "1"]) == 0
        )
        self.model = self.root / "model.ptk"
        assert (
            cli_main(["train", "--data", str(self.train_csv), "--out", str(self.model), "--epochs", "2", *quiet]) == 0
        )
        first = read_trajectories(self.train_csv)[0]
        ref = first["reference"][2000:8000]  # inside the training envelope by construction
        self.desired = self.root / "desired.csv"
        write_trajectories(self.desired, [Trajectory(DT, {"desired": ref}, name="d")], signals=["desired"])
        self.desired_values = ref
        self.reference = self.root / "reference.csv"
        write_trajectories(self.reference, [Trajectory(DT, {"reference": ref}, name="r")], signals=["reference"])
        self.run_csv = self.root / "run.csv"
        write_trajectories(self.run_csv, [Trajectory(DT, {"desired": ref, "actual": ref + 0.01}, name="x")])


def _finite_in(path: Path, column: str, lo: float, hi: float) -> Callable[[], str | None]:
    def check() -> str | None:
        if not path.is_file():
            return f"{path.name} was not written"
        for tr in read_trajectories(path):
            v = tr[column]
            if not np.isfinite(v).all():
                return f"{column} has non-finite values"
            if v.min() < lo - 1e-9 or v.max() > hi + 1e-9:
                return f"{column} spans {v.min():.4g}..{v.max():.4g}, outside {lo:g}..{hi:g}"
        return None

    return check


# --------------------------------------------------------------------------- probes


def csv_probes(lab: Lab) -> list[Probe]:
    """Cause 12 and the readers: malformed data files through every reading command."""
    good = "time_s,desired_um,reference_um,actual_um\n"
    rows = "".join(f"{k * DT:.6f},{30 + k * 1e-3:.6f},{30 + k * 1e-3:.6f},{30 + k * 1e-3:.6f}\n" for k in range(400))
    bad_files = {
        "empty file": "",
        "header only": good,
        "NaN sample": good + rows.replace("30.100000,", "nan,", 1),
        "inf sample": good + rows.replace("30.100000,", "inf,", 1),
        "text in a number column": good + rows.replace("30.100000,", "abc,", 1),
        "underscore number 3_0.5": good + rows.replace("30.100000,", "3_0.5,", 1),
        "missing field": good + rows.replace("30.100000,", "", 1),
        "extra field": good + rows.replace("30.100000,", "30.1,1,", 1),
        "time not increasing": good + rows + "0.0001,30,30,30\n",
        "duplicate time": good + rows + f"{399 * DT:.6f},30,30,30\n",
        "irregular time step": good
        + "".join(f"{(k * DT + (5e-5 if k == 100 else 0.0)):.6f},30,30,30\n" for k in range(400)),
        "wrong sample rate (1 kHz)": good + "".join(f"{k * 1e-3:.6f},30,30,30\n" for k in range(400)),
        "no time column": "desired_um,reference_um,actual_um\n" + "30,30,30\n" * 50,
        "duplicate column": "time_s,desired_um,desired_um\n0,1,1\n0.0001,1,1\n",
        "binary garbage": "\x00\x01\x02PK\x03\x04garbage\xff",
        "headerless, no --columns": rows,
        "positions in metres": good + "".join(f"{k * DT:.6f},{3e-5:.3e},{3e-5:.3e},{3e-5:.3e}\n" for k in range(400)),
        "huge value 1e300": good + rows.replace("30.100000,", "1e300,", 1),
    }
    probes = []
    for label, content in bad_files.items():
        path = lab.text(content)
        for cmd, argv in (
            ("train", ["train", "--data", str(path), "--out", str(lab.path(".ptk")), "--epochs", "1", "--no-progress"]),
            (
                "compensate",
                ["compensate", "--model", str(lab.model), "--desired", str(path), "--out", str(lab.path(".csv"))],
            ),
            ("evaluate", ["evaluate", "--desired", str(path), "--actual", str(path)]),
            ("simulate", ["simulate", "--reference", str(path), "--out", str(lab.path(".csv"))]),
        ):
            if label.startswith("wrong sample rate") and cmd in ("train", "evaluate"):
                continue  # 1 kHz data are fine for these two
            probes.append(Probe("12 readers", f"{cmd}: {label}", argv, "refuse", must_not_change=[path]))
    # a folder and a missing file as input
    folder = lab.root / "a_folder.csv"
    folder.mkdir()
    for label, path in (("input is a folder", folder), ("input does not exist", lab.root / "nope.csv")):
        probes += [
            Probe(
                "10 paths", f"train: {label}", ["train", "--data", str(path), "--out", str(lab.path(".ptk"))], "refuse"
            ),
            Probe(
                "10 paths",
                f"compensate: {label}",
                ["compensate", "--model", str(lab.model), "--desired", str(path), "--out", str(lab.path(".csv"))],
                "refuse",
            ),
            Probe(
                "10 paths",
                f"simulate: {label}",
                ["simulate", "--reference", str(path), "--out", str(lab.path(".csv"))],
                "refuse",
            ),
            Probe(
                "10 paths", f"evaluate: {label}", ["evaluate", "--desired", str(path), "--actual", str(path)], "refuse"
            ),
        ]
    return probes


def _model_with(lab: Lab, edit: Callable[[dict], None]) -> Path:
    """A copy of the trained model with its model.json edited (digest left as it was)."""
    with zipfile.ZipFile(lab.model) as z:
        members = {i.filename: z.read(i.filename) for i in z.infolist()}
    desc = json.loads(np.load(io.BytesIO(members["model.json.npy"]), allow_pickle=False).tobytes())
    edit(desc)
    buffer = io.BytesIO()
    np.save(buffer, np.frombuffer(json.dumps(desc).encode(), dtype=np.uint8))
    members["model.json.npy"] = buffer.getvalue()
    out = lab.path(".ptk")
    with zipfile.ZipFile(out, "w") as z:
        for name, data in members.items():
            z.writestr(name, data)
    return out


def _set(*keys, value):
    def edit(desc: dict) -> None:
        d = desc
        for k in keys[:-1]:
            d = d[k]
        d[keys[-1]] = value

    return edit


def model_probes(lab: Lab) -> list[Probe]:
    """Causes 5, 7 and 8: corrupt, edited and incompatible model files."""
    raw = lab.model.read_bytes()
    files: dict[str, Path] = {}
    files["truncated"] = lab.path(".ptk")
    files["truncated"].write_bytes(raw[: len(raw) // 2])
    files["random bytes"] = lab.path(".ptk")
    files["random bytes"].write_bytes(os.urandom(4096))
    files["empty"] = lab.path(".ptk")
    files["empty"].write_bytes(b"")
    files["an .npy renamed .ptk"] = lab.path(".ptk")
    with open(files["an .npy renamed .ptk"], "wb") as f:
        np.save(f, np.zeros(10))
    files["a folder"] = lab.root / "model_folder.ptk"
    files["a folder"].mkdir()
    files["missing"] = lab.root / "no_model.ptk"
    edits = {
        "negative rate limit": _set("rate_limit_um_s", value=-100.0),
        "NaN rate limit": _set("rate_limit_um_s", value=float("nan")),
        "NaN envelope": _set("envelope", "velocity_um_s", value=float("nan")),
        "loop rate edited": _set("loop_rate_hz", value=5000.0),
        "list instead of object": lambda d: d.__setitem__("features", [1, 2, 3]),
        "rate 0": _set("loop_rate_hz", value=0),
        "rate a string": _set("loop_rate_hz", value="fast"),
        "dropout 5": _set("network", "hyper", "dropout", value=5),
        "hidden -1": _set("network", "hyper", "hidden", value=-1),
        "layers 1e5": _set("network", "hyper", "layers", value=100000),
        "3-element stroke": _set("stroke_um", value=[0, 30, 60]),
        "decimation 10.5": _set("features", "decimation", value=10.5),
        "stroke reversed": _set("stroke_um", value=[60, 0]),
        "format version 99": _set("format_version", value=99),
        "digest removed": lambda d: d.pop("sha256"),
        "digest of other content": _set("sha256", value="0" * 64),
    }
    for label, edit in edits.items():
        try:
            files[label] = _model_with(lab, edit)
        except Exception as exc:  # noqa: BLE001 - a layout this script does not know
            print(f"(cannot build model probe {label!r}: {exc})", file=sys.stderr)
    probes = []
    for label, path in files.items():
        probes += [
            Probe(
                "5/7/8 model files",
                f"compensate: model {label}",
                ["compensate", "--model", str(path), "--desired", str(lab.desired), "--out", str(lab.path(".csv"))],
                "refuse",
            ),
            Probe(
                "5/7/8 model files",
                f"export c: model {label}",
                ["export", "--model", str(path), "--format", "c", "--out", str(lab.path(""))],
                "refuse",
            ),
        ]
    return probes


def _stroke(lab: Lab) -> tuple[float, float]:
    from piezotrack.learn.model_file import load_model

    return load_model(lab.model).stroke_um


def desired_probes(lab: Lab) -> list[Probe]:
    """Causes 1, 2 and 3: desired trajectories a model must not compensate silently."""
    t = np.arange(2000) * DT
    base = lab.desired_values[:2000]
    spike = base.copy()
    spike[255] += 20.0
    cases = {
        "1 kHz 20 um sine": 30 + 20 * np.sin(2 * np.pi * 1000 * t),
        "spike between model samples": spike,
        "2 ms ramp 0 -> 60 um": np.clip((t - 0.05) / 0.002, 0, 1) * 60.0,
        "jump 5 -> 60 um": np.where(t < 0.1, 5.0, 60.0),
        "one sample 1e300": np.where(np.arange(t.size) == 500, 1e300, base),
        "one sample 1e307": np.where(np.arange(t.size) == 500, 1e307, base),
        # past the stroke, inside the accepted range (the stroke widened by its span): an extrapolation
        "outside the stroke (+40 um)": base + 40.0,
    }
    probes = []
    for label, yd in cases.items():
        path = lab.path(".csv")
        write_trajectories(path, [Trajectory(DT, {"desired": yd}, name="d")], signals=["desired"])
        probes.append(
            Probe(
                "1/2 desired",
                f"compensate: {label}",
                ["compensate", "--model", str(lab.model), "--desired", str(path), "--out", str(lab.path(".csv"))],
                "refuse",
            )
        )
        if label.startswith("one sample"):  # not an extrapolation: refused even when allowed
            probes.append(
                Probe(
                    "1/2 desired",
                    f"compensate --allow-extrapolation: {label}",
                    [
                        "compensate",
                        "--model",
                        str(lab.model),
                        "--desired",
                        str(path),
                        "--out",
                        str(lab.path(".csv")),
                        "--allow-extrapolation",
                    ],
                    "refuse",
                )
            )
        if label.startswith("outside"):  # extrapolation asked for: done, with the output inside the stroke
            out = lab.path(".csv")
            probes.append(
                Probe(
                    "1/2 desired",
                    f"compensate --allow-extrapolation: {label}",
                    [
                        "compensate",
                        "--model",
                        str(lab.model),
                        "--desired",
                        str(path),
                        "--out",
                        str(out),
                        "--allow-extrapolation",
                    ],
                    "accept",
                    check=_finite_in(out, "reference", *_stroke(lab)),
                )
            )
    # extrapolating a little: accepted, and the output must be finite and inside the model's stroke
    out = lab.path(".csv")
    path = lab.path(".csv")
    write_trajectories(
        path, [Trajectory(DT, {"desired": 30 + 25 * np.sin(2 * np.pi * 40 * t)}, name="d")], signals=["desired"]
    )
    lo, hi = _stroke(lab)
    probes.append(
        Probe(
            "1/2 desired",
            "compensate --allow-extrapolation: 40 Hz sine (fast, inside stroke)",
            [
                "compensate",
                "--model",
                str(lab.model),
                "--desired",
                str(path),
                "--out",
                str(out),
                "--allow-extrapolation",
            ],
            "accept",
            check=_finite_in(out, "reference", lo, hi),
        )
    )
    out2 = lab.path(".csv")
    probes.append(
        Probe(
            "1/2 desired",
            "compensate: a good desired trajectory",
            ["compensate", "--model", str(lab.model), "--desired", str(lab.desired), "--out", str(out2)],
            "accept",
            check=_finite_in(out2, "reference", lo, hi),
        )
    )
    # units: a desired trajectory in metres
    path = lab.path(".csv")
    write_trajectories(path, [Trajectory(DT, {"desired": base * 1e-6}, name="d")], signals=["desired"])
    probes.append(
        Probe(
            "3 units",
            "compensate: desired in metres",
            ["compensate", "--model", str(lab.model), "--desired", str(path), "--out", str(lab.path(".csv"))],
            "refuse",
        )
    )
    # units: training data with the measurement in nm, the reference in um
    rec = read_trajectories(lab.train_csv)
    nm = lab.path(".csv")
    write_trajectories(nm, [r.with_signals(actual=r["actual"] * 1000) for r in rec])
    probes.append(
        Probe(
            "3 units",
            "train: actual in nm, reference in um",
            ["train", "--data", str(nm), "--out", str(lab.path(".ptk")), "--epochs", "1", "--no-progress"],
            "refuse",
        )
    )
    metres = lab.path(".csv")
    write_trajectories(
        metres, [r.with_signals(actual=r["actual"] * 1e-6, reference=r["reference"] * 1e-6) for r in rec]
    )
    probes.append(
        Probe(
            "3 units",
            "train: everything in metres",
            ["train", "--data", str(metres), "--out", str(lab.path(".ptk")), "--epochs", "1", "--no-progress"],
            "refuse",
        )
    )
    return probes


def argument_probes(lab: Lab) -> list[Probe]:
    """Causes 4, 9 and 10: numeric options out of range."""
    train = ["train", "--data", str(lab.train_csv), "--no-progress", "--epochs", "1"]
    bad_train = {
        "--stroke 60,0": ["--stroke", "60,0"],
        "--stroke nan,nan": ["--stroke", "nan,nan"],
        "--stroke 1,2,3": ["--stroke", "1,2,3"],
        "--stroke abc": ["--stroke", "abc"],
        "--epochs 0": ["--epochs", "0"],
        "--epochs -3": ["--epochs", "-3"],
        "--epochs 1.5": ["--epochs", "1.5"],
        "--seq-len 0": ["--seq-len", "0"],
        "--lr nan": ["--lr", "nan"],
        "--lr -1": ["--lr", "-1"],
        "--lr 0": ["--lr", "0"],
        "--lr inf": ["--lr", "inf"],
        "--threads 0": ["--threads", "0"],
        "--seed -1": ["--seed", "-1"],
        "--window 0.1,8 (0 model steps)": ["--window", "0.1,8"],
        "--window a,b": ["--window", "a,b"],
        "--model-rate 3000 (does not divide 10 kHz)": ["--model-rate", "3000"],
        "--model-rate 20000 (above the loop rate)": ["--model-rate", "20000"],
        "--input-filter 0.5 (Nyquist)": ["--input-filter", "0.5"],
        "--window -8,8": ["--window", "-8,8"],
        "--input-filter -1": ["--input-filter", "-1"],
        "--input-filter nan": ["--input-filter", "nan"],
        "--lr 1e6 (diverges)": ["--lr", "1e6", "--epochs", "3"],
    }
    probes = []
    for label, extra in bad_train.items():
        out = lab.path(".ptk")
        probes.append(
            Probe("4/9 arguments", f"train {label}", [*train, "--out", str(out), *extra], "refuse", check=None)
        )
    excite = ["excite"]
    bad_excite = {
        "--duration 1e6 (74 GiB)": ["--duration", "1e6"],
        "--count 1e8": ["--count", "100000000"],
        "--count 0": ["--count", "0"],
        "--duration 0": ["--duration", "0"],
        "--duration nan": ["--duration", "nan"],
        "--duration -1": ["--duration", "-1"],
        "--velocity 0": ["--velocity", "0"],
        "--velocity 1e9": ["--velocity", "1e9"],
        "--seed -5": ["--seed", "-5"],
    }
    for label, extra in bad_excite.items():
        probes.append(
            Probe("9/10 arguments", f"excite {label}", [*excite, "--out", str(lab.path(".csv")), *extra], "refuse")
        )
    bad_demo = {"--epochs 0": ["--epochs", "0"], "--epochs -1": ["--epochs", "-1"], "--seed -1": ["--seed", "-1"]}
    for label, extra in bad_demo.items():
        probes.append(
            Probe(
                "9 arguments", f"demo {label}", ["demo", "--out", str(lab.path("")), "--no-progress", *extra], "refuse"
            )
        )
    bad_sim = {"--repeat 0": ["--repeat", "0"], "--repeat -2": ["--repeat", "-2"], "--seed x": ["--seed", "x"]}
    for label, extra in bad_sim.items():
        probes.append(
            Probe(
                "9 arguments",
                f"simulate {label}",
                ["simulate", "--reference", str(lab.reference), "--out", str(lab.path(".csv")), *extra],
                "refuse",
            )
        )
    probes.append(
        Probe(
            "9 arguments",
            "evaluate --skip -1",
            ["evaluate", "--desired", str(lab.run_csv), "--actual", str(lab.run_csv), "--skip", "-1"],
            "refuse",
        )
    )
    probes.append(
        Probe(
            "9 arguments",
            "evaluate --skip longer than the data",
            ["evaluate", "--desired", str(lab.run_csv), "--actual", str(lab.run_csv), "--skip", "100"],
            "refuse",
        )
    )
    return probes


def plant_probes(lab: Lab) -> list[Probe]:
    """Cause 6: plant TOML files that describe no real, stable stage."""
    tomls = {
        "unstable loop kp 50": "[controller]\nkp_V_per_um = 50.0\n",
        "d_p 1e30": "[hysteresis]\nd_p = 1e30\n",
        "substeps 1e8": "[sampling]\nsubsteps = 100000000\n",
        "rate 0": "[sampling]\nrate_hz = 0\n",
        "rate negative": "[sampling]\nrate_hz = -10000\n",
        "noise negative": "[sensor]\nnoise_rms_um = -1\n",
        "unknown key": "[sensor]\nnoise_typo = 1\n",
        "unknown table": "[nonsense]\nx = 1\n",
        "not TOML": "this is = = not toml\n",
        "string for a number": '[controller]\nkp_V_per_um = "fast"\n',
        "nan gain": "[controller]\nkp_V_per_um = nan\n",
        "inf gain": "[controller]\nkp_V_per_um = inf\n",
    }
    probes = []
    for label, content in tomls.items():
        path = lab.text(content, ".toml")
        probes += [
            Probe("6 plants", f"plant show: {label}", ["plant", "show", "--plant", str(path)], "refuse"),
            Probe(
                "6 plants",
                f"simulate: {label}",
                ["simulate", "--reference", str(lab.reference), "--out", str(lab.path(".csv")), "--plant", str(path)],
                "refuse",
            ),
            Probe(
                "6 plants",
                f"excite: {label}",
                ["excite", "--out", str(lab.path(".csv")), "--count", "2", "--duration", "0.5", "--plant", str(path)],
                "refuse",
            ),
        ]
    folder = lab.root / "plant_dir.toml"
    folder.mkdir()
    probes.append(Probe("10 paths", "--plant is a folder", ["plant", "show", "--plant", str(folder)], "refuse"))
    probes.append(
        Probe("10 paths", "--plant missing", ["plant", "show", "--plant", str(lab.root / "x.toml")], "refuse")
    )
    return probes


def path_probes(lab: Lab) -> list[Probe]:
    """Causes 10 and 11: outputs that cannot be written, or that are inputs."""
    a_file = lab.text("x")
    under_file = a_file / "out.csv"
    probes = [
        Probe(
            "10 paths",
            "compensate --out under a file",
            ["compensate", "--model", str(lab.model), "--desired", str(lab.desired), "--out", str(under_file)],
            "refuse",
        ),
        Probe(
            "10 paths",
            "simulate --out under a file",
            ["simulate", "--reference", str(lab.reference), "--out", str(under_file)],
            "refuse",
        ),
        Probe(
            "10 paths",
            "excite --out under a file",
            ["excite", "--out", str(under_file), "--count", "2", "--duration", "0.5"],
            "refuse",
        ),
        Probe(
            "10 paths",
            "train --out under a file",
            ["train", "--data", str(lab.train_csv), "--out", str(a_file / "m.ptk"), "--epochs", "1", "--no-progress"],
            "refuse",
        ),
        Probe("10 paths", "demo --out is a file", ["demo", "--out", str(a_file), "--quick", "--no-progress"], "refuse"),
        Probe(
            "10 paths",
            "compensate --out is a folder",
            [
                "compensate",
                "--model",
                str(lab.model),
                "--desired",
                str(lab.desired),
                "--out",
                str(lab.root / "a_folder.csv"),
            ],
            "refuse",
        ),
        Probe(
            "10 paths",
            "compensate --out unsupported suffix",
            ["compensate", "--model", str(lab.model), "--desired", str(lab.desired), "--out", str(lab.path(".xlsx"))],
            "refuse",
        ),
    ]
    same = lab.root / "same.csv"
    same.write_bytes(lab.desired.read_bytes())
    probes.append(
        Probe(
            "11 output is an input",
            "compensate --out is --desired",
            ["compensate", "--model", str(lab.model), "--desired", str(same), "--out", str(same)],
            "refuse",
            must_not_change=[same],
        )
    )
    same_ref = lab.root / "same_ref.csv"
    same_ref.write_bytes(lab.reference.read_bytes())
    probes.append(
        Probe(
            "11 output is an input",
            "simulate --out is --reference",
            ["simulate", "--reference", str(same_ref), "--out", str(same_ref)],
            "refuse",
            must_not_change=[same_ref],
        )
    )
    train_copy = lab.root / "train_copy.csv"
    train_copy.write_bytes(lab.train_csv.read_bytes())
    probes.append(
        Probe(
            "11 output is an input",
            "train --out is --data",
            ["train", "--data", str(train_copy), "--out", str(train_copy), "--epochs", "1", "--no-progress"],
            "refuse",
            must_not_change=[train_copy],
        )
    )
    model_copy = lab.root / "model_copy.ptk"
    model_copy.write_bytes(lab.model.read_bytes())
    probes.append(
        Probe(
            "11 output is an input",
            "compensate --out is --model",
            ["compensate", "--model", str(model_copy), "--desired", str(lab.desired), "--out", str(model_copy)],
            "refuse",
            must_not_change=[model_copy],
        )
    )
    return probes


# --------------------------------------------------------------------------- issue 24, second round


@contextlib.contextmanager
def _without_module(*names: str):
    """Hide modules, as on an install without their extra (import raises ImportError)."""
    saved = {n: sys.modules.get(n, _MISSING) for n in names}
    try:
        for n in names:
            sys.modules[n] = None  # type: ignore[assignment]
        yield
    finally:
        for n, mod in saved.items():
            if mod is _MISSING:
                sys.modules.pop(n, None)
            else:
                sys.modules[n] = mod


_MISSING = object()


def _trajectories_file(lab: Lab, signal: str, arrays: dict[str, np.ndarray]) -> Path:
    path = lab.path(".csv")
    write_trajectories(path, [Trajectory(DT, {signal: x}, name=name) for name, x in arrays.items()], signals=[signal])
    return path


def _readable(
    path: Path, n: int | None = None, column: str | None = None, values: np.ndarray | None = None
) -> Callable[[], str | None]:
    """The output exists, reads back, and (when given) has ``n`` samples / these values in ``column``."""

    def check() -> str | None:
        if not path.is_file():
            return f"{path.name[:40]}... was not written"
        runs = read_trajectories(path)
        if n is not None and sum(r.n for r in runs) != n:
            return f"{sum(r.n for r in runs)} samples written, {n} expected"
        if column is not None and values is not None:
            got = np.concatenate([r[column] for r in runs])
            if got.shape != values.shape or not np.allclose(got, values, atol=1e-6):
                return f"{column} differs from what the input holds (max |diff| {np.max(np.abs(got - values)):.3g})"
        return None

    return check


def chatter_probes(lab: Lab) -> list[Probe]:
    """24.1: chatter at the Nyquist rate, alone, on a ramp and under a slow sine."""
    n = 2000
    k = np.arange(n)
    alt = (-1.0) ** k
    t = k * DT
    base = lab.desired_values[:n]
    ramp = 20.0 + 10.0 * t / t[-1]
    slow = 30.0 + 10.0 * np.sin(2 * np.pi * 5 * t)
    desired = {
        "30 +- 5 um every sample": 30.0 + 5.0 * alt,
        "training slice + 2 um chatter": base + 2.0 * alt,
        "ramp + 1 um chatter": ramp + 1.0 * alt,
        "slow sine + 0.5 um chatter": slow + 0.5 * alt,
    }
    probes = []
    for label, yd in desired.items():
        path = _trajectories_file(lab, "desired", {"d": yd})
        probes.append(
            Probe(
                "24.1 chatter",
                f"compensate: {label}",
                ["compensate", "--model", str(lab.model), "--desired", str(path), "--out", str(lab.path(".csv"))],
                "refuse",
                message_has="|velocity|",
            )
        )
    played = {
        "40 um swings every sample": (30.0 + 20.0 * alt, "refuse"),
        "ramp + 0.5 um chatter (1e4 um/s steps)": (ramp + 0.5 * alt, "refuse"),
        "slow sine + 0.3 um chatter (6000 um/s steps)": (slow + 0.3 * alt, "refuse"),
        "slow sine + 0.1 um chatter (inside 5000 um/s)": (slow + 0.1 * alt, "accept"),
    }
    for label, (ref, expect) in played.items():
        path = _trajectories_file(lab, "reference", {"r": ref})
        out = lab.path(".csv")
        probes.append(
            Probe(
                "24.1 chatter",
                f"simulate: {label}",
                ["simulate", "--reference", str(path), "--out", str(out)],
                expect,
                check=_finite_in(out, "true", -5.0, 65.0),
                message_has="limits.velocity_um_s" if expect == "refuse" else None,
            )
        )
    return probes


def pismc_probes(lab: Lab) -> list[Probe]:
    """24.2: a PI-SMC gain inside its documented range that makes the twin limit-cycle."""
    wild = lab.text("[controller]\nkind = 'pismc'\nsmc_gain_V = 100\n", ".toml")
    narrow = lab.text("[controller]\nkind = 'pismc'\nsmc_gain_V = 30\nsmc_boundary_um = 0.5\n", ".toml")
    gentle = lab.text("[controller]\nkind = 'pismc'\n", ".toml")
    t = np.arange(10000) * DT
    sine = _trajectories_file(lab, "reference", {"s": 30 + 20 * np.sin(2 * np.pi * 2 * t)})
    probes = []
    for label, plant in (("smc_gain_V 100", wild), ("smc_gain_V 30", narrow)):
        out_sim, out_exc = lab.path(".csv"), lab.path(".csv")
        probes += [
            Probe(
                "24.2 PI-SMC",
                f"plant show: {label}",
                ["plant", "show", "--plant", str(plant)],
                "refuse",
                message_has="controller.smc_gain_V",
            ),
            Probe(
                "24.2 PI-SMC",
                f"simulate: {label}",
                ["simulate", "--reference", str(sine), "--out", str(out_sim), "--plant", str(plant)],
                "refuse",
                message_has="controller.smc_gain_V",
                must_not_exist=[out_sim],
            ),
            Probe(
                "24.2 PI-SMC",
                f"excite: {label}",
                ["excite", "--out", str(out_exc), "--count", "2", "--duration", "0.5", "--plant", str(plant)],
                "refuse",
                message_has="controller.smc_gain_V",
                must_not_exist=[out_exc],
            ),
        ]
    out = lab.path(".csv")
    probes.append(
        Probe(
            "24.2 PI-SMC",
            "simulate: the default PI-SMC gains",
            ["simulate", "--reference", str(sine), "--out", str(out), "--plant", str(gentle)],
            "accept",
            check=_finite_in(out, "true", -5.0, 65.0),
        )
    )
    return probes


def output_probes(lab: Lab) -> list[Probe]:
    """24.3: outputs that are inputs (models, plant files), and long output names."""
    probes = []
    onnx_model = lab.root / "m.onnx"
    onnx_model.write_bytes(lab.model.read_bytes())
    probes.append(
        Probe(
            "24.3 outputs",
            "export onnx --out is --model",
            ["export", "--format", "onnx", "--model", str(onnx_model), "--out", str(onnx_model)],
            "refuse",
            must_not_change=[onnx_model],
        )
    )
    cdir = lab.root / "c_out"
    cdir.mkdir()
    header_model = cdir / "pzcomp.h"
    header_model.write_bytes(lab.model.read_bytes())
    probes.append(
        Probe(
            "24.3 outputs",
            "export c --out holds the model as PREFIX.h",
            ["export", "--format", "c", "--model", str(header_model), "--out", str(cdir)],
            "refuse",
            must_not_change=[header_model],
        )
    )
    for command in ("feasibility", "reproduce"):
        folder = lab.root / f"{command}_dir"
        folder.mkdir()
        plant = folder / "plant.toml"
        plant.write_text("# my stage, as measured\n[controller]\nkp_V_per_um = 0.2  # tuned by hand\n")
        probes.append(
            Probe(
                "24.3 outputs",
                f"{command} --out DIR --plant DIR/plant.toml",
                [
                    command,
                    "--out",
                    str(folder),
                    "--plant",
                    str(plant),
                    *(["--quick"] if command == "reproduce" else []),
                ],
                "refuse",
                must_not_change=[plant],
            )
        )
    long_sim = lab.root / ("s" * 246 + ".csv")  # 250 characters: legal, its temporary name was not
    probes.append(
        Probe(
            "24.3 outputs",
            "simulate --out of 250 characters",
            ["simulate", "--reference", str(lab.reference), "--out", str(long_sim)],
            "accept",
            check=_readable(long_sim, n=lab.desired_values.size),
        )
    )
    long_comp = lab.root / ("c" * 246 + ".csv")
    probes.append(
        Probe(
            "24.3 outputs",
            "compensate --out of 250 characters",
            ["compensate", "--model", str(lab.model), "--desired", str(lab.desired), "--out", str(long_comp)],
            "accept",
            check=_readable(long_comp, n=lab.desired_values.size),
        )
    )
    long_exc = lab.root / ("e" * 233 + ".csv")  # 237: OUT.coverage.json fits, its temporary name did not
    side = long_exc.with_name(long_exc.name + ".coverage.json")
    probes.append(
        Probe(
            "24.3 outputs",
            "excite --out of 237 characters (and its .coverage.json)",
            ["excite", "--out", str(long_exc), "--count", "2", "--duration", "0.5"],
            "accept",
            check=lambda: None if side.is_file() and long_exc.is_file() else "a file is missing",
        )
    )
    too_long = lab.root / ("x" * 241 + ".csv")  # OUT.coverage.json would be 259 bytes
    probes.append(
        Probe(
            "24.3 outputs",
            "excite --out whose .coverage.json is past 255 bytes",
            ["excite", "--out", str(too_long), "--count", "2", "--duration", "0.5"],
            "refuse",
            message_has="side file",
            must_not_exist=[too_long],
        )
    )
    probes.append(
        Probe(
            "24.3 outputs",
            "simulate --out of 256 bytes",
            ["simulate", "--reference", str(lab.reference), "--out", str(lab.root / ("y" * 252 + ".csv"))],
            "refuse",
            message_has="255",
        )
    )
    return probes


def misc_probes(lab: Lab) -> list[Probe]:
    """24.4-24.12: sweep grid, bench --steps, the export extra, messages, duplicates, the C header."""
    probes = []
    for size, axes in (("1e6", 6), ("1e7", 7)):
        grid = ", ".join(f'"k{i}" = [{", ".join(str(v) for v in range(10))}]' for i in range(axes))
        spec = lab.text(
            f"plants = ['reference']\nseeds = [0]\n[[methods]]\nname = 'pid'\ngrid = {{ {grid} }}\n"
            "[trajectories]\nsines = [5.0]\n",
            ".toml",
        )
        probes.append(
            Probe(
                "24.4 sweep grid",
                f"sweep: a grid of {size} combinations",
                ["sweep", str(spec), "--out", str(lab.path(""))],
                "refuse",
                message_has="trials",
            )
        )
    for steps in ("99999999999", "1", "0"):
        probes.append(
            Probe(
                "24.5 bench",
                f"bench --steps {steps}",
                ["bench", "--random-network", "lstm", "--steps", steps, "--no-onnx", "--no-c"],
                "refuse",
                message_has="--steps",
            )
        )
    out = lab.path(".onnx")
    probes.append(
        Probe(
            "24.6 export extra",
            "export onnx without onnx installed",
            ["export", "--format", "onnx", "--model", str(lab.model), "--out", str(out)],
            "refuse",
            message_has="piezotrack[export]",
            context=lambda: _without_module("onnx", "onnxscript"),
            must_not_exist=[out],
        )
    )
    n = 2000
    t = np.arange(n) * DT
    multi = _trajectories_file(
        lab, "desired", {"calm": lab.desired_values[:n], "wild": 30 + 25 * np.sin(2 * np.pi * 40 * t)}
    )
    probes.append(
        Probe(
            "24.7 names",
            "compensate: the 2nd trajectory of a file leaves the envelope",
            ["compensate", "--model", str(lab.model), "--desired", str(multi), "--out", str(lab.path(".csv"))],
            "refuse",
            message_has="'wild'",
        )
    )
    flat = lab.path(".csv")
    write_trajectories(
        flat,
        [
            Trajectory(DT, {"reference": np.full(4000, 30.0), "actual": np.full(4000, 30.0)}, name=f"c{i}")
            for i in range(3)
        ],
    )
    probes.append(
        Probe(
            "24.8 messages",
            "train on references that do not move",
            ["train", "--data", str(flat), "--out", str(lab.path(".ptk")), "--epochs", "1", "--no-progress"],
            "refuse",
            message_has="not move",
        )
    )
    huge = lab.text("[controller]\nkp_V_per_um = [" + ", ".join(["1.0"] * 200_000) + "]\n", ".toml")
    probes.append(
        Probe(
            "24.9 messages",
            "plant show: a key given a 200,000-element array",
            ["plant", "show", "--plant", str(huge)],
            "refuse",
            message_has="kp_V_per_um",
        )
    )
    probes.append(
        Probe(
            "24.9 messages",
            "simulate: a key given a 200,000-element array",
            ["simulate", "--reference", str(lab.reference), "--out", str(lab.path(".csv")), "--plant", str(huge)],
            "refuse",
            message_has="kp_V_per_um",
        )
    )
    for duration, extra in (
        ("0.0001", []),
        ("0.0002", []),
        ("0.0003", ["--bandwidth-hz", "20"]),
        ("0.01", ["--bandwidth-hz", "20"]),
    ):
        probes.append(
            Probe(
                "24.10 excite duration",
                f"excite --duration {duration} {' '.join(extra)}".strip(),
                ["excite", "--out", str(lab.path(".csv")), "--count", "2", "--duration", duration, *extra],
                "refuse",
                message_has="--duration",
            )
        )
    out = lab.path(".csv")
    probes.append(
        Probe(
            "24.10 excite duration",
            "excite --duration 0.05 (500 samples)",
            ["excite", "--out", str(out), "--count", "2", "--duration", "0.05"],
            "accept",
            check=_readable(out, n=2 * 500),
        )
    )
    copy = lab.root / "train_twin.csv"
    copy.write_bytes(lab.train_csv.read_bytes())
    for label, data in (
        ("the same file twice", [lab.train_csv, lab.train_csv]),
        ("a file and its copy", [lab.train_csv, copy]),
    ):
        probes.append(
            Probe(
                "24.11 duplicates",
                f"train --data {label}",
                ["train", "--data", *map(str, data), "--out", str(lab.path(".ptk")), "--epochs", "1", "--no-progress"],
                "refuse",
                message_has=str(lab.train_csv),
            )
        )
    cout = lab.root / "c_header"

    def header_defines_max_step() -> str | None:
        header = cout / "pzcomp.h"
        if not header.is_file():
            return "pzcomp.h was not written"
        return None if "#define PZCOMP_MAX_STEP" in header.read_text() else "the header does not define MAX_STEP"

    probes.append(
        Probe(
            "24.12 C header",
            "export c: the header defines PZCOMP_MAX_STEP",
            ["export", "--format", "c", "--model", str(lab.model), "--out", str(cout)],
            "accept",
            check=header_defines_max_step,
        )
    )
    return probes


def reader_probes(lab: Lab) -> list[Probe]:
    """24.13-24.22, the readers' defects (fixed by the io engineer): a correct result or a clear refusal."""
    probes = []
    sim = ["simulate", "--out"]
    n = 10001
    values = 30.0 + 0.001 * np.arange(n)

    def simulate(label: str, path: Path, *extra: str, check_values: bool = True, cause: str) -> None:
        out = lab.path(".csv")
        probes.append(
            Probe(
                cause,
                f"simulate: {label}",
                [*sim, str(out), "--reference", str(path), *extra],
                "either",
                check=_readable(out, n=n, column="reference", values=values) if check_values else None,
            )
        )

    # 24.13 decimal comma with thousands separators (time in ms reaches 1.000,0)
    rows = "".join(
        f"{k * 0.1:,.1f};{v:.3f}\n".replace(",", "_").replace(".", ",").replace("_", ".") for k, v in enumerate(values)
    )
    path = lab.text("time_ms;reference_um\n" + rows)
    simulate(
        "decimal comma, thousands separators in time_ms",
        path,
        "--delimiter",
        ";",
        "--decimal",
        ",",
        cause="24.13 readers",
    )
    rows = "".join(
        f"{k * 0.1:,.1f};{v:.3f}\n".replace(",", "_").replace(".", ",").replace("_", " ") for k, v in enumerate(values)
    )
    path = lab.text("time_ms;reference_um\n" + rows)
    simulate(
        "decimal comma, space thousands separators", path, "--delimiter", ";", "--decimal", ",", cause="24.13 readers"
    )
    # 24.14 headerless, first field empty
    rows = "".join(f",{k * DT:.4f},{v:.3f}\n" for k, v in enumerate(values))
    simulate(
        "headerless, first field empty", lab.text(rows), "--columns", "note,time_s,reference_um", cause="24.14 readers"
    )
    rows = "".join(f"{k * DT:.4f},{v:.3f},\n" for k, v in enumerate(values))
    simulate(
        "headerless, last field empty", lab.text(rows), "--columns", "time_s,reference_um,note", cause="24.14 readers"
    )
    rows = "".join(f"{k * DT:.4f},,{v:.3f}\n" for k, v in enumerate(values))
    simulate(
        "headerless, middle field empty", lab.text(rows), "--columns", "time_s,note,reference_um", cause="24.14 readers"
    )
    # 24.15 archives with huge members the command does not need
    arch = lab.path(".npz")
    np.savez_compressed(arch, time_s=np.arange(n) * DT, reference_um=values, junk=np.zeros(40_000_000))
    simulate("npz with a 320 MB member it does not need", arch, cause="24.15 readers")
    arch2 = lab.path(".npz")
    with zipfile.ZipFile(arch2, "w", zipfile.ZIP_DEFLATED) as z:
        for name, arr in (("time_s", np.arange(n) * DT), ("reference_um", values)):
            buf = io.BytesIO()
            np.save(buf, arr)
            z.writestr(f"{name}.npy", buf.getvalue())
        z.writestr("notes.txt", b"x" * 200_000_000)
    simulate("npz with a 200 MB text member", arch2, cause="24.15 readers")
    # 24.16 CSV lines longer than 131072 characters
    rows = "".join(f"{k * DT:.4f},{v:.3f}\n" for k, v in enumerate(values))
    long_head = lab.text("time_s,reference_um," + "c" * 200_000 + "\n" + rows.replace("\n", ",0\n"))
    simulate("a 200,000-character header field", long_head, cause="24.16 readers")
    long_row = "time_s,reference_um,note\n" + rows.replace("\n", ",n\n")
    long_row = long_row.replace(",n\n", "," + "z" * 150_000 + "\n", 1)
    simulate("a 150,000-character field in a row", lab.text(long_row), cause="24.16 readers")
    # 24.17 HDF5 groups with differing extra datasets
    import h5py

    h5 = lab.path(".h5")
    with h5py.File(h5, "w") as f:
        for i, extra in enumerate(("temperature", "humidity")):
            g = f.create_group(f"run{i}")
            g["time_s"] = np.arange(n) * DT
            g["reference_um"] = values
            g[extra] = np.zeros(n)
    out = lab.path(".csv")
    probes.append(
        Probe(
            "24.17 readers",
            "simulate: HDF5 groups with differing extra datasets",
            [*sim, str(out), "--reference", str(h5)],
            "either",
            check=_readable(out, n=2 * n, column="reference", values=np.concatenate([values, values])),
        )
    )
    # 24.18 inspect on a zero and an infinite time span
    for label, times in (
        ("zero time span", ["0"] * 5),
        ("infinite time span", ["0", "1e308", "inf"]),
        ("huge time span", ["0", "1e308", "1.7e308"]),
    ):
        path = lab.text("time_s,reference_um\n" + "".join(f"{t},30\n" for t in times))
        probes.append(Probe("24.18 readers", f"inspect: {label}", ["inspect", str(path)], "either"))
    # 24.19-24.21 TOML: nested 5000 deep, UTF-16, a byte-order mark
    deep = lab.path(".toml")
    deep.write_text("x = " + "[" * 5000 + "]" * 5000 + "\n")
    probes.append(
        Probe("24.19 TOML", "plant show: arrays nested 5000 deep", ["plant", "show", "--plant", str(deep)], "refuse")
    )
    deep_t = lab.path(".toml")
    deep_t.write_text("x = " + "{a = " * 5000 + "1" + "}" * 5000 + "\n")
    probes.append(
        Probe(
            "24.19 TOML",
            "plant show: inline tables nested 5000 deep",
            ["plant", "show", "--plant", str(deep_t)],
            "refuse",
        )
    )
    body = "[controller]\nkp_V_per_um = 0.2\n"
    for label, data in (
        ("UTF-16", body.encode("utf-16")),
        ("UTF-8 with a BOM", b"\xef\xbb\xbf" + body.encode()),
        ("UTF-16 without a BOM", body.encode("utf-16-le")),
    ):
        path = lab.path(".toml")
        path.write_bytes(data)
        out = lab.path(".csv")
        cause = "24.21 TOML" if "BOM" in label and "UTF-8" in label else "24.20 TOML"
        probes.append(
            Probe(
                cause,
                f"simulate --plant: a plant file in {label}",
                [*sim, str(out), "--reference", str(lab.reference), "--plant", str(path)],
                "either",
                check=_readable(out, n=lab.desired_values.size),
            )
        )
    # 24.22 absolute time stamps (seconds since 1970)
    stamps = 1.7e9 + np.arange(n) * DT
    pairs = list(zip(stamps, values, strict=True))
    path = lab.text("time_s,reference_um\n" + "".join(f"{t:.4f},{v:.3f}\n" for t, v in pairs))
    simulate("absolute time stamps (1.7e9 s)", path, cause="24.22 readers")
    path = lab.text("time_s,reference_um\n" + "".join(f"{t:.6f},{v:.3f}\n" for t, v in pairs))
    simulate("absolute time stamps with 1 us digits", path, cause="24.22 readers")
    return probes


def round2_probes(lab: Lab) -> list[Probe]:
    return chatter_probes(lab) + pismc_probes(lab) + output_probes(lab) + misc_probes(lab) + reader_probes(lab)


def all_probes(lab: Lab) -> list[Probe]:
    return (
        csv_probes(lab)
        + model_probes(lab)
        + desired_probes(lab)
        + argument_probes(lab)
        + plant_probes(lab)
        + path_probes(lab)
        + round2_probes(lab)
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--list", action="store_true", help="list the probes and stop")
    parser.add_argument("--verbose", action="store_true", help="print every probe's outcome")
    parser.add_argument(
        "--only",
        default=None,
        metavar="PREFIX",
        help="run only the probes whose cause starts with PREFIX (e.g. 24 for issue 24's)",
    )
    args = parser.parse_args(argv)
    logging.disable(logging.WARNING)  # the CLI's warnings are not what is counted here
    signal.signal(signal.SIGALRM, _alarm)
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_CAP, hard))
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="pzprobe-") as tmp:
        lab = Lab(Path(tmp))
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            lab.setup()
        probes = (
            all_probes(lab)
            if args.only is None
            else [
                p
                for p in (round2_probes(lab) if args.only.startswith("24") else all_probes(lab))
                if p.cause.startswith(args.only)
            ]
        )
        if args.list:
            for p in probes:
                print(f"{p.cause:24s} {p.expect:7s} {p.name}")
            return 0
        outcomes = [run_probe(p) for p in probes]
    causes = sorted({o.probe.cause for o in outcomes})
    verdicts = ("ok", "traceback", "silent wrong", "hang", "file lost", "unclear", "refused good input")
    print(f"{'cause':24s} {'probes':>6s} " + " ".join(f"{v:>{max(len(v), 5)}s}" for v in verdicts))
    for cause in [*causes, "all"]:
        mine = [o for o in outcomes if cause in ("all", o.probe.cause)]
        print(
            f"{cause:24s} {len(mine):6d} "
            + " ".join(f"{sum(o.verdict == v for o in mine):{max(len(v), 5)}d}" for v in verdicts)
        )
    bad = [o for o in outcomes if o.verdict != "ok"]
    print(f"({time.perf_counter() - start:.0f} s)")
    for o in outcomes if args.verbose else bad:
        print(f"\n[{o.verdict}] {o.probe.name} (exit {o.code}, {o.seconds:.1f} s)\n    {o.message.strip()[-600:]}")
    return 1 if any(o.verdict in FAILING for o in outcomes) else 0


if __name__ == "__main__":
    sys.exit(main())
