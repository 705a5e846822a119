"""``piezotrack inspect``: print what piezotrack sees in a data file.

The analysis is :func:`piezotrack.io.inspect.inspect_file`; this module only
prints it. It imports neither torch nor the twin, so it answers quickly.
"""

from __future__ import annotations

import argparse
import math

from piezotrack.cli.options import add_command, add_read_options, flag_hint, read_options
from piezotrack.io.inspect import FileReport, inspect_file
from piezotrack.trajectory import column_name, unit_shown

DESCRIPTION = """\
Show what piezotrack reads from a data file, with the read options you would
give the other commands: each column and what it is read as (or why it is
left out), units and the conversions applied, the sample rate and its jitter
(the largest relative deviation of a time step from the median step), length
and duration, each signal's min/max/rms and NaN count, the trajectories, any
problem that would make the other commands refuse the file, and which
commands could use it:
  train       needs reference_um and actual_um
  compensate  needs desired_um
  evaluate    needs desired_um and actual_um
  simulate    needs reference_um
  identify    (open loop) needs voltage_V and actual_um
"""

EXAMPLES = """\
examples:
  piezotrack inspect run.csv
  piezotrack inspect export.txt --columns index,time_s,reference_um,actual_um --ignore index
  piezotrack inspect scope.csv --time-unit ms --units actual=mm,reference=mm
  piezotrack inspect runs.h5
  piezotrack inspect log.csv --rate 5000
  piezotrack inspect export.csv --map 'Position [mm]=actual_mm,Setpoint [mm]=reference_mm'
  piezotrack inspect irregular_log.csv --resample 100
  piezotrack inspect axes.npz --axis 1
"""


ONE_LINE = "show what piezotrack reads from a data file (columns, units, rate, ranges)"


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = add_command(subparsers, "inspect", ONE_LINE, DESCRIPTION, EXAMPLES)
    parser.add_argument("file", metavar="FILE", help="data file (.csv, .txt, .mat, .npz, .h5)")
    add_read_options(parser)
    parser.set_defaults(func=run)


def _g(value: float, digits: int = 6) -> str:
    return "n/a" if not math.isfinite(value) else f"{value:.{digits}g}"


def render(report: FileReport) -> str:
    """The report as text, one section per topic."""
    lines = [f"file: {report.path}", f"layout: {report.layout}", "", "columns:"]
    width = max(len(c.source) for c in report.columns)
    for c in report.columns:
        target = c.column or "-"
        unit = f"  [{c.unit}{', converted ' + c.conversion if c.conversion else ''}]" if (c.unit) else ""
        lines.append(f"  {c.source:<{width}}  -> {target:<14} {c.role}{unit}")
    if report.conversions:
        lines += ["", "conversions:"] + [f"  {note}" for note in report.conversions]
    rate = _g(report.rate_hz, 9)
    advances = math.isfinite(report.rate_hz) and report.rate_hz > 0
    lines += [
        "",
        f"samples: {report.n_samples} in {len(report.trajectories)} trajectory(ies), {_g(report.duration_s)} s in all",
        f"sample rate: {rate} Hz"
        + (f" (dt = {_g(1 / report.rate_hz)} s)" if advances else "")
        + f", jitter {_g(report.jitter, 3)} (max relative deviation of a step)",
        "",
        "signals (after conversion):",
    ]
    lines.append(f"  {'signal':<12} {'unit':<4} {'min':>12} {'max':>12} {'rms':>12} {'NaN/inf':>8}")
    for s in report.signals:
        lines.append(
            f"  {s.signal:<12} {unit_shown(s.unit):<4} {_g(s.min):>12} {_g(s.max):>12} {_g(s.rms):>12} {s.nans:>8}"
        )
    lines += ["", "trajectories:"]
    shown = report.trajectories[:20]
    for t in shown:
        lines.append(
            f"  {t.name!r}: {t.n} samples, {_g(t.duration_s)} s, {_g(t.rate_hz, 9)} Hz, jitter {_g(t.jitter, 3)}"
        )
    if len(report.trajectories) > len(shown):
        lines.append(f"  ... ({len(report.trajectories)} in all)")
    if report.warnings:
        lines += ["", "warnings (readings that look implausible):"]
        for text, suggest in report.warnings:
            hint = flag_hint(suggest)
            lines.append(f"  {text}" + (f"; {hint}" if hint else ""))
    if report.problems:
        lines += ["", "problems (the other commands refuse the file until they are fixed):"]
        lines += [f"  {p}" for p in report.problems]
    hint = flag_hint(report.suggest)
    if hint:
        lines += ["", "suggested read options (check them with inspect first):", f"  {hint}"]
    lines += ["", "commands that could use it:"]
    for c in report.commands:
        why = (
            "yes"
            if c.usable
            else (f"no (needs {', '.join(map(column_name, c.missing))})" if c.missing else "no (see problems)")
        )
        lines.append(f"  {c.command:<21} {why}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    report = inspect_file(args.file, read_options(args))
    print(render(report))
    return 0
