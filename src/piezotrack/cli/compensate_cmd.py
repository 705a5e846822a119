"""``piezotrack compensate``: rewrite a desired trajectory into a reference."""

from __future__ import annotations

import argparse
import logging

from piezotrack.cli.options import add_command, add_model_io_options, check_model_io, read_desired, write_output
from piezotrack.errors import DataError, EnvelopeError

log = logging.getLogger(__name__)

HELP = """\
Give the unchanged closed loop a modified reference so that it tracks the
desired trajectory.

IN holds time_s and desired_um (µm) at the loop rate the model was trained
on; OUT gets time_s, desired_um, reference_um. The reference is clamped to
the model's stroke and slew-rate limited. A desired trajectory outside the
training envelope (position range, |velocity|, |acceleration|) is refused
with where and by how much, unless --allow-extrapolation (then a warning).

A sensor that reads the position late (--sensor-delay-ms, e.g. 0.5 for the
`paper` preset's 5 samples at 10 kHz) leaves the stage that far ahead of
what the measurement follows; with the delay given, the reference is made
for the measurement to follow the desired trajectory delayed by it, so the
stage itself follows the desired trajectory (OUT keeps the desired as given).

example:
  piezotrack compensate --model model.ptk --desired path.csv --out path_ref.csv
  piezotrack compensate --model model.ptk --desired path.csv --out path_ref.csv --sensor-delay-ms 0.5
"""


ONE_LINE = "desired trajectory -> modified reference"


def register(sub: argparse._SubParsersAction) -> None:
    p = add_command(sub, "compensate", ONE_LINE, HELP)
    add_model_io_options(p, made_by="train")
    p.add_argument(
        "--sensor-delay-ms",
        type=float,
        default=0.0,
        metavar="MS",
        help="the sensor reads the position this late (ms): serve the stage's true position (default 0)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    # Here, not at the top: parsing and --help do not load torch.
    import numpy as np

    from piezotrack.learn.closed_lstm import ClosedLSTM
    from piezotrack.learn.model_file import MAPS_REFERENCE, load_model
    from piezotrack.learn.validation import stored_warning
    from piezotrack.trajectories.delay import delayed, desired_for_delay

    check_model_io(args)
    model = load_model(args.model, expect=MAPS_REFERENCE)
    warning = stored_warning(model.meta)
    if warning:
        log.warning("%s: %s", args.model, warning)
    estimator = ClosedLSTM.from_model(model)
    delay_s = args.sensor_delay_ms / 1000.0
    delayed(np.zeros(1), delay_s, model.loop_dt)  # a bad delay is refused before any work
    desired = read_desired(args, 1.0 / model.loop_dt)
    out = []
    for d in desired:
        where = f"{args.desired}: trajectory {d.name!r}" if len(desired) > 1 else str(args.desired)
        served = desired_for_delay(d.without(*(set(d.signals) - {"desired"})), delay_s)
        try:
            run = estimator.compensate(served, allow_extrapolation=args.allow_extrapolation)
            out.append(run.with_signals(desired=d["desired"]))
        except EnvelopeError as exc:
            raise EnvelopeError(f"{where}: {exc} (--allow-extrapolation)", problems=exc.problems) from None
        except DataError as exc:
            raise DataError(f"{where}: {exc}", suggest=exc.suggest) from None
    write_output(args, out, ["desired", "reference"])
    print(f"wrote {len(out)} compensated trajector{'y' if len(out) == 1 else 'ies'} to {args.out}")
    return 0
