"""Commands import only what they use: the light ones start without torch (and numba),
and parsing and ``--help`` of every command load neither torch, ONNX nor numba."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from piezotrack.io import write_trajectories
from piezotrack.trajectory import Trajectory

#: The heavy modules the probe reports.
HEAVY = ("torch", "numba", "scipy", "onnx", "onnxruntime", "h5py", "matplotlib")

#: Modules that parsing and ``--help`` must not load (seconds of import, or numba compiling the twin).
HELP_FORBIDDEN = {"torch", "onnx", "onnxruntime", "numba"}

#: Commands checked apart from the rest, with the top-level ``piezotrack --help`` (which
#: imports every command's module): none left, all are light.
NOT_YET_LIGHT: set[str] = set()

#: Runs in a fresh interpreter. Runs ``piezotrack ARGV`` in a forked child per ARGV, so that
#: each starts from the light state of a fresh process, and prints [[ARGV, result], ...] as
#: JSON. With ARGVS None it runs ``piezotrack --help``, whose child (which has built every
#: command's parser) then lists the registered commands, nested ones such as ``plant show``
#: too, and runs ``piezotrack COMMAND --help`` for each.
PROBE = """\
import argparse, io, json, os, sys
from piezotrack.cli import build_parser, main

HEAVY = {heavy!r}
PRELOAD = {preload!r}
ARGVS = {argvs!r}


def in_child(job):
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:
        os.close(read)
        try:
            result = job()
        except BaseException as exc:
            result = {{"error": repr(exc)}}
        with os.fdopen(write, "w") as pipe:
            json.dump(result, pipe)
        os._exit(0)
    os.close(write)
    with os.fdopen(read) as pipe:
        text = pipe.read()
    os.waitpid(pid, 0)
    return json.loads(text)


def commands():
    found = []

    def walk(parser, prefix):
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for name, sub in action.choices.items():
                    found.append([*prefix, name, "--help"])
                    walk(sub, [*prefix, name])

    walk(build_parser(), [])
    return found


def run(argv, listing=False):
    def job():
        exec(PRELOAD)
        out = io.StringIO()
        sys.stdout = out
        try:
            rc = main(argv)
        except SystemExit as exc:
            rc = exc.code
        finally:
            sys.stdout = sys.__stdout__
        result = {{"rc": rc, "out": out.getvalue()[:200], "loaded": [m for m in HEAVY if m in sys.modules]}}
        return {{**result, "commands": commands()}} if listing else result
    return job


if ARGVS is None:
    top = in_child(run(["--help"], listing=True))
    results = [[["--help"], top]] + [[argv, in_child(run(argv))] for argv in top.pop("commands")]
else:
    results = [[argv, in_child(run(argv))] for argv in ARGVS]
sys.stdout.write("\\n" + json.dumps(results))
"""


def probe(argvs=None, preload=""):
    """``piezotrack ARGV`` for each ARGV (default: ``--help`` of every registered command, and
    of none), each from the state of a fresh interpreter: {"piezotrack ARGV": result}, where
    result holds "rc", "out" (the start of stdout) and "loaded" (the :data:`HEAVY` modules)."""
    if not hasattr(os, "fork"):
        pytest.skip("the probe forks a child per command (POSIX only)")
    code = PROBE.format(heavy=HEAVY, preload=preload, argvs=argvs)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    return {" ".join(["piezotrack", *argv]): result for argv, result in json.loads(out.splitlines()[-1])}


def one(argv, preload=""):
    """(exit code, heavy modules loaded) of ``piezotrack ARGV`` in a fresh interpreter."""
    result = probe([argv], preload)[" ".join(["piezotrack", *argv])]
    return result["rc"], set(result["loaded"])


@pytest.fixture
def run_file(tmp_path):
    t = np.arange(200) * 1e-3
    desired = 30 + 30 * np.sin(2 * np.pi * 5 * t)
    path = tmp_path / "run.csv"
    write_trajectories(path, [Trajectory(1e-3, {"desired": desired, "actual": desired + 0.1})])
    return str(path)


def test_plant_show_imports_neither_torch_nor_numba():
    rc, loaded = one(["plant", "show"])
    assert rc == 0
    assert loaded.isdisjoint({"torch", "numba", "scipy"}), loaded


def test_evaluate_does_not_import_torch(run_file):
    rc, loaded = one(["evaluate", "--desired", run_file, "--actual", run_file])
    assert rc == 0
    assert "torch" not in loaded, loaded


def test_the_probe_sees_torch_and_numba_when_they_are_loaded():
    """The checks here can fail: the probe reports torch and numba once something imported them."""
    rc, loaded = one(["plant", "show", "--help"], preload="import torch" + chr(10) + "import numba")
    assert rc == 0
    assert {"torch", "numba"} <= loaded, loaded


# --------------------------------------------------------------------------- --help of every command


def pending(command):
    """Whether ``command`` (``piezotrack ARGV --help``) is one of :data:`NOT_YET_LIGHT` or the top-level help."""
    words = command.split()[1:-1]
    return not words or words[0] in NOT_YET_LIGHT


@pytest.fixture(scope="module")
def every_help():
    return probe()


def test_every_registered_command_is_probed(every_help):
    """The probe found the commands (the nested ones too) and each printed its help."""
    names = {command.removeprefix("piezotrack ").removesuffix("--help").strip() for command in every_help}
    assert {"", "train", "compensate", "identify", "export", "features-compare", "plant show"} <= names
    assert len(every_help) >= 19, sorted(every_help)
    for command, result in every_help.items():
        usage = "usage: " + command.removesuffix(" --help")
        assert result.get("rc") == 0 and result["out"].startswith(usage), (command, result)


def test_help_of_every_command_loads_neither_torch_onnx_nor_numba(every_help):
    heavy = {
        command: sorted(HELP_FORBIDDEN & set(r["loaded"]))
        for command, r in every_help.items()
        if HELP_FORBIDDEN & set(r["loaded"]) and not pending(command)
    }
    assert not heavy, f"{heavy}: import these inside the command's run(), not at the top of its module"


def test_help_of_the_top_level_is_light(every_help):
    heavy = {c: r["loaded"] for c, r in every_help.items() if HELP_FORBIDDEN & set(r["loaded"]) and pending(c)}
    assert not heavy, heavy


# --------------------------------------------------------------------------- the top level


BUILD_PARSER = """\
import sys
import piezotrack.cli
piezotrack.cli.build_parser()
print(sorted(m for m in {heavy!r} if m in sys.modules))
"""


def test_building_the_whole_parser_imports_neither_scipy_nor_torch():
    """``piezotrack --help`` builds every command's parser: none of them may load scipy
    (about 1.5 s of import through piezotrack.trajectories.excitation) or torch."""
    code = BUILD_PARSER.format(heavy=HEAVY)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]", out


def test_the_top_level_help_groups_the_commands_by_workflow():
    from piezotrack.cli import COMMAND_GROUPS, available_commands, build_parser

    text = build_parser().format_help()
    assert "start here: piezotrack demo" in text
    registered = {
        name.removeprefix("piezotrack.cli.").removesuffix("_cmd").replace("_", "-") for name in available_commands()
    }
    for title in COMMAND_GROUPS:
        assert f"\n{title}:\n" in text
    listed = {line.split()[0] for line in text.splitlines() if line.startswith("  ") and not line.startswith("   ")}
    assert registered <= listed, registered - listed
    # each command is listed once, in the group of its workflow
    assert text.index("\n  inspect ") < text.index("\non the twin:\n") < text.index("\n  simulate ")
    assert text.index("\n  demo ") < text.index("\n  sweep ")
