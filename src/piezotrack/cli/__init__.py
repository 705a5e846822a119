"""The ``piezotrack`` command line: a thin layer over the library.

Each subcommand lives in its own module with ``register(subparsers)``, which
adds its parser and sets ``func`` to a function taking the parsed arguments
and returning an exit code. Library errors become a one-line message and
exit code 2; nothing here is imported by the library.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import logging
import sys
import textwrap

from piezotrack import __version__
from piezotrack.errors import PiezotrackError

#: Subcommand modules (a module absent from this checkout is left out, see :func:`available_commands`).
COMMAND_MODULES = [
    "piezotrack.cli.plant_cmd",
    "piezotrack.cli.simulate_cmd",
    "piezotrack.cli.excite_cmd",
    "piezotrack.cli.evaluate_cmd",
    "piezotrack.cli.inspect_cmd",
    "piezotrack.cli.feasibility_cmd",
    "piezotrack.cli.characterize_cmd",
    "piezotrack.cli.train_cmd",
    "piezotrack.cli.validate_cmd",
    "piezotrack.cli.compensate_cmd",
    "piezotrack.cli.refine_cmd",
    "piezotrack.cli.identify_cmd",
    "piezotrack.cli.feedforward_cmd",
    "piezotrack.cli.demo_cmd",
    "piezotrack.cli.features_compare_cmd",
    "piezotrack.cli.export_cmd",
    "piezotrack.cli.bench_cmd",
    "piezotrack.cli.reproduce_cmd",
    "piezotrack.cli.sweep_cmd",
    "piezotrack.cli.tune_cmd",
]

#: The commands by workflow, in the order ``piezotrack --help`` lists them; a registered
#: command in no group is listed under "other".
COMMAND_GROUPS: dict[str, tuple[str, ...]] = {
    "on a real rig": (
        "inspect",
        "excite",
        "train",
        "validate",
        "compensate",
        "refine",
        "evaluate",
        "characterize",
        "identify",
        "feedforward",
        "export",
        "bench",
    ),
    "on the twin": ("simulate", "plant", "feasibility"),
    "the paper's experiments": ("demo", "reproduce", "features-compare"),
    "at scale, on Ray": ("sweep", "tune"),
}

DESCRIPTION = """\
Learned trajectory tracking control (Closed-LSTM) for closed-loop piezoelectric
actuators, on a digital twin or on your rig's recordings."""

#: The first command to run.
START_HERE = "start here: piezotrack demo --out demo-report   (the whole method on the twin)"

EPILOG = """\
Units: positions in µm, voltages in V, time in s. Data files are CSV with a
header row (time_s, desired_um, reference_um, actual_um, true_um, voltage_V,
trajectory), MATLAB .mat, .npz or HDF5; other layouts (no header, ';' and
decimal commas, ms, mm, mV, no time column) are read with the read options
(--columns, --units, --rate, ...): check with 'piezotrack inspect FILE'.
Run 'piezotrack COMMAND --help' for details.
"""


def _only_module(argv: list[str] | None) -> list[str] | None:
    """The one command module ``argv`` runs, so only it is imported (``inspect`` then
    starts without torch); None when the arguments name no known command.

    Command ``NAME`` lives in module ``piezotrack.cli.NAME_cmd``, its dashes as
    underscores (``features-compare``: ``features_compare_cmd``).
    """
    args = sys.argv[1:] if argv is None else argv
    first = next((a for a in args if not a.startswith("-")), None)
    name = f"piezotrack.cli.{first.replace('-', '_')}_cmd" if first else None
    return [name] if name in COMMAND_MODULES else None


def build_parser(modules: list[str] | None = None) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="piezotrack", description=DESCRIPTION, epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--version", action="version", version=f"piezotrack {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress details")
    sub = parser.add_subparsers(
        dest="command", metavar="COMMAND", help="run 'piezotrack COMMAND --help' for its options"
    )
    for name in modules or available_commands():
        importlib.import_module(name).register(sub)
    # The commands are listed by workflow in the description, not in argparse's one flat list.
    one_lines = {action.dest: action.help for action in sub._choices_actions}
    sub._choices_actions.clear()
    parser.description = "\n\n".join([DESCRIPTION, START_HERE, grouped_commands(one_lines)])
    return parser


def grouped_commands(one_lines: dict[str, str]) -> str:
    """The commands of ``one_lines`` (name: one-line help) under the headings of
    :data:`COMMAND_GROUPS`, one per line; groups with none of them are left out.

    >>> print(grouped_commands({"demo": "the main job", "mine": "a new command"}))
    the paper's experiments:
      demo              the main job
    <BLANKLINE>
    other:
      mine              a new command
    """
    grouped = [name for names in COMMAND_GROUPS.values() for name in names]
    groups = {**COMMAND_GROUPS, "other": tuple(n for n in one_lines if n not in grouped)}
    blocks = []
    for title, names in groups.items():
        lines = [
            textwrap.fill(one_lines[name], 79, initial_indent=f"  {name:<17} ", subsequent_indent=" " * 20)
            for name in names
            if name in one_lines
        ]
        if lines:
            blocks.append("\n".join([f"{title}:", *lines]))
    return "\n\n".join(blocks)


def available_commands() -> list[str]:
    """The entries of :data:`COMMAND_MODULES` that exist in this installation.

    A module that is absent from the package (a command not built in this
    checkout) is left out; one that exists but fails to import is an error
    (raised when the parser is built), never silently dropped.
    """
    return [name for name in COMMAND_MODULES if importlib.util.find_spec(name) is not None]


def main(argv: list[str] | None = None) -> int:
    parser = build_parser(_only_module(argv))
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING, format="%(levelname)s: %(message)s")
    if not getattr(args, "func", None):
        parser.print_help()
        return 1
    try:
        return int(args.func(args) or 0)
    except PiezotrackError as exc:
        print(f"piezotrack {args.command}: error: {exc}", file=sys.stderr)
        hint = _flag_hint(parser, args.command, exc)
        if hint:
            print(f"piezotrack {args.command}: {hint}", file=sys.stderr)
        return 2
    except OSError as exc:  # FileNotFoundError, PermissionError, IsADirectoryError, ...
        print(f"piezotrack {args.command}: error: {_os_message(exc)}", file=sys.stderr)
        return 2


def _flag_hint(parser: argparse.ArgumentParser, command: str, exc: PiezotrackError) -> str | None:
    """The flags of ``command`` that set what ``exc.suggest`` names (None if none do)."""
    suggest = getattr(exc, "suggest", None)
    if not suggest:
        return None
    from piezotrack.cli.options import flag_hint

    subparsers = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    command_parser = subparsers[0].choices.get(command) if subparsers else None
    return flag_hint(suggest, command_parser) if command_parser is not None else None


def _os_message(exc: OSError) -> str:
    """One line for an OSError: what failed, on which path."""
    reason = exc.strerror or type(exc).__name__
    if exc.filename is not None:
        where = str(exc.filename)
        if getattr(exc, "filename2", None):
            where += f" -> {exc.filename2}"
        return f"{where}: {reason}"
    return str(exc) or reason


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
