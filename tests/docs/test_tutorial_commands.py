"""The commands of the tutorials run, at reduced size.

Each tutorial's runnable parts are its fenced blocks marked ``console`` (lines
``$ piezotrack ...``, a trailing backslash continuing a line, ``#`` starting a
comment) and ``python``
blocks with a ``title`` (``python title="make_path.py"``); other blocks are
illustrations. They run in order, in one temporary directory, through
:func:`piezotrack.cli.main`, with the sizes of :data:`SMALL` put in place of
the page's (the page shows the defaults). Files a page presumes from the
repository (``sweeps/tiny.toml``) or from another tutorial (``path.csv``) are
put in place first; the twin stands in for any rig.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
from pathlib import Path

import numpy as np
import pytest

from piezotrack.cli import available_commands, build_parser, main

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"
TUTORIALS = DOCS / "tutorials"

#: Options set for each command, replacing the page's value (or added): small data, few epochs.
SMALL: dict[str, dict[str, str | None]] = {
    "excite": {"--count": "6", "--duration": "1.5"},
    "train": {"--epochs": "2", "--threads": "1", "--no-progress": None},
    "demo": {"--quick": None, "--epochs": "2", "--no-progress": None},
    "identify": {"--epochs": "2", "--threads": "1", "--no-progress": None},
    "features-compare": {"--count": "3", "--duration": "0.6", "--epochs": "1", "--no-progress": None},
    "feasibility": {"--repeats": "2"},
    "refine": {"--rounds": "1", "--count": "2", "--duration": "1", "--epochs": "1", "--no-progress": None},
    # the size of --quick itself is shrunk further by the fast tests (tiny_quick_reproduce)
    "reproduce": {"--quick": None, "--seeds": "2", "--threads": "1", "--no-progress": None},
    "sweep": {"--num-cpus": "1"},
    # each trial's size is shrunk by tiny_tune_space
    "tune": {"--trials": "2", "--num-cpus": "1"},
}

#: A count the page gives that is already smaller than SMALL's is kept.
KEEP_SMALLER = {"--count", "--seeds"}

#: Commands and options that other work is adding now. A line that uses one which this
#: installation lacks is skipped (reported), never silently changed; once it exists, it runs.
PENDING_COMMANDS = {"validate"}
PENDING_OPTIONS = {"--resample", "--method"}

FENCE = re.compile(r"^```(\w+)([^\n]*)\n(.*?)^```", re.S | re.M)


def runnable(page: Path) -> list[tuple[str, str]]:
    """The page's runnable parts in order: ("console", one command line) or ("python", code)."""
    parts = []
    for lang, info, body in FENCE.findall(page.read_text(encoding="utf-8")):
        if lang == "console":
            for line in body.replace("\\\n", " ").splitlines():
                if line.startswith("$ "):
                    parts.append(("console", line[2:].strip()))
        elif lang == "python" and "title=" in info:
            parts.append(("python", body))
    return parts


def small(argv: list[str]) -> list[str]:
    """``argv`` (without ``piezotrack``) with the options of :data:`SMALL` for its command."""
    out = list(argv)
    for flag, value in SMALL.get(argv[0], {}).items():
        if flag in out:
            i = out.index(flag)
            if value is not None:
                if flag in KEEP_SMALLER and float(out[i + 1]) <= float(value):
                    continue
                out[i + 1] = value
        else:
            out += [flag] if value is None else [flag, value]
    return out


def missing(argv: list[str]) -> str | None:
    """Why ``argv`` cannot run in this installation (a pending command or option), or None."""
    commands = {n.removeprefix("piezotrack.cli.").removesuffix("_cmd").replace("_", "-") for n in available_commands()}
    if argv[0] not in commands:
        assert argv[0] in PENDING_COMMANDS, f"'{argv[0]}' is no piezotrack command"
        return f"piezotrack {argv[0]} is not in this installation yet"
    flags = {f.split("=")[0] for f in argv[1:] if f.startswith("--")}
    parser, words = build_parser(), list(argv)
    while words:  # down the subcommands: 'plant show --plant paper' takes show's options
        sub = next((a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction"), None)
        if sub is None or words[0] not in sub.choices:
            break
        parser = sub.choices[words.pop(0)]
    known = set(parser._option_string_actions)
    unknown = flags - known
    if unknown:
        assert unknown <= PENDING_OPTIONS, f"piezotrack {argv[0]}: unknown options {sorted(unknown)}"
        return f"piezotrack {argv[0]} {sorted(unknown)} not in this installation yet"
    return None


def run_page(page: Path, skip_commands: set[str] = frozenset(), only_commands: set[str] | None = None) -> list[str]:
    """Run the page's parts in the current directory (the commands of ``only_commands``
    alone, if given, less those of ``skip_commands``); the lines skipped, with why."""
    skipped = []
    for kind, text in runnable(page):
        if kind == "python":
            exec(compile(text, f"{page.name} (python block)", "exec"), {"__name__": "__tutorial__"})
            continue
        argv = shlex.split(text, comments=True)
        assert argv[0] == "piezotrack", text
        argv = argv[1:]
        if argv[0] in skip_commands or (only_commands is not None and argv[0] not in only_commands):
            continue
        why = missing(argv)
        if why:
            skipped.append(f"{text}: {why}")
            continue
        assert main(small(argv)) == 0, f"{page.name}: {text}"
    return skipped


def test_the_substitutions_shrink_the_run():
    assert small(["excite", "--out", "e.csv"]) == ["excite", "--out", "e.csv", "--count", "6", "--duration", "1.5"]
    assert small(["excite", "--count", "2", "--out", "e.csv"])[:3] == ["excite", "--count", "2"]
    assert small(["train", "--data", "d", "--epochs", "80"])[3:6] == ["--epochs", "2", "--threads"]
    assert small(["reproduce", "--seeds", "3", "--out", "r"])[:3] == ["reproduce", "--seeds", "2"]
    assert small(["reproduce", "--out", "r"])[3:] == ["--quick", "--seeds", "2", "--threads", "1", "--no-progress"]


def test_comments_end_a_command_line():
    parts = runnable(TUTORIALS / "paper.md")
    argv = [shlex.split(t, comments=True) for k, t in parts if k == "console"]
    assert ["piezotrack", "feasibility", "--out", "feas"] in argv


def test_the_tutorials_have_runnable_parts():
    assert len([k for k, _ in runnable(DOCS / "tutorials" / "twin.md") if k == "console"]) >= 8
    assert [k for k, _ in runnable(DOCS / "tutorials" / "twin.md")].count("python") == 1
    rig = [shlex.split(t)[1] for k, t in runnable(DOCS / "tutorials" / "closed_loop_rig.md") if k == "console"]
    for command in ("inspect", "excite", "train", "validate", "compensate", "export"):
        assert command in rig, command
    commands = {
        page: [shlex.split(t, comments=True)[1] for k, t in runnable(TUTORIALS / f"{page}.md") if k == "console"]
        for page in ("open_loop", "presets", "sweeps", "paper")
    }
    assert commands["open_loop"] == ["inspect", "identify", "identify", "feedforward"]
    assert commands["presets"] == ["plant", "plant"]
    assert commands["sweeps"] == ["sweep", "excite", "tune", "compensate", "excite", "tune"]
    assert commands["paper"] == ["reproduce", "reproduce", "features-compare", "feasibility"]
    assert [k for k, _ in runnable(TUTORIALS / "open_loop.md")][0] == "python"  # it writes the recordings


def test_twin_tutorial_commands_run(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    skipped = run_page(DOCS / "tutorials" / "twin.md", skip_commands={"demo"})
    assert not skipped, skipped
    assert (tmp_path / "run.csv").exists() and (tmp_path / "run_pi.csv").exists()


@pytest.mark.slow
def test_the_demo_line_of_the_twin_tutorial_runs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    demo = [t for k, t in runnable(DOCS / "tutorials" / "twin.md") if k == "console" and t.split()[1] == "demo"]
    assert demo
    assert main(small(shlex.split(demo[0])[1:])) == 0


def test_rig_tutorial_commands_run(tmp_path, monkeypatch, capsys):
    """The rig tutorial, with the twin as the rig; ``scope.csv`` (the lab software's export
    that the page starts from) is a recording of the twin."""
    from piezotrack.io import write_trajectories
    from piezotrack.trajectory import Trajectory

    t = np.arange(2000) * 1e-4
    ref = 30 + 10 * np.sin(2 * np.pi * 5 * t)
    write_trajectories(tmp_path / "scope.csv", [Trajectory(1e-4, {"reference": ref, "actual": ref + 0.01})])
    monkeypatch.chdir(tmp_path)
    skipped = run_page(DOCS / "tutorials" / "closed_loop_rig.md")
    assert all("validate" in s or "--resample" in s or "--method" in s for s in skipped), skipped
    assert (tmp_path / "build" / "comp").is_dir() and (tmp_path / "model.onnx").exists()


def test_open_loop_tutorial_commands_run(tmp_path, monkeypatch, capsys):
    """The open-loop tutorial: its Python block records the open-loop twin (the rig) first."""
    monkeypatch.chdir(tmp_path)
    skipped = run_page(TUTORIALS / "open_loop.md")
    assert not skipped, skipped
    from piezotrack.io import read_trajectories

    (volts,) = read_trajectories(tmp_path / "path_volts.csv")
    assert np.isfinite(volts["voltage"]).all() and 0.0 <= volts["voltage"].min() <= volts["voltage"].max() <= 140.0
    assert (tmp_path / "ol.ptk").exists()


def test_presets_tutorial_commands_run(tmp_path, monkeypatch, capsys):
    from piezotrack.twin import presets

    monkeypatch.chdir(tmp_path)
    assert not run_page(TUTORIALS / "presets.md")
    printed = capsys.readouterr().out
    assert all(name in printed for name in presets.names())
    table = re.findall(r"^\| `(\w+)` \|", (TUTORIALS / "presets.md").read_text(encoding="utf-8"), re.M)
    assert sorted(table) == sorted(presets.names())  # the page's table lists every preset


def write_twin_path() -> None:
    """``path.csv`` in the current directory, as the twin tutorial writes it (its ``make_path.py``)."""
    (code,) = [text for kind, text in runnable(TUTORIALS / "twin.md") if kind == "python"]
    exec(compile(code, "twin.md (python block)", "exec"), {"__name__": "__tutorial__"})


@pytest.fixture
def tiny_tune_space(monkeypatch):
    """``piezotrack tune``'s search space and trial 0 at a few seconds a trial."""
    from piezotrack.sweep import tune as tune_module

    monkeypatch.setattr(
        tune_module,
        "SPACE",
        tune_module.TuneSpace(
            past_ms=(4.0,), future_ms=(4.0,), model_rate_hz=(500.0,), hidden=(4, 6), layers=(1,), epochs=(1,)
        ),
    )
    monkeypatch.setattr(
        tune_module,
        "DEFAULTS",
        {
            **tune_module.DEFAULTS,
            "past_ms": 4.0,
            "future_ms": 4.0,
            "model_rate_hz": 500.0,
            "hidden": 4,
            "layers": 1,
            "epochs": 1,
        },
    )


@pytest.fixture
def ray_extra():
    """Ray, or a skip without the extra (a failure with PIEZOTRACK_REQUIRE_EXTRAS=1, as in CI);
    the local instance the commands start is shut down afterwards."""
    if os.environ.get("PIEZOTRACK_REQUIRE_EXTRAS") == "1":
        import optuna  # noqa: F401
        import ray
    else:
        ray = pytest.importorskip("ray")
        pytest.importorskip("optuna")
    started = not ray.is_initialized()
    yield ray
    if started and ray.is_initialized():
        ray.shutdown()


def test_sweeps_tutorial_commands_run(tmp_path, monkeypatch, capsys, ray_extra, tiny_tune_space):
    """The sweeps tutorial on one local Ray CPU: the repository's tiny sweep (three trials),
    and tune at two trials of a tiny space."""
    import csv

    shutil.copytree(ROOT / "sweeps", tmp_path / "sweeps")  # the page runs from the repository's root
    monkeypatch.chdir(tmp_path)
    write_twin_path()
    assert not run_page(TUTORIALS / "sweeps.md")
    with open(tmp_path / "tiny_sweep" / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 3 * 2 and all(r["status"] == "ok" for r in rows)  # 3 trials x 2 sines
    assert (tmp_path / "tuned.ptk").exists() and (tmp_path / "tuned.defaults.ptk").exists()
    assert (tmp_path / "path_ref.csv").exists() and (tmp_path / "ss.npz").exists()


@pytest.fixture
def tiny_quick_reproduce(monkeypatch):
    """``reproduce --quick`` at the size of the experiment tests' tiny reproduction (seconds a model)."""
    from piezotrack.experiments import reproduce as experiment
    from piezotrack.experiments.reproduce import ReproduceSettings, TrainingSize
    from piezotrack.learn.features import FeatureSpec

    tiny = ReproduceSettings(
        closed=TrainingSize(3, 0.6, 1),
        open_loop=TrainingSize(3, 0.6, 1),
        comparison=TrainingSize(3, 0.5, 1),
        hidden=4,
        features=FeatureSpec("pos+vel", 2, 2, 10),
        seq_len=40,
        modelling_tests=1,
        periods=2,
        ilc_trials=2,
        rbf_trials=2,
        nurbs_duration_s=0.4,
        repeats=2,
        repeat_duration_s=0.4,
        pismc_cycles=2,
        threads=1,
        variant="tiny",
    )
    monkeypatch.setattr(experiment, "QUICK", tiny)
    return tiny


def test_paper_tutorial_commands_run(tmp_path, monkeypatch, capsys, tiny_quick_reproduce):
    """The paper tutorial; ``reproduce`` as ``--quick`` shrunk to the tiny reproduction."""
    monkeypatch.chdir(tmp_path)
    assert not run_page(TUTORIALS / "paper.md")
    for report in (
        "repro/report.md",
        "repro/report.html",
        "repro_paper/report.md",
        "features/features.md",
        "feas/feasibility.md",
    ):
        assert (tmp_path / report).exists(), report
    assert "mean (min" in (tmp_path / "repro_paper" / "report.md").read_text(encoding="utf-8")


@pytest.mark.slow
def test_the_reproduce_lines_of_the_paper_tutorial_run_at_quick_size(tmp_path, monkeypatch):
    """``reproduce`` at its real ``--quick`` size (two seeds for the page's three): about three
    minutes for both lines on a loaded 2-core machine, the fast tests' whole budget, so they
    run it at the tiny size instead."""
    monkeypatch.chdir(tmp_path)
    assert not run_page(TUTORIALS / "paper.md", only_commands={"reproduce"})
    assert (tmp_path / "repro" / "report.md").exists() and (tmp_path / "repro_paper" / "report.md").exists()
