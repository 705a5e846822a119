"""``piezotrack demo``: the main job on the twin, end to end."""

from __future__ import annotations

import argparse
import dataclasses
import shlex
import textwrap
import time

from piezotrack.cli.checks import whole_number_at_least
from piezotrack.cli.options import (
    add_command,
    add_count_option,
    add_plant_option,
    add_progress_option,
    add_report_dir_option,
    load_plant_config,
    positive_int,
)
from piezotrack.cli.paths import check_inputs, check_output_dir
from piezotrack.learn.defaults import DEFAULT_MODEL_RATE_HZ

HELP = f"""\
Run Closed-LSTM end to end on the digital twin:

  1. excite: random NURBS references over the stroke, slow to fast;
  2. record them through the closed loop (PI at 10 kHz);
  3. train the inverse LSTM (2x64, position+velocity features,
     a {DEFAULT_MODEL_RATE_HZ:g} Hz model);
  4. compensate 30 + 30 sin(w t) µm at w = 5, 15, 30, 50 rad/s and other
     trajectory families, and run them through the same closed loop;
  5. write OUT/report.md with the paper's Table 3 beside the measured one,
     PNG figures (tracking errors, hysteresis loops, erms vs frequency,
     training curves), OUT/config.json and OUT/model.ptk.

The full run takes a few minutes on a 2-core CPU; --quick is smaller and faster.

examples:
  piezotrack demo --out demo-report
  piezotrack demo --out demo-report --quick --seeds 3
"""


ONE_LINE = "train, compensate, compare and report on the twin"


def register(sub: argparse._SubParsersAction) -> None:
    p = add_command(sub, "demo", ONE_LINE, HELP)
    add_report_dir_option(p)
    p.add_argument("--quick", action="store_true", help="smaller data set and fewer epochs")
    add_plant_option(p)
    p.add_argument(
        "--seed", type=whole_number_at_least(0), default=None, help="seed of excitation, noise and training (default 0)"
    )
    add_count_option(
        p,
        "--seeds",
        at_least=1,
        default=1,
        help="run the flow N times, from seeds SEED..SEED+N-1 (excitation, noise, training), and report "
        "Closed-LSTM as mean (min-max) over them (default: 1)",
    )
    p.add_argument("--epochs", type=positive_int, default=None, help="override the maximum training epochs")
    add_progress_option(p)
    p.set_defaults(func=run)


def _first_line(settings, plant: str | None) -> str:
    """What the demo will do and roughly how long, before anything heavy loads."""
    from piezotrack.experiments.demo_settings import rough_duration_s

    minutes = rough_duration_s(settings) / 60
    when = f"roughly {minutes:.0f} min" if minutes >= 1.5 else f"roughly {minutes * 60:.0f} s"
    seeds = (
        f", {settings.n_seeds} times (seeds {settings.seed}..{settings.seed + settings.n_seeds - 1})"
        if settings.n_seeds > 1
        else ""
    )
    return (
        f"piezotrack demo: record {settings.count} excitation runs of {settings.duration_s:g} s on the twin"
        f"{f' ({plant})' if plant else ''}, train Closed-LSTM (up to {settings.epochs} epochs), then track 4 sines "
        f"and 4 other trajectories with the PI loop and with Closed-LSTM{seeds}; {when} on an idle 2-core CPU "
        "(longer under load)."
    )


def run(args: argparse.Namespace) -> int:
    check_output_dir(args.out, "--out")
    check_inputs({"--plant": args.plant})
    from piezotrack.experiments.demo_settings import FULL, QUICK  # light: the first line comes before torch

    settings = QUICK if args.quick else FULL
    if args.seed is not None:
        settings = dataclasses.replace(settings, seed=args.seed)
    if args.epochs is not None:
        settings = dataclasses.replace(settings, epochs=args.epochs)
    if args.seeds != 1:
        settings = dataclasses.replace(settings, n_seeds=args.seeds)
    start = time.perf_counter()
    print(textwrap.fill(_first_line(settings, args.plant), width=100, subsequent_indent="  "), flush=True)
    from piezotrack.experiments import demo  # torch: only when the demo runs, not for --help

    result = demo.run_demo(settings, load_plant_config(args), progress=not args.no_progress)
    command = "piezotrack demo --out " + args.out + (" --quick" if args.quick else "")
    command += f" --plant {args.plant}" if args.plant else ""
    command += "".join(f" --set {shlex.quote(s.text)}" for s in args.plant_settings)
    command += f" --seed {args.seed}" if args.seed is not None else ""
    command += f" --seeds {args.seeds}" if args.seeds != 1 else ""
    command += f" --epochs {args.epochs}" if args.epochs is not None else ""
    report = demo.write_demo_report(result, args.out, command=command)
    print()
    print(demo.table_text(result))
    print()
    print(demo.summary_line(result))
    print(f"report: {report} and {report.with_suffix('.html')} ({time.perf_counter() - start:.0f} s in all)")
    return 0
