"""``piezotrack tune``: search Closed-LSTM settings on your recordings (Optuna on Ray)."""

from __future__ import annotations

import argparse

from piezotrack.cli.checks import whole_number_at_least
from piezotrack.cli.options import (
    add_command,
    add_input_files_option,
    add_plant_settings_option,
    add_ray_options,
    add_read_options,
    load_plant_config,
    plant_argument,
    positive_int,
    ray_settings,
    read_options,
)
from piezotrack.cli.paths import check_inputs, check_output

ONE_LINE = "search Closed-LSTM settings on recordings, keep the best model (Optuna on Ray)"

DESCRIPTION = """\
Search the Closed-LSTM settings (past and future window, model rate, hidden
size, layers, epochs, learning rate) for your own closed-loop recordings
(time_s, reference_um, actual_um, as for 'piezotrack train'). Each trial
trains on the --data recordings and is scored on a held-out validation
recording (--validation, or else the last trajectory of the --data files,
which is then not trained on):

  without --plant, by its modelling error (rms of the estimated minus the
    recorded reference, µm): all your recordings alone can tell;
  with --plant NAME|FILE (the twin or plant TOML the data were recorded
    on), by tracking: the validation reference becomes the desired
    trajectory, the trial's model compensates it, the plant plays it, and
    the score is the measured tracking error (rms, µm, after 0.1 s). This
    ranks settings by what the model is for; the modelling error can rank
    them otherwise.

Trial 0 is the default settings of 'piezotrack train', so the kept model is at
least as good as those on the validation score; Optuna's TPE sampler
proposes the others, --trials in all, one per Ray CPU at a time.

Writes the best model to MODEL (atomically; 'piezotrack compensate --model
MODEL' reads it), every trial's settings and score to MODEL.trials.csv, and
trial 0's model (the defaults) to MODEL less its suffix + .defaults.ptk, to
hold the tuned model against on a test trajectory of your own.
Needs the optional extra: pip install 'piezotrack[ray]'.
"""

EXAMPLES = """\
examples:
  piezotrack excite --out excite.csv
  piezotrack tune --data excite.csv --trials 20 --out tuned.ptk --num-cpus 4
  piezotrack tune --data a.csv b.csv --validation held_out.csv --trials 40 --out tuned.ptk --address auto
  piezotrack excite --plant short_stroke --out ss.npz
  piezotrack tune --data ss.npz --plant short_stroke --trials 12 --out tuned.ptk
"""


def register(subparsers: argparse._SubParsersAction) -> None:
    p = add_command(subparsers, "tune", ONE_LINE, DESCRIPTION, EXAMPLES)
    add_input_files_option(p, "--data", many=True, help="recordings to train on")
    p.add_argument(
        "--validation",
        default=None,
        metavar="FILE",
        help="held-out recordings to score on (default: the last trajectory of --data)",
    )
    p.add_argument(
        "--trials",
        type=positive_int,
        required=True,
        metavar="N",
        help="trials in all, trial 0 (the default settings) included",
    )
    p.add_argument("--out", required=True, metavar="MODEL", help="best model file to write (e.g. tuned.ptk)")
    p.add_argument(
        "--plant",
        metavar="FILE|NAME",
        default=None,
        type=plant_argument,
        help="the plant the data were recorded on (a preset name or TOML file, as excite's --plant): "
        "score each trial by tracking the validation reference on it, and keep each model's stroke "
        "inside the plant's (default: score by the modelling error)",
    )
    add_plant_settings_option(p)
    p.add_argument(
        "--seed", type=whole_number_at_least(0), default=0, help="seed of the sampler and of every training (default 0)"
    )
    add_ray_options(p, address_example="auto")
    add_read_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from piezotrack.errors import DataError
    from piezotrack.io import read_trajectories
    from piezotrack.sweep.engine import require_ray
    from piezotrack.sweep.tune import tune

    check_inputs({"--data": args.data, "--validation": args.validation, "--plant": args.plant})
    out = check_output(args.out, "--out", inputs=[*args.data, args.validation, args.plant], sidecars=(".trials.csv",))
    defaults = out.with_name(out.stem + ".defaults" + out.suffix)  # what sweep.tune writes beside it
    check_output(defaults, "--out (its defaults' model)", inputs=[*args.data, args.validation, args.plant])
    require_ray("piezotrack tune")
    options = read_options(args)
    recordings = []
    for path in args.data:
        recordings += read_trajectories(path, options=options, required=("reference", "actual"))
    if args.validation:
        validation = read_trajectories(args.validation, options=options, required=("reference", "actual"))
    else:
        if len(recordings) < 2:
            raise DataError(
                f"--data {' '.join(args.data)} holds one trajectory; tune needs another to validate "
                "on: give more trajectories or --validation FILE"
            )
        recordings, validation = recordings[:-1], recordings[-1:]
    plant = None if args.plant is None and not args.plant_settings else load_plant_config(args)
    result = tune(
        recordings, validation, args.out, trials=args.trials, seed=args.seed, **ray_settings(args), plant=plant
    )
    ok = sum(r["state"] == "ok" for r in result.rows)
    best = ", ".join(f"{k}={v:g}" for k, v in result.best_settings.items())
    what = "modelling error" if plant is None else "tracking erms"
    print(
        f"{len(result.rows)} trials ({ok} ok): best validation {what} {result.best_erms_um:.4f} µm "
        f"(defaults, trial 0: {result.default_erms_um:.4f} µm) with {best}"
    )
    also = f" and the defaults' model {result.default_model}" if result.default_model else ""
    print(f"wrote {result.model} and {result.table}{also}")
    return 0
