"""``piezotrack bench``: latency of one compensator step (PyTorch, ONNX Runtime, C)."""

from __future__ import annotations

import argparse
import shlex

from piezotrack.cli.options import add_command
from piezotrack.cli.paths import check_inputs

HELP = """\
Time one step of the streaming compensator: PyTorch (StreamingCompensator.step,
one thread), ONNX Runtime (the network step alone, one thread) and the
generated C (float32 and float64, -O2 and -O2 -march=native), and print a
Markdown table with the machine.

The network runs once per D loop cycles (D = the model's decimation):
'network step' is the slowest cycle of each such period (median and 99th
percentile: the worst-case cycle a real-time budget must fit; the generated C
spreads a recurrent network's step over the first cycles of the period),
'phases' the median time of the period's cycles 0..3, 'other cycles' the time
of a cycle that only interpolates, 'per loop cycle' the amortised average.

examples:
  piezotrack bench --model model.ptk
  piezotrack bench --random-network lstm --steps 5000
"""


ONE_LINE = "latency of one compensator step"

#: Fewest and most network steps per implementation: fewer time nothing, more take hours (PyTorch runs
#: about 1e4 steps/s) and their timing arrays gigabytes.
MIN_STEPS, MAX_STEPS = 10, 10_000_000


def steps_count(text: str) -> int:
    """``--steps``: a whole number from :data:`MIN_STEPS` to :data:`MAX_STEPS`."""
    try:
        value = int(text)
    except ValueError:
        value = None
    if value is None or not MIN_STEPS <= value <= MAX_STEPS:
        raise argparse.ArgumentTypeError(
            f"expected a whole number of network steps from {MIN_STEPS} to {MAX_STEPS:,}, got {text!r}"
        )
    return value


def register(sub: argparse._SubParsersAction) -> None:
    p = add_command(sub, "bench", ONE_LINE, HELP)
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--model", help="model file from 'piezotrack train'")
    src.add_argument(
        "--random-network",
        choices=("lstm", "gru", "narx"),
        help="an untrained network of the default size and feature spec "
        "(2 x 64 for lstm/gru) on the reference twin's limits: the timing is the same",
    )
    p.add_argument(
        "--steps",
        type=steps_count,
        default=5000,
        help=f"network steps per implementation, {MIN_STEPS} to {MAX_STEPS:,} (default 5000; C runs at least 20000)",
    )
    for flag, skipped in (
        ("--no-torch", "the PyTorch timing"),
        ("--no-onnx", "the ONNX Runtime timing"),
        ("--no-c", "the generated C timing"),
        ("--no-native", "the -march=native C builds"),
    ):
        p.add_argument(flag, action="store_true", help=f"skip {skipped}")
    p.add_argument(
        "--cflags",
        default="",
        metavar="FLAGS",
        help="extra compiler flags for every C build, e.g. --cflags='-mprefer-vector-width=512'",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from piezotrack.deploy.bench import bench, untrained_model

    if args.model:
        from piezotrack.learn.model_file import load_model

        check_inputs({"--model": args.model})
        model = load_model(args.model)
    else:
        model = untrained_model(args.random_network)
    result = bench(
        model,
        steps=args.steps,
        torch_=not args.no_torch,
        onnx=not args.no_onnx,
        c=not args.no_c,
        native=not args.no_native,
        cflags=tuple(shlex.split(args.cflags)),
    )
    print(result.table())
    return 0
