"""``piezotrack evaluate``: tracking error figures of a recording against its desired trajectory.

The figures are :func:`piezotrack.analysis.metrics.tracking_errors` (the paper's
Eqs. 18–20) of the recording's ``actual_um`` (or ``true_um``) against the
desired file's ``desired_um``, trajectory by trajectory.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os

from piezotrack.analysis.metrics import TrackingErrors, tracking_errors
from piezotrack.cli.options import (
    add_command,
    add_input_files_option,
    add_read_options,
    non_negative_float,
    read_options,
)
from piezotrack.cli.paths import check_inputs
from piezotrack.errors import DataError
from piezotrack.io import ReadOptions, read_trajectories
from piezotrack.trajectory import Trajectory, column_name

log = logging.getLogger(__name__)

#: Relative tolerance on the two files' sample times.
RATE_RTOL = 1e-6

DESCRIPTION = """\
Print the tracking errors of a recording against the desired trajectory:
  emax_um        max |y - yd|, µm
  erms_um        root mean square of y - yd, µm
  eaver_percent  mean of |y - yd| / |yd| in %, over samples with |yd| > 0.1 µm
                 (null in JSON when there are none)
where yd is the desired file's desired_um column and y the recording's
actual_um (the measured position) or, with --true, true_um (the twin's
noise-free position).

Files are CSV (header row: time_s, desired_um, actual_um, ..., trajectory),
MATLAB .mat or .npz, or any layout the read options describe; --desired and
--actual may name the same file. The read options (--map, --units, ...) apply
to both files; --desired-map, --desired-units, ... (every read option with
desired- or actual- in front) apply to one file only and replace the shared
option there, so a lab file can be scored against piezotrack's own output.
Both must
have the same sample rate and, trajectory by trajectory, the same number of
samples. With several trajectories (a trajectory id column), each is
evaluated on its own and paired by id; a desired file with a single
trajectory is compared with every trajectory of the recording.

Output: a table, one row per trajectory. With --json, nothing but JSON on
stdout: for one trajectory the object
  {"emax_um": ..., "erms_um": ..., "eaver_percent": ...}
and for several, one such object per line with a "trajectory" id first.
"""

EXAMPLES = """\
examples:
  piezotrack evaluate --desired sine.csv --actual sine_run.csv
  piezotrack evaluate --desired run.csv --actual run.csv --skip 0.1 --json
  piezotrack evaluate --desired tests.csv --actual tests_run.csv --true
  piezotrack evaluate --desired lab.csv --desired-map t=time_s,yd=desired_um --actual run.csv
"""


ONE_LINE = "tracking errors (emax, erms, eaver) of a recording against the desired trajectory"


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = add_command(subparsers, "evaluate", ONE_LINE, DESCRIPTION, EXAMPLES)
    add_input_files_option(
        parser, "--desired", help="file with the desired trajectory: time_s, desired_um (.csv, .mat or .npz)"
    )
    add_input_files_option(
        parser,
        "--actual",
        help="file with the recording: time_s, actual_um (or true_um with --true); may be the --desired file",
    )
    parser.add_argument(
        "--skip",
        type=non_negative_float,
        default=0.0,
        metavar="S",
        help="leave out the first S seconds of every trajectory, a settling interval (default: 0)",
    )
    parser.add_argument(
        "--true", action="store_true", help="evaluate true_um (the twin's noise-free position) instead of actual_um"
    )
    parser.add_argument(
        "--json", action="store_true", help="print JSON only (one object, or one per line with several trajectories)"
    )
    add_read_options(parser)
    _add_per_file_read_options(parser)
    parser.set_defaults(func=run)


#: The two files ``evaluate`` reads, by the flag that names each.
FILES = ("desired", "actual")


def _read_actions() -> list[argparse.Action]:
    """The actions :func:`add_read_options` adds (``--map``, ``--units``, ...), from a scratch parser."""
    scratch = argparse.ArgumentParser(add_help=False)
    add_read_options(scratch)
    return [a for a in scratch._actions if a.option_strings]


def _add_per_file_read_options(parser: argparse.ArgumentParser) -> None:
    """``--desired-map``, ``--actual-units``, ...: every read option for one file only."""
    actions = _read_actions()
    for role in FILES:
        group = parser.add_argument_group(
            f"reading the --{role} file only", f"each replaces the shared option of the same name for the --{role} file"
        )
        for action in actions:
            flag = action.option_strings[0]
            group.add_argument(
                f"--{role}-{flag[2:]}",
                dest=f"{role}_{action.dest}",
                type=action.type,
                choices=action.choices,
                metavar=action.metavar,
                default=None,
                help=f"{flag}, for the --{role} file",
            )


def file_read_options(args: argparse.Namespace, role: str) -> ReadOptions:
    """The read options of one file: its own ``--ROLE-...`` flags, else the shared ones.

    Raises
    ------
    ConfigError
        If the options contradict each other or name an unknown unit.
    """
    merged = argparse.Namespace()
    for action in _read_actions():
        own = getattr(args, f"{role}_{action.dest}", None)
        setattr(merged, action.dest, own if own is not None else getattr(args, action.dest, None))
    return read_options(merged)


def _same_file(a: str, b: str) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.abspath(a) == os.path.abspath(b)


def _pairs(
    desired_path: str,
    actual_path: str,
    signal: str,
    desired_options: ReadOptions | None = None,
    actual_options: ReadOptions | None = None,
) -> list[tuple[Trajectory, Trajectory]]:
    """(desired, recording) trajectory pairs, read and matched by id."""
    if _same_file(desired_path, actual_path) and desired_options == actual_options:
        found = read_trajectories(desired_path, required=("desired", signal), options=desired_options)
        return [(tr, tr) for tr in found]
    desired = read_trajectories(desired_path, required=("desired",), options=desired_options)
    actual = read_trajectories(actual_path, required=(signal,), options=actual_options)
    if len(desired) == 1:
        return [(desired[0], tr) for tr in actual]
    by_name = {tr.name: tr for tr in actual}
    missing = [tr.name for tr in desired if tr.name not in by_name]
    extra = sorted(set(by_name) - {tr.name for tr in desired})
    if missing or extra:
        parts = []
        if missing:
            parts.append(f"{actual_path} lacks trajectory id(s) {', '.join(missing[:10])}")
        if extra:
            parts.append(f"{desired_path} lacks trajectory id(s) {', '.join(extra[:10])}")
        raise DataError(
            f"the trajectory ids of the two files differ: {'; '.join(parts)}. With several "
            "trajectories in --desired, --actual must hold the same ids (column trajectory)"
        )
    return [(tr, by_name[tr.name]) for tr in desired]


def _check_pair(desired: Trajectory, actual: Trajectory, paths: tuple[str, str], signal: str, label: str) -> None:
    desired_path, actual_path = paths
    col = column_name(signal)
    if not math.isclose(desired.dt, actual.dt, rel_tol=RATE_RTOL):
        raise DataError(
            f"{label}: desired_um in {desired_path} is sampled at {desired.rate_hz:.9g} Hz but "
            f"{col} in {actual_path} at {actual.rate_hz:.9g} Hz; both must have the same "
            "sample rate (resample one of them)"
        )
    if desired.n != actual.n:
        raise DataError(
            f"{label}: desired_um in {desired_path} has {desired.n} samples but {col} in "
            f"{actual_path} has {actual.n}; both must cover the same sample times"
        )
    if abs(desired.t0 - actual.t0) > 0.5 * desired.dt:
        log.warning(
            "%s: time_s starts at %g s in %s but at %g s in %s; comparing sample by sample",
            label,
            desired.t0,
            desired_path,
            actual.t0,
            actual_path,
        )


def evaluate_files(
    desired_path: str,
    actual_path: str,
    *,
    skip_s: float = 0.0,
    signal: str = "actual",
    options: ReadOptions | None = None,
    desired_options: ReadOptions | None = None,
    actual_options: ReadOptions | None = None,
) -> list[tuple[str, TrackingErrors]]:
    """Tracking errors per trajectory id of ``signal`` in one file against ``desired``.

    ``options`` reads both files; ``desired_options`` or ``actual_options``, where
    given, read that file instead.
    """
    pairs = _pairs(
        desired_path,
        actual_path,
        signal,
        desired_options if desired_options is not None else options,
        actual_options if actual_options is not None else options,
    )
    results = []
    for desired, actual in pairs:
        label = f"trajectory {actual.name!r}"
        _check_pair(desired, actual, (desired_path, actual_path), signal, label)
        try:
            errors = tracking_errors(desired["desired"], actual[signal], dt=desired.dt, skip_s=skip_s)
        except DataError as exc:
            raise DataError(f"{label} of {actual_path}: {exc}", suggest=exc.suggest) from None
        results.append((actual.name, errors))
    return results


def _table(results: list[tuple[str, TrackingErrors]], signal: str, skip_s: float) -> str:
    width = max(10, *(len(name) for name, _ in results))
    lines = [f"{'trajectory':<{width}}  {'emax_um':>10}  {'erms_um':>10}  {'eaver_percent':>13}  {'samples':>9}"]
    for name, e in results:
        aver = "n/a" if math.isnan(e.eaver_percent) else f"{e.eaver_percent:.4g}"
        lines.append(f"{name:<{width}}  {e.emax_um:>10.4g}  {e.erms_um:>10.4g}  {aver:>13}  {e.n:>9}")
    note = f"{column_name(signal)} against desired_um"
    if skip_s:
        note += f", first {skip_s:g} s skipped"
    return "\n".join(lines) + f"\n({note})"


def run(args: argparse.Namespace) -> int:
    signal = "true" if args.true else "actual"
    check_inputs({"--desired": args.desired, "--actual": args.actual})
    results = evaluate_files(
        args.desired,
        args.actual,
        skip_s=args.skip,
        signal=signal,
        desired_options=file_read_options(args, "desired"),
        actual_options=file_read_options(args, "actual"),
    )
    if args.json:
        if len(results) == 1:
            print(json.dumps(results[0][1].as_dict(), allow_nan=False))
        else:
            for name, errors in results:
                print(json.dumps({"trajectory": name, **errors.as_dict()}, allow_nan=False))
    else:
        print(_table(results, signal, args.skip))
    return 0
