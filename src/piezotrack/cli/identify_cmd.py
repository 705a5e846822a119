"""``piezotrack identify``: fit a feed-forward model (PI or Open-LSTM) on open-loop recordings."""

from __future__ import annotations

import argparse

from piezotrack.cli.checks import ms_pair
from piezotrack.cli.options import (
    add_command,
    add_input_files_option,
    add_progress_option,
    add_read_options,
    add_seed_option,
    non_negative_float,
    positive_float,
    positive_int,
    read_options,
    train_config,
)
from piezotrack.errors import ConfigError
from piezotrack.learn.defaults import DEFAULT_MODEL_RATE_HZ, DEFAULT_SEQ_LEN, DEFAULT_THREADS, OPEN_LOOP_WINDOWS_MS
from piezotrack.learn.features import FEATURE_SETS, FeatureSpec, Timing
from piezotrack.registry_names import IDENTIFY_METHODS, NETWORK_NAMES, identify_method_name

HELP = """\
Identify the open-loop actuator, voltage -> position, from recordings of
it without feedback, as a feed-forward model (desired position -> voltage)
for 'piezotrack feedforward'.

Each data file holds one or more trajectories with columns time_s,
voltage_V (the amplifier voltage) and actual_um (the measured position),
sampled uniformly; CSV, MATLAB .mat or .npz. Use --map to rename columns.

  --method pi        a Prandtl-Ishlinskii hysteresis model (NNLS, seconds),
                     inverted analytically; rate-independent
  --method open_lstm an LSTM trained on position -> voltage (minutes)
  --method linear    the linear network: a least-squares map of the same
                     window of positions (seconds)

The feed-forward is clamped to the voltage range of the recordings.

Before fitting, each recording is checked: a leading rest and steps (with
their ringing) before the steady excitation are left out of the fit and
said so (--keep-transients fits them); a hysteresis loop that runs the
wrong way (output leading input: swapped columns, an inverted sign) is
refused (--accept-orientation fits it anyway); a fit that explains nothing
(residual >= 0.9 of the signal's rms) is an error. A time block of each
recording (--validation, default 0.2 of it, placed to cover its voltage
range) is held out; the model is scored there in V against a least-squares
gain and offset, a least-squares FIR inverse with preview and (beside an
Open-LSTM) the PI inverse. The table is printed and stored in the model
file; 'piezotrack feedforward' warns if the model did not beat a simple
inverse.

example:
  piezotrack identify --data open_loop.csv --method pi --out pi.ptk
  piezotrack feedforward --model pi.ptk --desired path.csv --out path_volts.csv
"""


ONE_LINE = "open-loop recordings -> feed-forward model"


def register(sub: argparse._SubParsersAction) -> None:
    p = add_command(sub, "identify", ONE_LINE, HELP)
    add_input_files_option(p, "--data", many=True, help="open-loop recordings (CSV, .mat, .npz)")
    p.add_argument(
        "--method",
        required=True,
        type=identify_method_name,
        choices=IDENTIFY_METHODS,
        help="pi, open_lstm or linear (open-lstm, the older spelling, also reads)",
    )
    p.add_argument("--out", required=True, metavar="MODEL", help="model file to write (e.g. pi.ptk)")
    p.add_argument(
        "--skip",
        type=non_negative_float,
        default=0.0,
        metavar="S",
        help="leading seconds of each recording left out of the fit, at least (default 0; a leading rest "
        "and steps are found and left out anyway)",
    )
    p.add_argument(
        "--keep-transients",
        action="store_true",
        help="fit the leading rest and steps with ringing too (default: left out)",
    )
    p.add_argument(
        "--accept-orientation",
        action="store_true",
        help="fit a hysteresis loop that runs the wrong way (default: refused)",
    )
    p.add_argument(
        "--validation",
        type=fraction_below_half,
        default=0.2,
        metavar="FRACTION",
        help="share of each recording held out as a validation block (default 0.2; 0 = none)",
    )
    g = p.add_argument_group("pi")
    g.add_argument("--operators", type=positive_int, default=10, help="play operators (default 10)")
    g = p.add_argument_group("open_lstm and linear")
    g.add_argument("--network", choices=sorted(NETWORK_NAMES), default="lstm", help="network (default lstm)")
    g.add_argument("--hidden", type=positive_int, default=64, help="recurrent units per layer (default 64)")
    g.add_argument("--features", choices=list(FEATURE_SETS), default="pos+vel", help="feature set (default pos+vel)")
    g.add_argument(
        "--window",
        type=ms_pair,
        default=None,
        metavar="PAST_MS,FUTURE_MS",
        help="past and future window, ms (default: each of "
        + ", ".join(f"{w:g},{w:g}" for w in OPEN_LOOP_WINDOWS_MS)
        + " is trained and the one with the lowest validation error kept; the choice is printed)",
    )
    g.add_argument(
        "--model-rate",
        type=positive_float,
        default=None,
        metavar="HZ",
        help="rate of the network, Hz; must divide the loop rate "
        f"(default {DEFAULT_MODEL_RATE_HZ:g}, or the loop rate if slower)",
    )
    g.add_argument(
        "--input-filter",
        type=non_negative_float,
        default=0.25,
        metavar="FRACTION",
        help="zero-phase low-pass on the measured positions as a fraction of the model rate; 0 = none "
        "(default 0.25: 125 Hz beside the default 500 Hz model)",
    )
    g.add_argument("--epochs", type=positive_int, default=60, help="maximum epochs (default 60)")
    g.add_argument(
        "--seq-len",
        type=positive_int,
        default=DEFAULT_SEQ_LEN,
        help=f"training chunk, model steps (default {DEFAULT_SEQ_LEN})",
    )
    add_seed_option(g, help="initialisation and shuffling seed (whole number >= 0; default 0)")
    g.add_argument("--threads", type=positive_int, default=None, help=f"CPU threads (default: {DEFAULT_THREADS})")
    add_progress_option(g, help="no progress bar")
    add_read_options(p)
    p.set_defaults(func=run)


def fraction_below_half(text: str) -> float:
    value = non_negative_float(text)
    if not value < 0.5:
        raise argparse.ArgumentTypeError(f"must be a fraction in [0, 0.5), got {text!r}")
    return value


def run(args: argparse.Namespace) -> int:
    # Here, not at the top: parsing and --help load neither torch nor numba.
    from piezotrack.baselines.identify import identify_open_loop, save_feedforward
    from piezotrack.io import read_trajectories

    recordings = []
    for path in args.data:
        recordings += read_trajectories(path, options=read_options(args), required=("voltage", "actual"))
    settings = None
    choices: list = []
    if args.method != "pi":  # a PI model has no window, no model rate and no network
        windows = [args.window] if args.window else [(w, w) for w in OPEN_LOOP_WINDOWS_MS]
        for past, future in windows:
            timing = Timing(args.model_rate, past, future, args.input_filter or None)
            try:
                spec, filter_hz = timing.resolve(recordings[0].rate_hz, FeatureSpec(args.features))
            except ConfigError:
                if args.window:
                    raise  # the window asked for does not fit this rate: say so
                continue  # a default window of too few model steps at this rate
            if (spec.past, spec.future) not in [(c.past, c.future) for c in choices]:
                choices.append(spec)
        if not choices:  # no default window fits: the fewest steps that make one
            timing = Timing(args.model_rate, None, None, args.input_filter or None)
            spec, filter_hz = timing.resolve(recordings[0].rate_hz, FeatureSpec(args.features))
            choices.append(spec)
        settings = dict(
            network=args.network,
            hidden=args.hidden,
            features=choices[0],
            input_filter_hz=filter_hz,
            train=train_config(args),
        )
    result = identify_open_loop(
        recordings,
        args.method,
        operators=args.operators,
        skip_s=args.skip,
        keep_transients=args.keep_transients,
        accept_orientation=args.accept_orientation,
        validation_fraction=args.validation,
        open_lstm=settings,
        feature_choices=choices if len(choices) > 1 else (),
        progress=not args.no_progress,
    )
    fitted = result.model
    save_feedforward(args.out, fitted, meta={"data": [str(p) for p in args.data], **result.meta()})
    for line in result.spans:
        print(line)
    for line in result.warnings:
        print(f"warning: {line}")
    if result.choice:
        print(result.choice)
    print(result.summary(len(recordings)))
    if result.validation is not None:
        print(result.validation.format())
        print(result.validation.verdict())
        table = result.validation
        pi_rows = [r for r in table.rows[1:] if r.name == "PI inverse"]
        if pi_rows and pi_rows[0].rms_error < table.learned.rms_error:
            print(
                f"the PI inverse did better on validation ({pi_rows[0].rms_error:.4g} against "
                f"{table.learned.rms_error:.4g} V rms): consider --method pi"
            )
    else:
        print("no validation: no recording long enough to hold a block out (or --validation 0)")
    print(f"wrote {args.out}")
    return 0
