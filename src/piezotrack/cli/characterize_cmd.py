"""``piezotrack characterize``: the frequency response (Bode plot, coherence, -3 dB bandwidth) of a loop.

Runs :func:`piezotrack.characterize.frequency_response` on a recording (``--data``) or on the twin
(``--plant``), with ``--model`` also on the compensated loop, and writes the Bode plot, a Markdown table
and JSON; ``--write-multisine`` writes the excitation to play on a rig instead.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import shlex
from pathlib import Path

from piezotrack.cli.options import (
    add_command,
    add_count_option,
    add_plant_option,
    add_progress_option,
    add_read_options,
    add_seed_option,
    load_plant,
    non_negative_float,
    plant_settings_words,
    plant_words,
    positive_float,
    read_options,
)
from piezotrack.cli.paths import check_inputs, check_output, check_output_dir
from piezotrack.errors import ConfigError, DataError, EnvelopeError
from piezotrack.io.files import WRITE_SUFFIXES

log = logging.getLogger(__name__)

#: The files written into --out.
FIGURE, TABLE, DATA = "bode.png", "bode.md", "bode.json"
#: The compensated loop's deviation from 0 dB and 0 deg is summarised up to this frequency (or the loop's bandwidth).
DEVIATION_HZ = 20.0

ONE_LINE = "Bode plot, coherence and -3 dB bandwidth of a loop, from a recording or the twin (and with a model)"

DESCRIPTION = """\
Measure the frequency response of a closed loop: how much of each frequency of
the reference reaches the measured position (magnitude, dB) and how late
(phase, degrees), with the coherence that says which frequencies the data can
tell, and the -3 dB bandwidth (where the magnitude has fallen 3 dB below its
low-frequency value, as 'piezotrack feasibility' defines it).

From a recording (--data REC): REC holds time_s, reference_um and actual_um
(any layout the read options describe). The response is the H1 estimate,
cross spectrum over the reference's spectrum (Welch averaging), at every
frequency of its grid. A periodic reference (a multisine) is found and
analysed in whole periods from where it is periodic. Frequencies the
reference does not excite, or where noise swamps the response, have a low
coherence: they are drawn grey and left out, and the bandwidth says when the
excitation cannot tell it (not reached within the coherent band, a gap, no
low frequencies). Get a good recording by playing the multisine this command
writes (--write-multisine FILE) and recording the measured position.

On the twin (--plant NAME|FILE): a multisine (18 lines, 2-150 Hz, 4 µm around
mid-stroke, within half the declared speed) is played and read line by line.

With --model M (from 'piezotrack train'): the compensated loop too, desired
to measured position, which should be flat (0 dB, 0 deg) where the model
works. On --plant the multisine goes through the model (as 'piezotrack
compensate' does) and then the twin. On --data the recording must have been
made with the model in the loop: it must hold desired_um (the trajectory given
to the model), reference_um (what the model sent to the loop) and actual_um.

Writes into DIR (made if missing; these files replaced):
  bode.png   magnitude, phase and coherence against frequency (log axis)
  bode.md    the bandwidth and a table of the coherent frequencies
  bode.json  the same, every frequency with its coherence
"""

EXAMPLES = """\
examples:
  piezotrack characterize --write-multisine ms.csv    # the excitation to record
  piezotrack simulate --reference ms.csv --out rec.csv    # on a rig: play it
  piezotrack characterize --data rec.csv --out bode/
  piezotrack characterize --plant reference --model model.ptk --max-frequency 20 \\
      --out bode/
  piezotrack characterize --data lab.csv --map t=time_s,r=reference_um,y=actual_um \\
      --units actual=mm --out bode/
"""


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = add_command(subparsers, "characterize", ONE_LINE, DESCRIPTION, EXAMPLES)
    source = parser.add_argument_group("what is characterised (one of)")
    source.add_argument("--data", metavar="REC", help="a recording with time_s, reference_um, actual_um")
    add_plant_option(source)
    source.add_argument(
        "--write-multisine",
        metavar="FILE",
        help=f"write the multisine to play and record ({' or '.join(WRITE_SUFFIXES)}: time_s, reference_um and "
        "desired_um, at the --plant's rate, stroke and speed), and do nothing else",
    )
    parser.add_argument("--out", metavar="DIR", help="folder for bode.png, bode.md and bode.json (made if missing)")
    parser.add_argument("--model", metavar="M", help="model file from 'piezotrack train': add the compensated loop")
    parser.add_argument(
        "--allow-extrapolation",
        action="store_true",
        help="with --model on --plant: compensate the multisine even outside the model's training envelope",
    )
    multisine = parser.add_argument_group("the multisine (on --plant and for --write-multisine)")
    add_count_option(
        multisine,
        "--periods",
        at_least=1,
        default=None,
        help="whole 0.5 s periods after the faded-in one (default: 3 on --plant, 8 written)",
    )
    multisine.add_argument(
        "--amplitude", type=positive_float, default=4.0, metavar="UM", help="peak excursion, µm (default: 4)"
    )
    multisine.add_argument(
        "--max-frequency",
        type=positive_float,
        default=None,
        metavar="HZ",
        help="leave out lines above HZ (on --data: frequencies above HZ); default all lines, to 150 Hz",
    )
    add_seed_option(parser, help="seed of the twin's sensor noise on --plant (default: 0)")
    estimate = parser.add_argument_group("the estimate from a recording (--data)")
    estimate.add_argument(
        "--segment",
        dest="segment_s",
        type=positive_float,
        default=None,
        metavar="S",
        help="Welch segment, s: the frequency grid is 1/S (default: whole periods of a periodic reference, "
        "else the longest up to 2 s that leaves four segments)",
    )
    estimate.add_argument(
        "--skip", dest="skip_s", type=non_negative_float, default=0.0, metavar="S", help="leave out the first S s"
    )
    estimate.add_argument(
        "--min-coherence",
        dest="min_coherence",
        type=_fraction,
        default=None,
        metavar="C",
        help="coherence below which a frequency is not trusted (default: 0.9)",
    )
    estimate.add_argument(
        "--trajectory", metavar="NAME", default=None, help="which trajectory of a file that holds several"
    )
    add_read_options(parser)
    add_progress_option(parser)
    parser.set_defaults(func=run)


def _fraction(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not 0 <= value <= 1:
        raise argparse.ArgumentTypeError(f"a coherence between 0 and 1, e.g. 0.9; got {text!r}")
    return value


def _command(args: argparse.Namespace) -> str:
    words = ["piezotrack", "characterize"]
    words += ["--data", str(args.data)] if args.data else plant_words(args.plant) + plant_settings_words(args)
    words += ["--out", str(args.out)] + (["--model", str(args.model)] if args.model else [])
    return shlex.join(words)


def _multisine_options(args: argparse.Namespace, periods: int) -> dict:
    from piezotrack.analysis.frequency_response import DEFAULT_FREQUENCIES_HZ

    lines = [f for f in DEFAULT_FREQUENCIES_HZ if args.max_frequency is None or f <= args.max_frequency]
    if len(lines) < 2:
        raise ConfigError(
            f"--max-frequency {args.max_frequency:g} leaves {len(lines)} of the multisine's lines "
            f"({', '.join(f'{f:g}' for f in DEFAULT_FREQUENCIES_HZ)} Hz); give at least {DEFAULT_FREQUENCIES_HZ[1]:g}"
        )
    return {"frequencies_hz": lines, "periods": args.periods or periods, "amplitude_um": args.amplitude}


def _check_sources(args: argparse.Namespace) -> None:
    if args.write_multisine:
        if args.data or args.out or args.model:
            raise ConfigError("--write-multisine writes the excitation only: leave out --data, --out and --model")
        return
    if bool(args.data) == _twin_given(args):
        raise ConfigError(
            "give --data REC (a recording to characterise) or --plant NAME|FILE (the twin, e.g. --plant reference), "
            "one of them; or --write-multisine FILE for the excitation to record"
        )
    if not args.out:
        raise ConfigError("--out DIR is needed: the folder for bode.png, bode.md and bode.json")


def _twin_given(args: argparse.Namespace) -> bool:
    return args.plant is not None or bool(getattr(args, "plant_settings", None))


def _write_multisine(args: argparse.Namespace) -> int:
    from piezotrack.characterize import multisine_excitation
    from piezotrack.io import write_trajectories

    out = check_output(args.write_multisine, "--write-multisine", inputs=[args.plant], suffixes=WRITE_SUFFIXES)
    plant = load_plant(args)
    excitation = multisine_excitation(plant, **_multisine_options(args, 8))
    write_trajectories(out, [excitation], signals=["reference", "desired"])
    print(
        f"wrote the multisine ({excitation.duration:g} s at {excitation.rate_hz:g} Hz: a faded-in period, then "
        f"{args.periods or 8} of 0.5 s) to {out}\nplay its reference_um on the loop, record the measured position "
        f"as actual_um, then: piezotrack characterize --data REC --out DIR"
    )
    return 0


def _recording(args: argparse.Namespace):
    from piezotrack.io import read_trajectories

    recordings = read_trajectories(args.data, options=read_options(args), required=("reference", "actual"))
    if args.trajectory is not None:
        chosen = [r for r in recordings if r.name == args.trajectory]
        if not chosen:
            raise DataError(f"--data {args.data} has no trajectory {args.trajectory!r}; it has {_names(recordings)}")
        return chosen[0]
    if len(recordings) > 1:
        raise DataError(
            f"--data {args.data} holds {len(recordings)} trajectories ({_names(recordings)}); choose one with "
            "--trajectory NAME"
        )
    return recordings[0]


def _names(recordings: list) -> str:
    return ", ".join(repr(r.name) for r in recordings[:10]) + (", ..." if len(recordings) > 10 else "")


def _estimator(args: argparse.Namespace, dt: float):
    """The model of --model as a ClosedLSTM, checked against the loop's rate."""
    from piezotrack.learn.closed_lstm import ClosedLSTM
    from piezotrack.learn.model_file import MAPS_REFERENCE, load_model
    from piezotrack.learn.validation import stored_warning

    model = load_model(args.model, expect=MAPS_REFERENCE)
    warning = stored_warning(model.meta)
    if warning:
        log.warning("%s: %s", args.model, warning)
    if not math.isclose(model.loop_dt, dt, rel_tol=1e-6):
        raise ConfigError(
            f"--model {args.model} was trained on a loop at {1 / model.loop_dt:g} Hz, and this loop runs at "
            f"{1 / dt:g} Hz; characterise it with a model trained at its rate"
        )
    return ClosedLSTM.from_model(model)


def _check_recorded_compensation(args: argparse.Namespace, recording) -> None:
    """Warn where the recording's reference is not what --model makes of its desired trajectory."""
    import numpy as np

    from piezotrack.learn.validation import warnings_quieted
    from piezotrack.trajectory import Trajectory

    estimator = _estimator(args, recording.dt)
    with warnings_quieted("piezotrack"):
        made = estimator.compensate(
            Trajectory(recording.dt, {"desired": recording["desired"]}), allow_extrapolation=True
        )["reference"]
    differs = float(np.sqrt(np.mean((made - recording["reference"]) ** 2)))
    if differs > 0.02 * max(float(np.ptp(recording["desired"])), 1e-9):
        log.warning(
            "%s: its reference_um differs from what %s makes of its desired_um by %.3g µm rms: was the recording "
            "made with this model in the loop?",
            args.data,
            args.model,
            differs,
        )


def _on_data(args: argparse.Namespace, bar) -> tuple[dict, str]:
    from piezotrack.characterize import frequency_response

    recording = _recording(args)
    bar.update()
    options = {"segment_s": args.segment_s, "skip_s": args.skip_s, "f_max_hz": args.max_frequency}
    if args.min_coherence is not None:
        options["min_coherence"] = args.min_coherence
    loops = {"closed loop": frequency_response(recording, **options)}
    bar.update()
    if args.model:
        if "desired" not in recording:
            raise DataError(
                f"--data {args.data} has no desired_um column, which the compensated loop (--model) needs: record "
                "with the model in the loop, keeping the desired trajectory you gave it (desired_um), the reference "
                "it sent (reference_um, e.g. from 'piezotrack compensate') and the measured position (actual_um); "
                "or characterise the model on the twin with --plant"
            )
        _check_recorded_compensation(args, recording)
        loops["compensated loop"] = frequency_response(recording, input="desired", **options)
    bar.update()
    return loops, f"{args.data} ({recording.n} samples at {recording.rate_hz:g} Hz)"


def _on_plant(args: argparse.Namespace, bar) -> tuple[dict, str]:
    from piezotrack.characterize import frequency_response
    from piezotrack.trajectory import Trajectory

    plant = load_plant(args)
    bar.update()
    multisine = _multisine_options(args, 3)
    loops = {"closed loop": frequency_response(plant, seed=args.seed, **multisine)}
    bar.update()
    if args.model:
        estimator = _estimator(args, plant.dt)

        def compensate(desired):
            desired_run = Trajectory(plant.dt, {"desired": desired})
            return estimator.compensate(desired_run, allow_extrapolation=args.allow_extrapolation)["reference"]

        try:
            loops["compensated loop"] = frequency_response(plant, compensator=compensate, seed=args.seed, **multisine)
        except EnvelopeError as exc:
            raise EnvelopeError(
                f"the multisine leaves the training envelope of --model {args.model}: {exc} (--allow-extrapolation, "
                "or --amplitude / --max-frequency for a slower multisine)",
                problems=exc.problems,
            ) from None
    bar.update()
    source = " ".join(plant_words(args.plant)[1:] + plant_settings_words(args)) or "the reference twin"
    return loops, f"the twin ({source}), seed {args.seed}"


def _deviation(response) -> dict:
    """The compensated loop's largest |magnitude| and |phase| up to :data:`DEVIATION_HZ` (coherent points)."""
    import numpy as np

    upto = (response.frequency_hz <= DEVIATION_HZ) & response.coherent
    if not upto.any():
        return {}
    return {
        "up_to_hz": DEVIATION_HZ,
        "max_abs_magnitude_db": float(np.abs(response.magnitude_db[upto]).max()),
        "max_abs_phase_deg": float(np.abs(response.phase_deg[upto]).max()),
    }


def _figure(loops: dict, path: Path) -> None:
    from piezotrack.experiments.figures import COLORS, new_figure, save_figure

    fig, axes = new_figure(3, 1, height_in=7.2, sharex=True)
    names = {
        "closed loop": "closed loop (reference → measured)",
        "compensated loop": "compensated (desired → measured)",
    }
    for k, (name, response) in enumerate(loops.items()):
        response.plot(axes, colors=COLORS, color=COLORS[k], label=names[name])
    axes[0].set_title("Frequency response: " + " and ".join(loops))
    save_figure(fig, path)


def _markdown(loops: dict, source: str, command: str, deviation: dict) -> str:
    lines = ["# Frequency response", "", f"Source: {source}.", "", "Produced by:", "", "```", command, "```", ""]
    lines += ["| loop | input -> output | method | -3 dB bandwidth | coherent band |", "|---|---|---|---|---|"]
    for name, r in loops.items():
        lo, hi = r.coherent_band_hz
        lines.append(f"| {name} | {r.input} -> {r.output} | {r.method} | {r.bandwidth_text} | {lo:g} to {hi:g} Hz |")
    if deviation:
        lines += [
            "",
            f"The compensated loop up to {deviation['up_to_hz']:g} Hz: |magnitude| at most "
            f"{deviation['max_abs_magnitude_db']:.2f} dB, |phase| at most {deviation['max_abs_phase_deg']:.1f} deg.",
        ]
    for name, r in loops.items():
        lines += ["", f"## {name.capitalize()}", "", r.markdown()]
    return "\n".join(lines) + "\n"


def run(args: argparse.Namespace) -> int:
    # Here, not at the top: parsing and --help load neither numpy, scipy, matplotlib nor torch.
    from tqdm.auto import tqdm

    from piezotrack.io import atomic_write_text

    _check_sources(args)
    check_inputs({"--data": args.data, "--plant": args.plant, "--model": args.model})
    if args.write_multisine:
        return _write_multisine(args)
    out = check_output_dir(args.out, "--out", inputs=[args.data, args.plant, args.model], writes=(FIGURE, TABLE, DATA))
    steps = 3
    with tqdm(total=steps, desc="characterize", unit="step", disable=True if args.no_progress else None) as bar:
        loops, source = (_on_data if args.data else _on_plant)(args, bar)
    deviation = _deviation(loops["compensated loop"]) if "compensated loop" in loops else {}
    out.mkdir(parents=True, exist_ok=True)
    _figure(loops, out / FIGURE)
    command = _command(args)
    atomic_write_text(out / TABLE, _markdown(loops, source, command, deviation))
    record = {"source": source, "command": command, **{n.replace(" ", "_"): r.to_dict() for n, r in loops.items()}}
    if deviation:
        record["compensated_deviation"] = deviation
    atomic_write_text(out / DATA, json.dumps(record, indent=2, allow_nan=False) + "\n")
    for name, response in loops.items():
        print(f"{name}: {response.summary()}")
    if deviation:
        print(
            f"compensated loop up to {DEVIATION_HZ:g} Hz: within ±{deviation['max_abs_magnitude_db']:.2f} dB and "
            f"±{deviation['max_abs_phase_deg']:.1f} deg of a perfect loop"
        )
    print(f"wrote {out / FIGURE}, {out / TABLE} and {out / DATA}")
    return 0
