"""``piezotrack identify``: fit a feed-forward model (PI or Open-LSTM) on open-loop recordings."""

from __future__ import annotations

import argparse

from piezotrack.cli.checks import ms_pair
from piezotrack.cli.options import (
    add_command,
    add_progress_option,
    add_read_options,
    add_seed_option,
    non_negative_float,
    positive_float,
    positive_int,
    read_options,
)
from piezotrack.learn.defaults import DEFAULT_MODEL_RATE_HZ, DEFAULT_SEQ_LEN, DEFAULT_THREADS
from piezotrack.learn.features import FEATURE_SETS, FeatureSpec, Timing
from piezotrack.names import IDENTIFY_METHODS, NETWORK_NAMES

HELP = """\
Identify the open-loop actuator, voltage -> position, from recordings of
it without feedback, as a feed-forward model (desired position -> voltage)
for 'piezotrack feedforward'.

Each data file holds one or more trajectories with columns time_s,
voltage_V (the amplifier voltage) and actual_um (the measured position),
sampled uniformly; CSV, MATLAB .mat or .npz. Use --map to rename columns.

  --method pi        a Prandtl-Ishlinskii hysteresis model (NNLS, seconds),
                     inverted analytically; rate-independent
  --method open-lstm an LSTM trained on position -> voltage (minutes)

The feed-forward is clamped to the voltage range of the recordings.

example:
  piezotrack identify --data open_loop.csv --method pi --out pi.ptk
  piezotrack feedforward --model pi.ptk --desired path.csv --out path_volts.csv
"""


ONE_LINE = "open-loop recordings -> feed-forward model"


def register(sub: argparse._SubParsersAction) -> None:
    p = add_command(sub, "identify", ONE_LINE, HELP)
    p.add_argument("--data", nargs="+", required=True, metavar="FILE", help="open-loop recordings (CSV, .mat, .npz)")
    p.add_argument("--method", required=True, choices=IDENTIFY_METHODS, help="pi or open-lstm")
    p.add_argument("--out", required=True, metavar="MODEL", help="model file to write (e.g. pi.ptk)")
    g = p.add_argument_group("pi")
    g.add_argument("--operators", type=positive_int, default=10, help="play operators (default 10)")
    g.add_argument(
        "--skip", type=non_negative_float, default=0.0, metavar="S",
        help="leading seconds of each recording left out of the fit (default 0)",
    )
    g = p.add_argument_group("open-lstm")
    g.add_argument("--network", choices=sorted(NETWORK_NAMES), default="lstm", help="network (default lstm)")
    g.add_argument("--hidden", type=positive_int, default=64, help="recurrent units per layer (default 64)")
    g.add_argument("--features", choices=list(FEATURE_SETS), default="pos+vel", help="feature set (default pos+vel)")
    g.add_argument("--window", type=ms_pair, default=(8.0, 8.0), metavar="PAST_MS,FUTURE_MS",
                   help="past and future window, ms (default 8,8: 4 model steps each at the default 500 Hz)")
    g.add_argument("--model-rate", type=positive_float, default=None, metavar="HZ",
                   help="rate of the network, Hz; must divide the loop rate "
                   f"(default {DEFAULT_MODEL_RATE_HZ:g}, or the loop rate if slower)")
    g.add_argument(
        "--input-filter", type=non_negative_float, default=0.25, metavar="FRACTION",
        help="zero-phase low-pass on the measured positions as a fraction of the model rate; 0 = none "
        "(default 0.25: 125 Hz beside the default 500 Hz model)",
    )
    g.add_argument("--epochs", type=positive_int, default=60, help="maximum epochs (default 60)")
    g.add_argument("--seq-len", type=positive_int, default=DEFAULT_SEQ_LEN,
                   help=f"training chunk, model steps (default {DEFAULT_SEQ_LEN})")
    add_seed_option(g, help="initialisation and shuffling seed (whole number >= 0; default 0)")
    g.add_argument("--threads", type=positive_int, default=None, help=f"CPU threads (default: {DEFAULT_THREADS})")
    add_progress_option(g, help="no progress bar")
    add_read_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    # Here, not at the top: parsing and --help load neither torch nor numba.
    from piezotrack.baselines.identify import identify, save_feedforward
    from piezotrack.baselines.prandtl_ishlinskii import PrandtlIshlinskii
    from piezotrack.io import read_trajectories
    from piezotrack.learn.training import TrainConfig

    recordings = []
    for path in args.data:
        recordings += read_trajectories(path, options=read_options(args), required=("voltage", "actual"))
    past, future = args.window
    spec, filter_hz = Timing(args.model_rate, past, future, args.input_filter or None).resolve(
        recordings[0].rate_hz, FeatureSpec(args.features)
    )
    settings = dict(
        network=args.network,
        hidden=args.hidden,
        features=spec,
        input_filter_hz=filter_hz,
        train=TrainConfig(epochs=args.epochs, seq_len=args.seq_len, seed=args.seed, threads=args.threads),
    )
    fitted = identify(
        recordings, args.method, operators=args.operators, skip_s=args.skip, open_lstm=settings,
        progress=not args.no_progress,
    )
    save_feedforward(args.out, fitted, meta={"data": [str(p) for p in args.data]})
    if isinstance(fitted, PrandtlIshlinskii):
        lo, hi = fitted.voltage_range_
        print(f"identified a PI model ({fitted.weights_.size} operators) on {len(recordings)} recordings: "
              f"residual {fitted.rms_residual_:.3g} um rms; voltages {lo:.4g}..{hi:.4g} V")
    else:
        h = fitted.history_
        lo, hi = fitted.model_.meta["voltage_V"]
        print(f"trained Open-LSTM on {len(recordings)} recordings: best validation loss "
              f"{h['best_val_loss']:.3e} at epoch {h['best_epoch']}; voltages {lo:.4g}..{hi:.4g} V")
    print(f"wrote {args.out}")
    return 0
