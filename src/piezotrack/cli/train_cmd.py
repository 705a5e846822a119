"""``piezotrack train``: fit Closed-LSTM on closed-loop recordings."""

from __future__ import annotations

import argparse
import logging

from piezotrack.cli.checks import frequency_or_zero, int_pair, stroke_pair, whole_number_at_least
from piezotrack.cli.options import add_map_option, positive_float, positive_int
from piezotrack.cli.paths import check_inputs, check_output
from piezotrack.errors import DataError
from piezotrack.io import read_trajectories
from piezotrack.learn.closed_lstm import ClosedLSTM
from piezotrack.learn.features import FEATURE_SETS, FeatureSpec
from piezotrack.learn.model_file import save_model
from piezotrack.learn.networks import NETWORKS
from piezotrack.learn.training import TrainConfig

log = logging.getLogger(__name__)

HELP = """\
Learn the inverse of a stable closed loop from its recordings.

Each data file holds one or more trajectories with columns time_s,
reference_um (what the servo was given) and actual_um (what the sensor
measured), sampled uniformly at the loop rate; CSV, MATLAB .mat (v5 or v7.3)
or .npz. Use --map to rename your columns, e.g. --map t=time_s,r=reference_um,y=actual_um.
Make such data on the twin with 'piezotrack excite', or play
'piezotrack excite --references-only' on your rig and record it.

The model file (weights plus a JSON description: network, features, rates,
normalisation, training envelope) is written atomically.

example:
  piezotrack excite --out excite.csv
  piezotrack train --data excite.csv --out model.ptk --epochs 40
"""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "train",
        help="train Closed-LSTM on recordings",
        description=HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--data", nargs="+", required=True, metavar="FILE", help="recordings (CSV, .mat, .npz)")
    p.add_argument("--out", required=True, metavar="MODEL", help="model file to write (e.g. model.ptk)")
    p.add_argument(
        "--network", choices=sorted(NETWORKS), default="lstm", help="network (default lstm: 2x64, dropout 0.2)"
    )
    p.add_argument(
        "--features",
        choices=list(FEATURE_SETS),
        default="pos+vel",
        help="feature set: positions, + velocities, + accelerations (default pos+vel)",
    )
    p.add_argument(
        "--window", type=int_pair, default=(8, 8), metavar="N,M", help="past and future model steps y(k-N .. k+M) (default 8,8)"
    )
    p.add_argument(
        "--decimation",
        type=positive_int,
        default=10,
        help="loop samples per model step: 10 runs a 1 kHz model beside a 10 kHz loop (default 10)",
    )
    p.add_argument(
        "--target",
        choices=["correction", "reference"],
        default="correction",
        help="predict the correction yr-y (default) or the reference yr itself",
    )
    p.add_argument(
        "--input-filter",
        type=frequency_or_zero,
        default=250.0,
        metavar="HZ",
        help="zero-phase low-pass on the measured input before decimation, Hz; 0 = none (default 250)",
    )
    p.add_argument(
        "--stroke",
        type=stroke_pair,
        default=None,
        metavar="LO,HI",
        help="clamp the reference into LO..HI um (default: the data's reference range +-10%%)",
    )
    p.add_argument("--epochs", type=positive_int, default=60, help="maximum epochs (default 60; early stopping on validation)")
    p.add_argument("--seq-len", type=positive_int, default=200, help="training chunk length in model steps (default 200)")
    p.add_argument("--lr", type=positive_float, default=3e-3, help="Adam learning rate (default 3e-3)")
    p.add_argument("--seed", type=whole_number_at_least(0), default=0, help="seed for initialisation and shuffling (default 0)")
    p.add_argument("--device", choices=["cpu", "cuda"], default="cpu", help="training device (default cpu)")
    p.add_argument("--threads", type=positive_int, default=None, help="CPU threads (default: all cores)")
    add_map_option(p)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    past, future = args.window
    mapping = args.map
    check_inputs({"--data": args.data})
    check_output(args.out, "--out", inputs=args.data)
    recordings = []
    for path in args.data:
        recordings += read_trajectories(path, mapping=mapping, required=("reference", "actual"))
    rates = {round(r.rate_hz, 6) for r in recordings}
    if len(rates) > 1:
        raise DataError(f"the data files have different sample rates {sorted(rates)} Hz; train on one rate")
    stroke = args.stroke
    if stroke is None:
        lo = min(float(r["reference"].min()) for r in recordings)
        hi = max(float(r["reference"].max()) for r in recordings)
        stroke = (lo - 0.1 * (hi - lo), hi + 0.1 * (hi - lo))
    estimator = ClosedLSTM(
        network=args.network,
        features=FeatureSpec(args.features, past, future, args.decimation, args.target),
        input_filter_hz=args.input_filter or None,
        train=TrainConfig(
            epochs=args.epochs,
            seq_len=args.seq_len,
            lr=args.lr,
            seed=args.seed,
            device=args.device,
            threads=args.threads,
        ),
        stroke_um=stroke,
    )
    estimator.fit(recordings, progress=not args.no_progress)
    save_model(args.out, estimator.model_)
    h = estimator.history_
    env = estimator.model_.envelope
    print(
        f"trained {args.network} on {len(recordings)} trajectories: best validation loss "
        f"{h['best_val_loss']:.3e} at epoch {h['best_epoch']} of {len(h['val_loss'])}"
    )
    print(
        f"envelope: position {env.position_um[0]:.2f}..{env.position_um[1]:.2f} um, "
        f"|v| <= {env.velocity_um_s:.0f} um/s, |a| <= {env.acceleration_um_s2:.3g} um/s^2"
    )
    print(f"wrote {args.out}")
    return 0
