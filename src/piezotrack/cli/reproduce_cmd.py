"""``piezotrack reproduce``: every experiment of the seed paper's Section 4 on the twin."""

from __future__ import annotations

import argparse
import dataclasses
import shlex
import time

from piezotrack.cli.options import (
    add_command,
    add_count_option,
    add_plant_option,
    add_progress_option,
    add_seed_option,
    load_plant_config,
    plant_settings_words,
    plant_words,
    positive_int,
)
from piezotrack.cli.paths import check_inputs, check_output_dir

DESCRIPTION = """\
Run every experiment of the seed paper's Section 4 on the digital twin and
write one report, each table beside the paper's numbers:

  feasibility   closed-loop hysteresis, settling, disturbance rejection,
                repeatability (Figs. 5, 9, 10)
  Table 2       modelling error of the three feature sets (Fig. 11)
  Fig. 13       NARX, GRU and LSTM on the same recordings
  Table 3       PID, PI-PISMC, Open-LSTM and Closed-LSTM on 30 + 30 sin(w t) µm
                at 5, 15, 30, 50 rad/s (Figs. 14-16), and whether the paper's
                ordering holds
  Table 4       RBF-ILC and a well-tuned ILC (five trials each), Closed-LSTM
                (not retrained) and PID on a random NURBS trajectory (Fig. 17),
                ILC erms per trial
  beyond the paper
                tracking against frequency: PID, PI-PISMC, Open-LSTM and a fast
                Closed-LSTM (trained as excite --bandwidth-hz 200 --amplitude-um
                2:10 --plant reference_fast and train --model-rate 2000 --window
                6,6 --interpolation cubic do) on sines and band-limited random
                trajectories from 8 to 150 Hz, erms in % of the desired rms
                (--no-bandwidth skips it; it runs on the reference twin's physics,
                so other --plant presets skip it with a note)

Writes into DIR: report.md, report.html (self-contained, images embedded),
the PNG figures, plant.toml, config.json (settings, seeds, version, machine,
timings) and cache/ with the trained networks, named by a hash of their
settings and data; a rerun into the same DIR reuses them.

The full run takes at most an hour on a 2-core CPU; --quick at most ten
minutes, with smaller data and fewer epochs (the report says so). --seeds N
trains the learned methods N times (about N times the training time).

--plant takes a preset name (piezotrack plant list) or a TOML file; every
test trajectory (the sines, the NURBS, the feasibility checks, the training
excitation) is scaled to the plant's stroke, and on presets other than
reference and paper the paper's figures are shown for orientation only.
"""

EXAMPLES = """\
examples:
  piezotrack reproduce --out repro --quick
  piezotrack reproduce --out repro --seed 1
  piezotrack reproduce --out repro --quick --seeds 3
  piezotrack reproduce --out repro-short --quick --plant short_stroke
  piezotrack reproduce --out repro --quick --no-bandwidth
"""


ONE_LINE = "every experiment of the paper's Section 4 on the twin, one report"


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = add_command(subparsers, "reproduce", ONE_LINE, DESCRIPTION, EXAMPLES)
    parser.add_argument(
        "--out", required=True, metavar="DIR", help="folder for the report, figures and model cache (made if missing)"
    )
    parser.add_argument(
        "--quick", action="store_true", help="the quick variant: smaller data, fewer epochs (at most ten minutes)"
    )
    add_seed_option(parser, help="seed every other seed is derived from (default: 0)")
    add_count_option(
        parser,
        "--seeds",
        at_least=1,
        default=1,
        help="train every learned method N times, from seeds SEED..SEED+N-1 (training and data), and report "
        "mean (min-max) over them; the deterministic baselines run once (default: 1)",
    )
    add_plant_option(parser)
    parser.add_argument(
        "--threads",
        type=positive_int,
        default=None,
        metavar="N",
        help="torch threads for training (default: 1, which degrades least beside other load)",
    )
    parser.add_argument(
        "--no-bandwidth",
        action="store_true",
        help="skip the section beyond the paper, tracking against frequency (its fast Closed-LSTM trains at a "
        "2000 Hz model rate); the report says it was skipped",
    )
    add_progress_option(parser)
    parser.set_defaults(func=run)


def _command(args: argparse.Namespace) -> str:
    words = ["piezotrack", "reproduce", "--out", str(args.out)]
    if args.quick:
        words.append("--quick")
    words += ["--seed", str(args.seed)]
    if args.seeds != 1:
        words += ["--seeds", str(args.seeds)]
    words += plant_words(args.plant) + plant_settings_words(args)
    if args.threads is not None:
        words += ["--threads", str(args.threads)]
    if args.no_bandwidth:
        words.append("--no-bandwidth")
    return shlex.join(words)


def run(args: argparse.Namespace) -> int:
    check_inputs({"--plant": args.plant})
    check_output_dir(
        args.out, "--out", inputs=[args.plant], writes=("report.md", "report.html", "plant.toml", "config.json")
    )
    from piezotrack.experiments import reproduce as experiment  # torch: only when it runs, not for --help

    base = experiment.QUICK if args.quick else experiment.FULL
    settings = dataclasses.replace(
        base, seed=args.seed, threads=args.threads, n_seeds=args.seeds, bandwidth=not args.no_bandwidth
    )
    start = time.perf_counter()
    result, report = experiment.reproduce(
        args.out, settings, plant_config=load_plant_config(args), progress=not args.no_progress, command=_command(args)
    )
    print(experiment.summary_text(result))
    reused = sum(c.status == "reused" for c in result.cache)
    print(
        f"\nreport: {report} and {report.with_suffix('.html')} ({time.perf_counter() - start:.0f} s; "
        f"{reused} of {len(result.cache)} models reused from the cache)"
    )
    return 0
