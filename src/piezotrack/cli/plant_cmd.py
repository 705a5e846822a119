"""``piezotrack plant show`` and ``plant list``: the twin's configuration, with units, and its presets.

The output is TOML: saved to a file and edited, it is a valid ``--plant``
file for every other subcommand (keep only the keys you change, if you like).
"""

from __future__ import annotations

import argparse

from piezotrack.cli.options import HelpFormatter, add_command, add_plant_option, load_plant_config
from piezotrack.cli.paths import check_inputs
from piezotrack.twin.config import show

DESCRIPTION = """\
Inspect the digital twin's configuration.

  show   print every parameter of the twin as TOML, one key per line with its
         unit and meaning in a comment ([V], [µm], [N], [s], [Hz]); with --plant,
         the defaults overridden by that file (which is validated first), or
         the preset of that name.
  list   the named presets, one line each: name, stage class and the source
         of its parameters.

The printed text is itself a valid --plant file.
"""

EXAMPLES = """\
examples:
  piezotrack plant show                      the reference twin
  piezotrack plant show --plant rig.toml     the reference twin with rig.toml's overrides
  piezotrack plant show --plant paper        the preset calibrated to the paper's rig
  piezotrack plant list                      the presets, with their stage classes and sources
  piezotrack plant show > mine.toml          a starting point for your own overrides
"""


ONE_LINE = "show the digital twin's configuration (every parameter with its unit) or list its presets"


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = add_command(subparsers, "plant", ONE_LINE, DESCRIPTION, EXAMPLES)
    actions = parser.add_subparsers(dest="plant_action", metavar="ACTION")
    show_parser = actions.add_parser(
        "show",
        help="print the complete configuration as TOML with units",
        description="Print the twin's complete configuration as TOML, every key with its "
        "unit and meaning in a comment. The output is a valid --plant file.",
        epilog=EXAMPLES,
        formatter_class=HelpFormatter,
    )
    add_plant_option(show_parser)
    show_parser.set_defaults(func=run_show)
    list_parser = actions.add_parser(
        "list",
        help="list the named presets (name, stage class, source of its parameters)",
        description="List the named twin presets that --plant accepts: one line each with the "
        "name, the stage class and the source of its parameters.",
        epilog=EXAMPLES,
        formatter_class=HelpFormatter,
    )
    list_parser.set_defaults(func=run_list)
    parser.set_defaults(func=lambda args: _usage(parser))


def _usage(parser: argparse.ArgumentParser) -> int:
    parser.print_help()
    return 1


def run_show(args: argparse.Namespace) -> int:
    check_inputs({"--plant": args.plant})
    print(show(load_plant_config(args)), end="")
    return 0


def run_list(args: argparse.Namespace) -> int:
    from piezotrack.twin import presets

    names = presets.names()
    width = max(len(n) for n in names) + 1
    for name in names:
        entry = presets.info(name)
        print(f"{name:<{width}}{entry.stage_class}; source: {entry.source}")
    return 0
