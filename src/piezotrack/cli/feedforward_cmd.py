"""``piezotrack feedforward``: a desired trajectory -> the amplifier voltage (open-loop feed-forward)."""

from __future__ import annotations

import argparse
import logging

from piezotrack.cli.options import (
    add_command,
    add_model_io_options,
    check_model_io,
    positive_float,
    read_desired,
    write_output,
)

HELP = """\
The voltage that drives the actuator along a desired trajectory, from a
feed-forward model of 'piezotrack identify' (PI or Open-LSTM).

IN holds time_s and desired_um (µm); OUT gets time_s, desired_um, voltage_V.
An Open-LSTM needs IN at the rate it was trained on; the PI model is
rate-independent. The voltage is clamped to the range the model was fitted
on. Desired positions outside the fitted range (Open-LSTM: its training
envelope) are refused unless --allow-extrapolation (then a warning).
A closed-loop inverse from 'piezotrack train' is refused: use it with
'piezotrack compensate'.

Both models need a starting state: a desired trajectory that starts at
rest starts from rest (the PI operators demagnetised, the Open-LSTM's
network from its rest state); one that starts moving (mid-cycle) is taken,
with a warning, to continue its own steady cycle (the PI operators' state of
its turning points; the Open-LSTM's network is first run over the
trajectory's own first cycle, its voltage discarded); --initial-state rest
or cycle chooses. An Open-LSTM also looks ahead: a trajectory that ends
moving is continued past its end by its own last cycle (--final-state rest
stops it dead instead). --smooth-hz filters the trajectory with those
continuations. A warning also says when the model did not beat a simple
inverse on its validation at 'identify'.

example:
  piezotrack feedforward --model pi.ptk --desired path.csv --out path_volts.csv
"""


ONE_LINE = "desired trajectory -> feed-forward voltage"

log = logging.getLogger(__name__)


def register(sub: argparse._SubParsersAction) -> None:
    p = add_command(sub, "feedforward", ONE_LINE, HELP)
    add_model_io_options(p, made_by="identify")
    p.add_argument(
        "--initial-state",
        choices=("auto", "rest", "cycle"),
        default="auto",
        help="the state before the first sample: rest (PI: demagnetised; Open-LSTM: its rest state), "
        "cycle (the trajectory's own steady cycle) or auto (cycle when it starts moving, with a "
        "warning; default)",
    )
    p.add_argument(
        "--final-state",
        choices=("auto", "rest", "cycle"),
        default="auto",
        help="Open-LSTM: the motion its preview sees after the last sample: rest (stopped dead), "
        "cycle (the trajectory's own last cycle) or auto (cycle when it ends moving; default)",
    )
    p.add_argument(
        "--smooth-hz",
        type=positive_float,
        default=None,
        metavar="HZ",
        dest="smooth_hz",
        help="zero-phase low-pass of the desired positions first, Hz (for a measured displacement "
        "with sensor noise; default none)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    # Here, not at the top: parsing and --help load neither torch nor numba.
    from piezotrack.baselines.identify import load_feedforward

    check_model_io(args)
    model = load_feedforward(args.model)
    note = model.validation_warning()
    if note:
        log.warning("%s: %s", args.model, note)
    desired = read_desired(args, None if model.kind == "pi" or model.loop_dt is None else 1.0 / model.loop_dt)
    out = [
        d.without(*(set(d.signals) - {"desired"})).with_signals(
            voltage=model.feedforward(
                d["desired"],
                allow_extrapolation=args.allow_extrapolation,
                initial_state=args.initial_state,
                final_state=args.final_state,
                smooth_hz=args.smooth_hz,
                dt=d.dt,
            )
        )
        for d in desired
    ]
    write_output(args, out, ["desired", "voltage"])
    lo, hi = model.voltage_range_V
    print(
        f"wrote {len(out)} feed-forward voltage trajectories ({model.kind}, clamp {lo:.4g}..{hi:.4g} V) to {args.out}"
    )
    return 0
