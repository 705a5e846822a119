"""The twin's closed-loop checks against the paper (Sec. 4.2): what ``piezotrack feasibility`` measures.

Usage: python benchmarks/feasibility_checks.py [--plant NAME|FILE] [--set SECTION.KEY=VALUE ...]
                                               [--seed N] [--repeats N]

Runs :func:`piezotrack.experiments.feasibility.run_feasibility` (the library call behind
``piezotrack feasibility --out DIR``) on the twin and prints its summary
(:func:`piezotrack.experiments.feasibility_report.summary_markdown`): PI tracking of the
paper's sines beside Table 3's PID row, the open-loop hysteresis width, the 2 % settling
time of a 20 -> 40 µm step, the recovery after a 1.5 V disturbance, the repeatability
(Eq. 13 and 14) over ``--repeats`` runs, and the frequency response with its -3 dB
bandwidth, each beside the paper's or the datasheet's figure. No figures (PNG) are drawn.

    python benchmarks/feasibility_checks.py                 # the reference twin, seed 0, 20 repeats
    python benchmarks/feasibility_checks.py --plant paper
    python benchmarks/feasibility_checks.py --repeats 2     # a check that it runs

About 10 s on one core.
"""

from __future__ import annotations

import argparse
import logging
import shlex

from _records import recorded

from piezotrack.cli.checks import whole_number_at_least
from piezotrack.cli.options import add_plant_settings_option, apply_plant_settings
from piezotrack.experiments.feasibility import run_feasibility
from piezotrack.experiments.feasibility_report import summary_markdown
from piezotrack.twin import PlantConfig, presets


@recorded
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--plant", default=None, help="preset name or plant TOML (default: the reference twin)")
    parser.add_argument("--seed", type=whole_number_at_least(0), default=0, help="noise and NURBS seed (default 0)")
    parser.add_argument(
        "--repeats", type=whole_number_at_least(2), default=20, help="runs of the repeatability check (default 20)"
    )
    add_plant_settings_option(parser)  # --set SECTION.KEY=VALUE, as the CLI's
    args = parser.parse_args()
    logging.basicConfig(level=logging.ERROR)
    config = PlantConfig() if args.plant is None else presets.load(args.plant)
    config = apply_plant_settings(config, args.plant_settings)
    result = run_feasibility(config, seed=args.seed, n_repeats=args.repeats)
    words = ["piezotrack", "feasibility", "--out", "DIR", "--seed", str(args.seed)]
    if args.plant is not None:
        words[3:3] = ["--plant", args.plant]
    if args.repeats != 20:
        words += ["--repeats", str(args.repeats)]
    source = "the reference twin" if args.plant is None else args.plant
    summary = summary_markdown(result, command=shlex.join(words), plant_source=source)
    # its headings as plain lines: the record's tables are titled by them, the results page heads them itself
    print("\n".join(line.lstrip("#").strip() if line.startswith("#") else line for line in summary.splitlines()))


if __name__ == "__main__":
    main()
