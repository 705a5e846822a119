"""The commands of the twin and rig tutorials run, at reduced size.

Each tutorial's runnable parts are its fenced blocks marked ``console`` (lines
``$ piezotrack ...``, a trailing backslash continuing a line) and ``python``
blocks with a ``title`` (``python title="make_path.py"``); other blocks are
illustrations. They run in order, in one temporary directory, through
:func:`piezotrack.cli.main`, with the sizes of :data:`SMALL` put in place of
the page's (the page shows the defaults).
"""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import numpy as np
import pytest

from piezotrack.cli import available_commands, build_parser, main

DOCS = Path(__file__).resolve().parents[2] / "docs"

#: Options set for each command, replacing the page's value (or added): small data, few epochs.
SMALL: dict[str, dict[str, str | None]] = {
    "excite": {"--count": "6", "--duration": "1.5"},
    "train": {"--epochs": "2", "--threads": "1", "--no-progress": None},
    "demo": {"--quick": None, "--epochs": "2", "--no-progress": None},
}

#: A count the page gives that is already smaller than SMALL's is kept.
KEEP_SMALLER = {"--count"}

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
    sub = next(a for a in build_parser()._actions if a.__class__.__name__ == "_SubParsersAction")
    known = set(sub.choices[argv[0]]._option_string_actions)
    unknown = flags - known
    if unknown:
        assert unknown <= PENDING_OPTIONS, f"piezotrack {argv[0]}: unknown options {sorted(unknown)}"
        return f"piezotrack {argv[0]} {sorted(unknown)} not in this installation yet"
    return None


def run_page(page: Path, skip_commands: set[str] = frozenset()) -> list[str]:
    """Run the page's parts in the current directory; the lines skipped, with why."""
    skipped = []
    for kind, text in runnable(page):
        if kind == "python":
            exec(compile(text, f"{page.name} (python block)", "exec"), {"__name__": "__tutorial__"})
            continue
        argv = shlex.split(text)
        assert argv[0] == "piezotrack", text
        argv = argv[1:]
        if argv[0] in skip_commands:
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


def test_the_tutorials_have_runnable_parts():
    assert len([k for k, _ in runnable(DOCS / "tutorials" / "twin.md") if k == "console"]) >= 8
    assert [k for k, _ in runnable(DOCS / "tutorials" / "twin.md")].count("python") == 1
    rig = [shlex.split(t)[1] for k, t in runnable(DOCS / "tutorials" / "closed_loop_rig.md") if k == "console"]
    for command in ("inspect", "excite", "train", "validate", "compensate", "export"):
        assert command in rig, command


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
