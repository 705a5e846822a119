"""``piezotrack train``: fit Closed-LSTM on closed-loop recordings."""

from __future__ import annotations

import argparse
import logging

from piezotrack.cli.checks import filter_fraction, ms_pair, stroke_pair, whole_number_at_least
from piezotrack.cli.options import (
    add_command,
    add_input_files_option,
    add_plant_settings_option,
    add_read_options,
    load_plant_config,
    plant_argument,
    positive_float,
    positive_int,
    read_options,
    train_config,
)
from piezotrack.cli.paths import check_inputs, check_output
from piezotrack.errors import ConfigError, DataError
from piezotrack.learn.defaults import (
    DEFAULT_EPOCHS,
    DEFAULT_INTERPOLATION,
    DEFAULT_LR,
    DEFAULT_MODEL_RATE_HZ,
    DEFAULT_SEQ_LEN,
    DEFAULT_THREADS,
    DEFAULT_WINDOW_MS,
)
from piezotrack.learn.features import FEATURE_SETS, INTERPOLATIONS, FeatureSpec, Timing, describe_spec
from piezotrack.registry_names import NETWORK_NAMES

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
  piezotrack train --data excite.csv --out model.ptk
"""

#: --window's default, told apart by identity: not given, the window fits the loop rate (Timing).
_DEFAULT_WINDOW = (DEFAULT_WINDOW_MS, DEFAULT_WINDOW_MS)


ONE_LINE = "train Closed-LSTM on recordings"


def register(sub: argparse._SubParsersAction) -> None:
    p = add_command(sub, "train", ONE_LINE, HELP)
    add_input_files_option(p, "--data", many=True, help="recordings (CSV, .mat, .npz)")
    p.add_argument("--out", required=True, metavar="MODEL", help="model file to write (e.g. model.ptk)")
    p.add_argument(
        "--method",
        choices=["closed-lstm", "linear"],
        default="closed-lstm",
        help="closed-lstm (default): the --network learned by gradient descent; linear: a least-squares FIR "
        "inverse over the same window (seconds to fit, streams and exports like the network)",
    )
    p.add_argument(
        "--network",
        choices=sorted(n for n in NETWORK_NAMES if n != "linear"),
        default="lstm",
        help="network of closed-lstm (default lstm: 2x64, dropout 0.2)",
    )
    p.add_argument(
        "--keep-learned",
        action="store_true",
        help="keep the learned network even where it does not beat the simple inverses (reference = actual, "
        "the linear inverse) on the held-out data; by default the better simple one is written instead",
    )
    p.add_argument(
        "--features",
        choices=list(FEATURE_SETS),
        default="pos+vel",
        help="feature set: positions, + velocities, + accelerations (default pos+vel)",
    )
    p.add_argument(
        "--window",
        type=ms_pair,
        default=_DEFAULT_WINDOW,
        metavar="PAST_MS,FUTURE_MS",
        help=f"past and future window y(t-PAST .. t+FUTURE), ms (default {DEFAULT_WINDOW_MS:g},{DEFAULT_WINDOW_MS:g}: "
        f"{round(DEFAULT_WINDOW_MS * DEFAULT_MODEL_RATE_HZ / 1000)} model steps each at the default "
        f"{DEFAULT_MODEL_RATE_HZ:g} Hz, widened to 2 model steps where that holds fewer, e.g. 20 ms at 100 Hz)",
    )
    p.add_argument(
        "--model-rate",
        type=positive_float,
        default=None,
        metavar="HZ",
        help=f"rate of the inverse model, Hz; must divide the loop rate (default: {DEFAULT_MODEL_RATE_HZ:g}, with the "
        "nearest whole number of loop samples per model step, or the loop rate if the loop is slower)",
    )
    p.add_argument(
        "--interpolation",
        choices=list(INTERPOLATIONS),
        default=DEFAULT_INTERPOLATION,
        help=f"how the model-rate correction becomes loop-rate samples (default {DEFAULT_INTERPOLATION}; linear "
        "loses about 7%% of a 150 Hz sine's amplitude from a 1 kHz model, cubic 0.9%%, quintic 0.2%%; each order "
        "beyond linear adds one model step to the preview)",
    )
    p.add_argument(
        "--target",
        choices=["correction", "reference"],
        default="correction",
        help="predict the correction yr-y (default) or the reference yr itself",
    )
    p.add_argument(
        "--input-filter",
        type=filter_fraction,
        default=0.25,
        metavar="FRACTION",
        help="zero-phase low-pass on the measured input before decimation, as a fraction of the model rate "
        "(below 0.5, its Nyquist frequency); 0 = none (default 0.25: 125 Hz beside the default 500 Hz model)",
    )
    p.add_argument(
        "--stroke",
        type=stroke_pair,
        default=None,
        metavar="LO,HI",
        help="clamp the reference into LO..HI µm (default: the --plant's declared stroke when given, else the "
        "recorded references' range, no margin)",
    )
    p.add_argument(
        "--plant",
        metavar="FILE|NAME",
        default=None,
        type=plant_argument,
        help="the plant the data were recorded on (a preset name or TOML file, as excite's --plant): the "
        "model's references stay inside its declared stroke (default: the data alone set the stroke)",
    )
    add_plant_settings_option(p)
    p.add_argument(
        "--epochs",
        type=positive_int,
        default=DEFAULT_EPOCHS,
        help=f"maximum epochs (default {DEFAULT_EPOCHS}; early stopping on validation)",
    )
    p.add_argument(
        "--seq-len",
        type=positive_int,
        default=DEFAULT_SEQ_LEN,
        help=f"training chunk length in model steps (default {DEFAULT_SEQ_LEN})",
    )
    p.add_argument("--lr", type=positive_float, default=DEFAULT_LR, help=f"Adam learning rate (default {DEFAULT_LR:g})")
    p.add_argument(
        "--seed", type=whole_number_at_least(0), default=0, help="seed for initialisation and shuffling (default 0)"
    )
    p.add_argument("--device", choices=["cpu", "cuda"], default="cpu", help="training device (default cpu)")
    p.add_argument("--threads", type=positive_int, default=None, help=f"CPU threads (default: {DEFAULT_THREADS})")
    add_read_options(p)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    # Here, not at the top: parsing and --help load neither torch nor scipy.
    from piezotrack.io import read_trajectories
    from piezotrack.learn.closed_lstm import ClosedLSTM
    from piezotrack.learn.model_file import save_model
    from piezotrack.methods.contract import fit_method

    past, future = (None, None) if args.window is _DEFAULT_WINDOW else args.window  # None: fit the loop rate
    options = read_options(args)
    check_inputs({"--data": args.data})
    check_output(args.out, "--out", inputs=args.data)
    recordings = []
    for path in args.data:
        recordings += read_trajectories(path, options=options, required=("reference", "actual"))
    rates = {round(r.rate_hz, 6) for r in recordings}
    if len(rates) > 1:
        raise DataError(f"the data files have different sample rates {sorted(rates)} Hz; train on one rate")
    stroke = _stroke(args, recordings)
    estimator = ClosedLSTM(
        network="linear" if args.method == "linear" else args.network,
        prefer_simple=not args.keep_learned,
        features=FeatureSpec(args.features, target=args.target, interpolation=args.interpolation),
        timing=Timing(
            model_rate_hz=args.model_rate, past_ms=past, future_ms=future, filter_fraction=args.input_filter or None
        ),
        train=train_config(args),
        stroke_um=stroke,
    )
    fit_method(estimator, recordings=recordings, progress=not args.no_progress)
    save_model(args.out, estimator.model_)
    h = estimator.history_
    env = estimator.model_.envelope
    spec = estimator.features_
    rate = 1.0 / estimator.model_.model_dt
    filt = f"{estimator.input_filter_hz_:g} Hz input filter" if estimator.input_filter_hz_ else "no input filter"
    print(describe_spec(spec, 1.0 / estimator.model_.loop_dt, estimator.input_filter_hz_))
    print(
        f"model rate {rate:g} Hz ({spec.decimation} loop samples per step), window {spec.past},{spec.future} "
        f"steps, {filt}, {spec.interpolation} interpolation"
    )
    learned = estimator.model_.meta.get("learned", args.network)
    held = ", ".join(h.get("val_names", [])) or "none"
    print(f"validation: by {h.get('by', 'trajectory')}, held out from {held}")
    if h.get("fit") == "least squares":
        print(
            f"fitted {learned} by least squares on {len(recordings)} trajectories: validation loss "
            f"{h['best_val_loss']:.3e} (untrained {h['initial_val_loss']:.3e})"
        )
    else:
        print(
            f"trained {learned} on {len(recordings)} trajectories: best validation loss "
            f"{h['best_val_loss']:.3e} at epoch {h['best_epoch']} of {len(h['val_loss'])} (untrained "
            f"{h['initial_val_loss']:.3e}; losses are mean squares over the target's variance)"
        )
    if not h["best_val_loss"] < h["initial_val_loss"]:
        log.warning(
            "training never beat the untrained network on the held-out data (best %.3e, untrained "
            "%.3e): the model learned nothing that carries over; check the data, or give more varied "
            "recordings",
            h["best_val_loss"],
            h["initial_val_loss"],
        )
    if estimator.validation_ is not None:
        print(estimator.validation_.format())
        print(estimator.validation_.verdict())
    if estimator.selected_ != learned:
        print(
            f"kept the {estimator.selected_} inverse, not the {learned} network (train --keep-learned keeps "
            "the network)"
        )
    print(
        f"envelope: position {env.stroke_um[0]:.2f}..{env.stroke_um[1]:.2f} µm, "
        f"|v| <= {env.velocity_um_s:.0f} µm/s, |a| <= {env.acceleration_um_s2:.3g} µm/s^2"
    )
    health = estimator.model_.meta.get("data_health", {})
    for line in health.get("findings", []):
        print(f"data: {line}")
    if health.get("left_out_samples"):
        print(
            f"data: left {health['left_out_samples']} samples out of training: saturated (the inverse is not "
            "unique where the loop runs at its limit) or in the step response of a reference that jumps"
        )
    if health.get("envelope_from") == "actual":
        print("data: the references jump, so the envelope and the slew limit come from the actual motion")
    print(f"wrote {args.out}")
    return 0


def _stroke(args: argparse.Namespace, recordings: list) -> tuple[float, float] | None:
    """--stroke, else the --plant's declared stroke, else None: the recorded references' range, no margin.

    A margin beyond what was recorded could reach past the stage; only the
    plant's declaration says how far it really goes.
    """
    if args.plant is None:
        return args.stroke
    limits = load_plant_config(args).limits
    p_lo, p_hi = limits.stroke_min_um, limits.stroke_max_um
    if args.stroke is None:
        return p_lo, p_hi
    if args.stroke[0] < p_lo or args.stroke[1] > p_hi:
        raise ConfigError(
            f"--stroke {args.stroke[0]:g},{args.stroke[1]:g} µm reaches outside the --plant's declared stroke "
            f"[{p_lo:g}, {p_hi:g}] µm; give a --stroke inside it, or leave --stroke out"
        )
    return args.stroke
