"""``piezotrack features-compare``: the paper's Table 2 on the twin."""

from __future__ import annotations

import argparse

from piezotrack.cli.options import (
    add_command,
    add_count_option,
    add_plant_option,
    add_progress_option,
    add_report_dir_option,
    add_seed_option,
    load_plant_config,
    positive_float,
    positive_int,
)
from piezotrack.cli.paths import check_inputs, check_output_dir

HELP = """\
Train one Closed-LSTM per feature set (positions; + velocities; + velocities
and accelerations) on the same twin recordings and compare their modelling
error (epsmax, epsrms in µm, epsaver in %) on fresh random NURBS
trajectories, beside the paper's Table 2. Writes DIR/features.md and
DIR/modelling_error.png (the paper's Fig. 11).

example:
  piezotrack features-compare --out features-report
"""


ONE_LINE = "modelling error of the three feature sets (Table 2)"


def register(sub: argparse._SubParsersAction) -> None:
    p = add_command(sub, "features-compare", ONE_LINE, HELP)
    add_report_dir_option(p)
    add_count_option(p, "--count", at_least=2, default=24, help="training trajectories (default 24)")
    p.add_argument("--duration", type=positive_float, default=3.0, help="seconds per trajectory (default 3)")
    p.add_argument("--epochs", type=positive_int, default=20, help="epochs per model (default 20)")
    add_seed_option(p)
    add_plant_option(p)
    add_progress_option(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    # Here, not at the top: parsing and --help load neither torch nor numba.
    from piezotrack.experiments.features_compare import compare_features, table2_markdown, write_features_report

    check_output_dir(args.out, "--out")
    check_inputs({"--plant": args.plant})
    result = compare_features(
        count=args.count,
        duration_s=args.duration,
        epochs=args.epochs,
        seed=args.seed,
        plant_config=load_plant_config(args),
        progress=not args.no_progress,
    )
    report = write_features_report(result, args.out, command=f"piezotrack features-compare --out {args.out}")
    print(table2_markdown(result))
    print(f"report: {report}")
    return 0
