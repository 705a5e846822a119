"""``piezotrack refine``: retrain a closed-loop model on the loop's runs with the model in it."""

from __future__ import annotations

import argparse
import logging

from piezotrack.cli.checks import positive_float, positive_int, whole_number_at_least
from piezotrack.cli.options import (
    add_command,
    add_input_files_option,
    add_plant_option,
    add_read_options,
    load_plant,
    read_options,
)
from piezotrack.cli.paths import check_inputs, check_output

log = logging.getLogger(__name__)

HELP = """\
Refine a model from 'piezotrack train' with runs of the loop that has it in it.

Each round plays --count new random desired trajectories (as 'piezotrack
excite' makes them on the plant's envelope) through the current model on the
plant, records what the loop did with the references the model sent, adds
those recordings to the training data (--data, the model's own) and trains
the same network on all of it. Every round's model is scored on the paper's
sines scaled to the plant's stroke (measured and, on the twin, true erms),
so the table says what each round bought; the last round's model is written.

The plant is the twin (--plant NAME|FILE, --set); on a rig, call
piezotrack.learn.refine.refine with your RigPlant.

example:
  piezotrack train --data train.csv --plant short_stroke --out model.ptk
  piezotrack refine --model model.ptk --data train.csv --plant short_stroke --rounds 2 --out refined.ptk
"""

ONE_LINE = "retrain a model on the loop's runs with the model in it"


def register(sub: argparse._SubParsersAction) -> None:
    p = add_command(sub, "refine", ONE_LINE, HELP)
    p.add_argument("--model", required=True, metavar="MODEL", help="model file from 'piezotrack train'")
    add_input_files_option(p, "--data", many=True, help="the recordings the model was trained on")
    p.add_argument("--out", required=True, metavar="MODEL", help="the refined model file (written atomically)")
    add_plant_option(p)
    p.add_argument("--rounds", type=positive_int, default=2, help="rounds of new runs and retraining (default 2)")
    p.add_argument("--count", type=positive_int, default=8, help="new desired trajectories per round (default 8)")
    p.add_argument("--duration", type=positive_float, default=4.0, help="length of each new trajectory, s (default 4)")
    p.add_argument(
        "--seed", type=whole_number_at_least(0), default=0, help="seed of the runs and the training (default 0)"
    )
    p.add_argument("--epochs", type=positive_int, default=None, help="training epochs (default: the model's own)")
    add_read_options(p)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    # Here, not at the top: parsing and --help load neither torch nor scipy.
    import dataclasses

    from piezotrack.errors import DataError
    from piezotrack.io import read_trajectories
    from piezotrack.learn.closed_lstm import ClosedLSTM
    from piezotrack.learn.model_file import MAPS_REFERENCE, load_model, save_model
    from piezotrack.learn.refine import default_tests, model_train_config, pi_loop_erms, refine, refine_table

    check_inputs({"--model": args.model, "--data": args.data, "--plant": args.plant})
    check_output(args.out, "--out", inputs=[args.model, *args.data, *([args.plant] if args.plant else [])])
    model = ClosedLSTM.from_model(load_model(args.model, expect=MAPS_REFERENCE))
    plant = load_plant(args)
    if abs(model.model_.loop_dt - plant.dt) > 1e-9 * plant.dt:
        raise DataError(
            f"{args.model} was trained at {1 / model.model_.loop_dt:g} Hz but the --plant runs at {1 / plant.dt:g} Hz; "
            "refine it on the plant it was trained for"
        )
    recordings = []
    for path in args.data:
        recordings += read_trajectories(path, options=read_options(args), required=("reference", "actual"))
    train = model_train_config(model, args.seed)
    if args.epochs is not None:
        train = dataclasses.replace(train, epochs=args.epochs)
    sizes = {"rounds": args.rounds, "count": args.count, "duration_s": args.duration, "seed": args.seed}
    refined, rounds = refine(model, plant, recordings, train=train, progress=not args.no_progress, **sizes)
    save_model(args.out, refined.model_)
    print(refine_table(rounds, getattr(plant, "noise_rms_um", None)))
    first, last = rounds[0].measured_um, rounds[-1].measured_um
    ratios = ", ".join(f"{name} {last[name] / first[name]:.3g}" for name in first)
    print(f"the last round's measured erms over the given model's: {ratios} (below 1: it tracks better)")
    alone = pi_loop_erms(plant, default_tests(plant), args.seed)
    beside = ", ".join(f"{name} {alone[name]:.4f} µm" for name in alone)
    print(f"the loop alone on the same tests (the simple answer, no model): {beside}")
    print(f"wrote {args.out}")
    return 0
