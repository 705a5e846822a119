"""Argparse helpers shared by the subcommands, so the same flag reads the same everywhere.

* :func:`add_plant_option` — ``--plant FILE``, TOML overrides of the digital twin, and
  ``--set SECTION.KEY=VALUE`` (:func:`add_plant_settings_option`), one parameter over it;
  :func:`load_plant` turns them into a :class:`~piezotrack.twin.TwinPlant`.
* :func:`add_seed_option` — ``--seed N``.
* :func:`add_read_options` — ``--map THEIRS=OURS,...`` (a column mapping,
  :func:`piezotrack.io.parse_mapping`; ``args.map`` is a dict or None) and the other read options (``--columns``,
  ``--ignore``, ``--delimiter``, ``--decimal``, ``--time-unit``, ``--rate``,
  ``--units``) of every command that reads data files; :func:`read_options` turns
  them into a :class:`~piezotrack.io.ReadOptions`.
* :func:`positive_int`, :func:`positive_float`, :func:`non_negative_float` — argparse
  ``type=`` checks with messages that say what would be right (from :mod:`.checks`).
* :class:`HelpFormatter` — keeps the line breaks of a command's description and
  examples.

Examples
--------
>>> import argparse
>>> parser = argparse.ArgumentParser()
>>> add_plant_option(parser); add_seed_option(parser); add_read_options(parser)
>>> args = parser.parse_args(["--seed", "3", "--map", "t=time_s,y=actual_um"])
>>> args.seed, args.map, args.plant
(3, {'t': 'time_s', 'y': 'actual_um'}, None)
>>> load_plant(args).dt
0.0001
>>> args = parser.parse_args(["--set", "sensor.noise_rms_um=0.01", "--set", "sampling.rate_hz=5000"])
>>> config = load_plant_config(args)
>>> config.sensor.noise_rms_um, config.sampling.rate_hz
(0.01, 5000.0)
>>> load_plant_config(parser.parse_args(["--set", "sensor.noise=0.01"]))
Traceback (most recent call last):
...
piezotrack.errors.ConfigError: --set sensor.noise=0.01: unknown key sensor.noise; known keys of [sensor]: ...
>>> parser = argparse.ArgumentParser()
>>> add_read_options(parser)
>>> opts = read_options(parser.parse_args(["--columns", "i,time_s,actual_um", "--ignore", "i",
...                                        "--units", "actual=mm", "--time-unit", "ms"]))
>>> opts.columns, opts.ignore, dict(opts.units), opts.time_unit
(('i', 'time_s', 'actual_um'), ('i',), {'actual': 'mm'}, 'ms')
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, NamedTuple

from piezotrack.cli.checks import non_negative_float, positive_float, positive_int, whole_number_at_least
from piezotrack.errors import ConfigError

if TYPE_CHECKING:  # imported where used, so ``--help`` and ``plant show`` load neither numpy nor numba
    from piezotrack.io import ReadOptions
    from piezotrack.learn.training import TrainConfig
    from piezotrack.twin.config import PlantConfig
    from piezotrack.twin.plant import TwinPlant

__all__ = [
    "HelpFormatter",
    "add_command",
    "add_count_option",
    "add_input_files_option",
    "add_model_io_options",
    "add_output_file_option",
    "add_plant_option",
    "add_plant_settings_option",
    "add_progress_option",
    "add_ray_options",
    "add_read_options",
    "add_report_dir_option",
    "add_seed_option",
    "apply_plant_settings",
    "check_model_io",
    "flag_hint",
    "load_plant",
    "load_plant_config",
    "non_negative_float",
    "plant_setting",
    "plant_settings_words",
    "positive_float",
    "positive_int",
    "ray_settings",
    "read_desired",
    "read_options",
    "train_config",
]


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Keep the description's and epilog's own line breaks (for examples)."""


def add_command(
    subparsers: argparse._SubParsersAction, name: str, help: str, description: str, epilog: str | None = None
) -> argparse.ArgumentParser:
    """Add subcommand ``name``: its one-line ``help``, and its description and examples
    (``epilog``) with their line breaks kept."""
    return subparsers.add_parser(name, help=help, description=description, epilog=epilog, formatter_class=HelpFormatter)


def add_progress_option(parser: argparse.ArgumentParser, *, help: str = "no progress bars") -> None:
    """Add ``--no-progress`` (``args.no_progress``: bool)."""
    parser.add_argument("--no-progress", action="store_true", help=help)


def add_ray_options(parser: argparse.ArgumentParser, *, address_example: str) -> None:
    """Add ``--num-cpus N`` and ``--address ADDR`` (where the trials run on Ray) of ``sweep`` and ``tune``."""
    parser.add_argument(
        "--num-cpus",
        type=positive_int,
        default=None,
        metavar="N",
        help="CPUs of the local Ray instance, one trial each (default: all)",
    )
    parser.add_argument(
        "--address",
        default=None,
        metavar="ADDR",
        help=f"connect to an existing Ray cluster instead (e.g. {address_example})",
    )


def ray_settings(args: argparse.Namespace) -> dict[str, Any]:
    """The ``num_cpus`` and ``address`` keywords of the :func:`add_ray_options` flags."""
    return {"num_cpus": args.num_cpus, "address": args.address}


#: The training flags' ``dest``: each is the :class:`~piezotrack.learn.training.TrainConfig` field of that name.
TRAIN_FLAGS = ("epochs", "seq_len", "lr", "seed", "device", "threads")


def train_config(args: argparse.Namespace) -> TrainConfig:
    """The :class:`~piezotrack.learn.training.TrainConfig` of a training command's flags.

    A field whose flag the command lacks (``identify`` has no ``--lr``) keeps its default.
    """
    from piezotrack.learn.training import TrainConfig  # here, not at the top: parsing and --help load no torch

    return TrainConfig(**{name: getattr(args, name) for name in TRAIN_FLAGS if hasattr(args, name)})


def add_model_io_options(parser: argparse.ArgumentParser, *, made_by: str) -> None:
    """Add ``--model``, ``--desired IN``, ``--out OUT``, ``--allow-extrapolation`` and the read options
    of the commands that turn a desired trajectory into a model's output (``compensate``, ``feedforward``);
    ``made_by`` names the command that writes the model file (``train``, ``identify``)."""
    parser.add_argument("--model", required=True, help=f"model file from 'piezotrack {made_by}'")
    parser.add_argument("--desired", required=True, metavar="IN", help="CSV/.mat/.npz with time_s, desired_um")
    parser.add_argument("--out", required=True, metavar="OUT", help="CSV/.npz to write")
    parser.add_argument(
        "--allow-extrapolation",
        action="store_true",
        help="go outside what the model was fitted on: its training envelope or fitted range (with a warning)",
    )
    add_read_options(parser)
    g = parser.add_argument_group(
        "writing the output for the rig",
        "the output CSV in the units and layout your lab's software reads (names carry the units, so "
        "piezotrack reads it back as well), e.g. --write-units reference=mm --write-time-unit ms "
        "--write-delimiter ';' --write-decimal ,",
    )
    g.add_argument(
        "--write-units",
        type=_units,
        default=None,
        metavar="SIGNAL=UNIT,...",
        help="units of the written signals (positions m, mm, um, nm; voltages V, mV, kV)",
    )
    g.add_argument("--write-time-unit", choices=["s", "ms", "us"], default=None, help="unit of the time column")
    g.add_argument("--write-delimiter", choices=[",", ";", "tab"], default=None, help="field delimiter")
    g.add_argument("--write-decimal", choices=[".", ","], default=None, help="decimal separator")


def write_output(args: argparse.Namespace, trajectories: list, signals: list[str]) -> None:
    """Write a command's output trajectories to ``args.out``: in piezotrack's own layout, or in the
    units and layout the ``--write-*`` options ask for."""
    from piezotrack.io import write_trajectories

    asked = (args.write_units, args.write_time_unit, args.write_delimiter, args.write_decimal)
    if all(a is None for a in asked):
        write_trajectories(args.out, trajectories, signals=signals)
        return
    from piezotrack.io.lab_write import write_lab_csv

    write_lab_csv(
        args.out,
        trajectories,
        signals=signals,
        units=args.write_units or {},
        time_unit=args.write_time_unit or "s",
        delimiter=args.write_delimiter or ",",
        decimal=args.write_decimal or ".",
    )


def check_model_io(args: argparse.Namespace) -> None:
    """Refuse a missing ``--model`` or ``--desired`` file, or an ``--out`` that would overwrite either."""
    from piezotrack.cli.paths import check_inputs, check_output

    check_inputs({"--model": args.model, "--desired": args.desired})
    check_output(args.out, "--out", inputs=[args.desired, args.model])


def read_desired(args: argparse.Namespace, expected_rate_hz: float | None) -> list:
    """The trajectories of ``--desired`` (each with a ``desired`` signal), read with the read options."""
    from piezotrack.io import read_trajectories

    return read_trajectories(
        args.desired, options=read_options(args), required=("desired",), expected_rate_hz=expected_rate_hz
    )


def add_input_files_option(parser: argparse.ArgumentParser, flag: str, *, help: str, many: bool = False) -> None:
    """Add the required input ``flag FILE`` (``many``: ``FILE [FILE ...]``, a list) of a command that reads data."""
    parser.add_argument(flag, required=True, nargs="+" if many else None, metavar="FILE", help=help)


def add_output_file_option(parser: argparse.ArgumentParser, suffixes: Sequence[str]) -> None:
    """Add the required ``--out OUT`` of the commands that write one data file."""
    parser.add_argument(
        "--out", required=True, metavar="OUT", help=f"output file ({' or '.join(suffixes)}); overwritten if it exists"
    )


def add_report_dir_option(parser: argparse.ArgumentParser, *, help: str = "folder for the report") -> None:
    """Add the required ``--out DIR`` of the commands that write a report folder."""
    parser.add_argument("--out", required=True, metavar="DIR", help=help)


def _mapping(text: str) -> dict[str, str]:
    from piezotrack.io import parse_mapping

    try:
        return parse_mapping(text)
    except ConfigError as exc:  # argparse would replace the message by a generic one
        raise argparse.ArgumentTypeError(str(exc)) from None


def plant_words(plant: str | None) -> list[str]:
    """``--plant`` as a command line repeats it: a packaged preset by its name, any other file as given.

    :func:`plant_argument` turns a preset name into its packaged file; a report's
    "produced by" line should name the preset, which works on any install.

    >>> from piezotrack.twin import presets
    >>> plant_words(str(presets.path("paper"))), plant_words("my_stage.toml"), plant_words(None)
    (['--plant', 'paper'], ['--plant', 'my_stage.toml'], [])
    """
    if plant is None:
        return []
    from piezotrack.twin import presets

    for name in presets.names():
        if os.path.abspath(plant) == os.path.abspath(presets.path(name)):
            return ["--plant", name]
    return ["--plant", str(plant)]


def plant_argument(text: str) -> str:
    """``--plant``'s value: an existing file as given, a preset name as its packaged file.

    A path wins when a file of that name exists. A bare word (no folder, no
    suffix) that is no preset is refused here, listing the preset names; any
    other missing path is left to the command's file checks ("no such file").
    """
    from piezotrack.twin import presets

    if os.path.exists(text):
        return text
    if text in presets.names():
        return str(presets.path(text))
    if presets.looks_like_name(text):
        raise argparse.ArgumentTypeError(
            f"{text!r} is neither a file nor a preset; give a TOML file of twin overrides or one of "
            f"the presets {', '.join(presets.names())} (see 'piezotrack plant list')"
        )
    return text


def add_plant_option(parser: argparse.ArgumentParser) -> None:
    """Add ``--plant FILE|NAME`` (``args.plant``: a path or None) and ``--set SECTION.KEY=VALUE``
    (:func:`add_plant_settings_option`); see :func:`load_plant`."""
    parser.add_argument(
        "--plant",
        metavar="FILE|NAME",
        default=None,
        type=plant_argument,
        help="the digital twin: a preset name (reference, paper, short_stroke, long_stroke, slow_creep, "
        "reference_fast; "
        "'piezotrack plant list') or a TOML file overriding any subset of its parameters, e.g. a "
        "[sampling] table with rate_hz = 5000; unknown keys are errors (a file wins over a preset of "
        "the same name). Run 'piezotrack plant show' for every key with its unit and default. "
        "Default: the reference twin.",
    )
    add_plant_settings_option(parser)


class PlantSetting(NamedTuple):
    """One ``--set SECTION.KEY=VALUE``: the key, its value as TOML reads it, and the text as given."""

    section: str
    key: str
    value: Any
    text: str


def _toml_value(text: str) -> Any:
    """``text`` as the value of a TOML ``key = text`` line (a number, a boolean, a quoted string);
    anything TOML does not read as a value (a bare word such as ``pismc``) is that text."""
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover
        import tomli as tomllib
    try:
        return tomllib.loads(f"value = {text}")["value"]
    except tomllib.TOMLDecodeError:
        return text


def plant_setting(text: str) -> PlantSetting:
    """``--set``'s value: ``SECTION.KEY=VALUE``, the value read as a plant TOML file reads it.

    Only the form is checked here; whether the section and key exist and the value
    lies in its range is checked with the twin configuration's own validation
    when the plant is loaded (:func:`load_plant_config`).

    >>> plant_setting("sensor.noise_rms_um=0.01")[:3]
    ('sensor', 'noise_rms_um', 0.01)
    >>> plant_setting("controller.kind=pismc").value, plant_setting("sensor.delay_samples=5").value
    ('pismc', 5)
    >>> plant_setting("noise_rms_um=0.01")
    Traceback (most recent call last):
    ...
    argparse.ArgumentTypeError: 'noise_rms_um=0.01': give SECTION.KEY=VALUE, e.g. sensor.noise_rms_um=0.01 ...
    """
    key, equals, raw = text.partition("=")
    section, dot, name = key.strip().partition(".")
    if not (equals and dot and section and name and raw.strip()) or "." in name:
        raise argparse.ArgumentTypeError(
            f"{text!r}: give SECTION.KEY=VALUE, e.g. sensor.noise_rms_um=0.01 (a key of a plant TOML file; "
            "'piezotrack plant show' lists every section and key)"
        )
    return PlantSetting(section, name, _toml_value(raw.strip()), text)


def add_plant_settings_option(parser: argparse.ArgumentParser) -> None:
    """Add ``--set SECTION.KEY=VALUE`` (repeatable; ``args.plant_settings``: a list of
    :class:`PlantSetting`), applied over ``--plant`` by :func:`load_plant_config`.

    For a command with a ``--plant`` of its own; :func:`add_plant_option` adds both.
    """
    parser.add_argument(
        "--set",
        dest="plant_settings",
        metavar="SECTION.KEY=VALUE",
        action="append",
        type=plant_setting,
        default=[],
        help="set one parameter of the twin over --plant (or over the reference twin), as in a plant "
        "TOML file; repeatable, e.g. --set sensor.noise_rms_um=0.01 --set controller.kind=pismc. "
        "Unknown keys and values outside a key's range are errors, as in the file "
        "('piezotrack plant show' lists every key with its unit and default)",
    )


def plant_settings_words(args: argparse.Namespace) -> list[str]:
    """The ``--set`` options of ``args`` as a command line repeats them.

    >>> plant_settings_words(argparse.Namespace(plant_settings=[plant_setting("creep.a1=0.1")]))
    ['--set', 'creep.a1=0.1']
    """
    return [word for s in getattr(args, "plant_settings", None) or () for word in ("--set", s.text)]


def apply_plant_settings(config: PlantConfig, settings: Sequence[PlantSetting]) -> PlantConfig:
    """``config`` with the ``--set`` settings (a later one of the same key wins), validated as a
    plant file's keys are (:func:`piezotrack.twin.config.from_dict`).

    Raises
    ------
    ConfigError
        Naming the ``--set`` options, if a section or key is unknown (the message lists the
        known ones), a value has the wrong type or lies outside its range, or the loop they
        make is unstable.
    """
    if not settings:
        return config
    from piezotrack.twin.config import from_dict

    tables: dict[str, dict[str, Any]] = {}
    for s in settings:
        tables.setdefault(s.section, {})[s.key] = s.value
    try:
        return from_dict(tables, base=config)
    except ConfigError as exc:
        given = " ".join(f"--set {s.text}" for s in settings)
        raise ConfigError(f"{given}: {exc}", suggest=exc.suggest) from None


def add_count_option(
    parser: argparse.ArgumentParser | argparse._ArgumentGroup,
    flag: str,
    *,
    at_least: int,
    default: int | None,
    help: str,
) -> None:
    """Add ``flag N``: a whole number of at least ``at_least`` (runs, periods, retries, trajectories)."""
    parser.add_argument(flag, type=whole_number_at_least(at_least), default=default, metavar="N", help=help)


def add_seed_option(parser: argparse.ArgumentParser, *, default: int = 0, help: str | None = None) -> None:
    """Add ``--seed N`` (``args.seed``: an int >= 0)."""
    parser.add_argument(
        "--seed",
        metavar="N",
        type=whole_number_at_least(0),
        default=default,
        help=help or f"random seed (whole number >= 0); the same seed gives the same result (default: {default})",
    )


#: Library setting keywords whose flag's ``dest`` has another name (every other
#: keyword is its flag's ``dest``, e.g. ``time_unit`` -> ``--time-unit``).
DEST_OF_SETTING = {"rate_hz": "rate", "mapping": "map", "resample_hz": "resample"}

#: The read options' flags (:func:`add_read_options`), for messages given before a
#: parser exists (argparse ``type=`` checks).
READ_FLAGS = {
    "mapping": "--map",
    "columns": "--columns",
    "ignore": "--ignore",
    "delimiter": "--delimiter",
    "decimal": "--decimal",
    "time_unit": "--time-unit",
    "rate_hz": "--rate",
    "units": "--units",
    "resample_hz": "--resample",
    "axis": "--axis",
}


def _shell_word(value: str) -> str:
    """``value`` as one shell word: quoted when it holds spaces, brackets or other shell
    characters (``'Time [ms]=time_ms'``), as given otherwise (``actual=mm``, ``';'``)."""
    import shlex

    if not value or (len(value) > 1 and value.startswith("'") and value.endswith("'")):
        return value
    return shlex.quote(value)


def _flags_of(parser: argparse.ArgumentParser) -> dict[str, str]:
    """``dest`` -> the long option string, for ``parser`` and its subcommands' parsers."""
    flags: dict[str, str] = {}
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                for dest, flag in _flags_of(sub).items():
                    flags.setdefault(dest, flag)
        elif action.option_strings:
            flags.setdefault(action.dest, max(action.option_strings, key=len))
    return flags


def flag_hint(suggest: dict[str, str], parser: argparse.ArgumentParser | None = None) -> str | None:
    """The command-line form of an error's ``suggest`` (setting keyword -> example value).

    Parameters
    ----------
    suggest : dict of str to str
        :attr:`piezotrack.errors.PiezotrackError.suggest`; an empty value is a switch.
    parser : argparse.ArgumentParser, optional
        The running command's parser: a keyword is translated to the flag whose
        ``dest`` is the keyword (or :data:`DEST_OF_SETTING`'s name for it), and a
        keyword the command has no flag for is left out. None: the read options
        only (:data:`READ_FLAGS`).

    Returns
    -------
    str or None
        e.g. ``"on the command line: --units actual=mm"``; None when nothing is left.

    Examples
    --------
    >>> flag_hint({"units": "actual=mm", "no_such_setting": "1"})
    'on the command line: --units actual=mm'
    >>> parser = argparse.ArgumentParser(); _ = parser.add_argument("--allow-extrapolation")
    >>> flag_hint({"allow_extrapolation": ""}, parser)
    'on the command line: --allow-extrapolation'
    """
    if parser is None:
        flags = {key: READ_FLAGS[key] for key in suggest if key in READ_FLAGS}
    else:
        known = _flags_of(parser)
        flags = {key: known[DEST_OF_SETTING.get(key, key)] for key in suggest if DEST_OF_SETTING.get(key, key) in known}
    parts = [f"{flag} {_shell_word(suggest[key])}".rstrip() for key, flag in flags.items()]
    return f"on the command line: {', '.join(parts)}" if parts else None


def _units(text: str) -> dict[str, str]:
    from piezotrack.io import ReadOptions
    from piezotrack.io.layout import parse_units

    try:
        return dict(ReadOptions(units=parse_units(text)).units)
    except ConfigError as exc:
        hint = flag_hint(exc.suggest)
        raise argparse.ArgumentTypeError(f"{exc}; {hint}" if hint else str(exc)) from None


READ_OPTIONS_HELP = """\
reading files in other layouts (CSV/.txt/.tsv/.dat, .mat, .npz, .h5/.hdf5):
  --columns index,time_s,reference_um,actual_um   a headerless file's columns
  --ignore index           or --ignore 1: leave a column out (name or number)
  --delimiter ';'          ',', ';', tab or whitespace (default: detected)
  --decimal ,              decimal comma (detected with ';' or tab delimiters)
  --time-unit ms           the time column is in ms (or us)
  --rate 5000              no time column: samples at 5 kHz from 0 s
  --units actual=mm,reference=mm,voltage=mV       converted to µm and V
  --map /run1/t=time_s,/run1/y=actual_um          HDF5 datasets by path
  --map 'Position [mm]=actual_mm'                 a name with its unit
  --resample 10000         time steps vary: interpolate linearly onto 10 kHz
  --axis 1                 signals of several axes (n x 3): read axis 1 (from 0)
Units in the names are read: 'Time [ms]', 'actual (mm)', 'time/ms'.
Check what piezotrack reads with 'piezotrack inspect FILE [these options]';
every layout is described in docs/file_formats.md."""


def add_read_options(parser: argparse.ArgumentParser) -> None:
    """Add ``--map`` and every other read option; :func:`read_options` reads them back."""
    group = parser.add_argument_group("reading data files", READ_OPTIONS_HELP)
    group.add_argument(
        "--map",
        metavar="THEIRS=OURS,...",
        type=_mapping,
        default=None,
        help="read data files whose columns (variables) have other names, mapping "
        "them to ours: e.g. --map 't=time_s,y_meas=actual_um'. Ours are time_s, "
        "desired_um, reference_um, actual_um, true_um, voltage_V, trajectory, or a "
        "signal with its unit (actual_mm, voltage_mV, time_ms). In HDF5 files name "
        "datasets by path: --map /run1/t=time_s,/run1/y=actual_um.",
    )
    group.add_argument(
        "--columns",
        metavar="NAME,...",
        default=None,
        help="names of the columns of a file without a header row, in order, e.g. "
        "--columns index,time_s,reference_um,actual_um (if the first row is all numbers "
        "it is data; otherwise its names are replaced)",
    )
    group.add_argument(
        "--ignore",
        metavar="NAME|N,...",
        default=None,
        help="columns to leave out, by name or 1-based number, e.g. --ignore index or "
        "--ignore 1. Text columns nothing maps are left out anyway.",
    )
    group.add_argument(
        "--delimiter",
        metavar="D",
        default=None,
        help="field delimiter of a text file: ',', ';', tab or whitespace (default: detected from the first rows)",
    )
    group.add_argument(
        "--decimal",
        choices=[".", ","],
        metavar="SEP",
        default=None,
        help="decimal separator: '.' or ',' (default: ',' where the delimiter is not a comma and fields look like 1,5)",
    )
    group.add_argument(
        "--time-unit",
        choices=["s", "ms", "us"],
        metavar="UNIT",
        default=None,
        help="unit of the time column: s, ms or us (default s, or what its name says: time_ms)",
    )
    group.add_argument(
        "--rate",
        metavar="HZ",
        type=positive_float,
        default=None,
        help="sample rate, Hz: for a file without a time column (time then starts at "
        "0 s); with a time column both must agree, e.g. --rate 10000",
    )
    group.add_argument(
        "--units",
        metavar="SIGNAL=UNIT,...",
        type=_units,
        default=None,
        help="units in the file, converted to µm and V on reading, e.g. --units "
        "actual=mm,reference=mm,voltage=mV; positions m, mm, um, nm; voltages V, mV, kV. "
        "Values no piezo stage produces (a position below 1 nm or above 100 mm, a "
        "voltage above 10 kV) are refused with the unit they look like.",
    )
    group.add_argument(
        "--resample",
        metavar="HZ",
        type=positive_float,
        default=None,
        help="resample each trajectory onto a uniform grid at HZ by linear interpolation, "
        "from its first time to its last, for logs whose time steps vary (e.g. 12-16 ms); "
        "a warning says from which steps to which. Gaps over 5 median steps are refused.",
    )
    group.add_argument(
        "--axis",
        metavar="N",
        type=whole_number_at_least(0),
        default=None,
        help="for .mat/.npz/HDF5 signals of several axes (an n x 3 array): read axis N, "
        "counted from 0; a model serves one axis",
    )


def read_options(args: argparse.Namespace) -> ReadOptions:
    """The :class:`~piezotrack.io.ReadOptions` of :func:`add_read_options`'s flags.

    Raises
    ------
    ConfigError
        If the options contradict each other or name an unknown unit.
    """
    from piezotrack.io import ReadOptions

    delimiter = getattr(args, "delimiter", None)
    return ReadOptions(
        mapping=getattr(args, "map", None) or {},
        columns=getattr(args, "columns", None),
        ignore=getattr(args, "ignore", None),
        delimiter=delimiter,
        decimal=getattr(args, "decimal", None),
        time_unit=getattr(args, "time_unit", None),
        rate_hz=getattr(args, "rate", None),
        units=getattr(args, "units", None) or {},
        resample_hz=getattr(args, "resample", None),
        axis=getattr(args, "axis", None),
    )


def load_plant_config(args: argparse.Namespace) -> PlantConfig:
    """The twin configuration of ``args.plant`` (a TOML file or a preset name; the reference twin when None)
    with the ``--set`` settings of ``args.plant_settings`` over it (:func:`apply_plant_settings`).

    A path wins when a file of that name exists (see
    :func:`piezotrack.twin.presets.load`). Only the configuration is read (no
    numba): ``plant show`` prints it without building the twin.

    Raises
    ------
    ConfigError
        If the file cannot be read, is not valid TOML, or has an unknown key
        or impossible value, or the name is neither a file nor a preset (the
        message lists the presets), or a ``--set`` is refused.
    """
    return apply_plant_settings(_plant_file_config(args), getattr(args, "plant_settings", None) or ())


def _plant_file_config(args: argparse.Namespace) -> PlantConfig:
    """The twin configuration of ``args.plant`` alone (see :func:`load_plant_config`)."""
    from piezotrack.twin import presets
    from piezotrack.twin.config import load_config

    path = getattr(args, "plant", None)
    if path is None:
        return load_config(None)
    path = os.fspath(path)
    if not os.path.isfile(path):
        if path in presets.names():
            return presets.load(path)
        if presets.looks_like_name(path):
            raise ConfigError(
                f"--plant {path}: neither a file nor a preset; give a TOML file of twin overrides or "
                f"one of the presets {', '.join(presets.names())} (see 'piezotrack plant list')"
            )
        raise ConfigError(
            f"--plant {path}: no such file; give a TOML file of twin overrides "
            "(see 'piezotrack plant show') or a preset name ('piezotrack plant list')"
        )
    try:
        return load_config(path)
    except OSError as exc:
        raise ConfigError(f"--plant {path}: cannot be read ({exc})") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"--plant {path}: is not UTF-8 TOML text ({exc})") from None


def load_plant(args: argparse.Namespace) -> TwinPlant:
    """The twin of ``args.plant`` (see :func:`load_plant_config`).

    Raises
    ------
    ConfigError
        As :func:`load_plant_config`.
    """
    from piezotrack.twin.plant import TwinPlant

    return TwinPlant(load_plant_config(args))
