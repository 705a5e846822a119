"""``piezotrack validate``: score any model offline on any recording, beside the simple inverses."""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path

from piezotrack.cli.options import add_command, add_input_files_option, add_read_options, read_options
from piezotrack.cli.paths import check_inputs, check_output_dir

log = logging.getLogger(__name__)

HELP = """\
Score a model on recordings it has not seen, before it touches the rig.

The score of an inverse on a recording: its recorded actual position goes in
as the desired trajectory, and a perfect inverse gives back what was sent
(the reference of a closed loop, for a model from 'piezotrack train'; the
voltage of an open loop, for one from 'piezotrack identify'). The rms error
is printed in the recording's own units, beside the simple inverses a
careful engineer would try first:

  trivial   closed loop: reference = actual; open loop: a least-squares
            gain and offset fitted on these recordings
  FIR       a least-squares linear FIR inverse with preview fitted on these
            recordings themselves (the best any linear inverse does here)

A model that does not beat them is not worth playing on the rig: the last
line says so. The table the model was trained with (its held-out data) is
printed first when the model file has one.

With --out DIR: validation.json, validation.md and validation.png (the
recorded and the predicted signal and their difference) are written there.

example:
  piezotrack validate --model model.ptk --data held_out.csv --out validation/
"""

ONE_LINE = "score a model on recordings against the simple inverses"


def register(sub: argparse._SubParsersAction) -> None:
    p = add_command(sub, "validate", ONE_LINE, HELP)
    p.add_argument("--model", required=True, metavar="MODEL", help="model file from 'train' or 'identify'")
    add_input_files_option(
        p, "--data", many=True, help="recordings with reference_um (closed loop) or voltage_V (open loop) and actual_um"
    )
    p.add_argument("--out", default=None, metavar="DIR", help="folder for validation.json, .md and .png")
    add_read_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    # Here, not at the top: parsing and --help load neither torch nor scipy.
    from piezotrack.io import read_trajectories
    from piezotrack.learn.model_file import MAPS_REFERENCE, MAPS_VOLTAGE, load_model, read_description
    from piezotrack.learn.simple_inverses import ValidationTable

    check_inputs({"--model": args.model, "--data": args.data})
    out = check_output_dir(args.out) if args.out else None
    desc = read_description(args.model)
    open_loop = desc.get("maps") == MAPS_VOLTAGE
    target = "voltage" if open_loop else "reference"
    if open_loop:
        from piezotrack.baselines.identify import load_feedforward

        model = load_feedforward(args.model)
        # a PI model has no rate; a network runs at the rate it was trained at (as feedforward reads)
        rate = None if model.kind == "pi" or model.loop_dt is None else 1.0 / model.loop_dt
    else:
        model = load_model(args.model, expect=MAPS_REFERENCE)
        rate = 1.0 / model.loop_dt
    recordings = []
    for path in args.data:
        recordings += read_trajectories(
            path, options=read_options(args), required=(target, "actual"), expected_rate_hz=rate
        )
    stored = desc.get("meta", {}).get("validation")
    if stored:
        print("when trained: " + ValidationTable.from_dict(stored).format())
    table, predicted = (_open_loop if open_loop else _closed_loop)(model, recordings)
    print(table.format())
    print(table.verdict())
    if out is not None:
        _write(out, table, recordings, predicted, target)
        print(f"wrote validation.json, validation.md and validation.png to {out}")
    return 0


def _closed_loop(model, recordings: list):
    from piezotrack.learn.networks import network_label
    from piezotrack.learn.validation import inverse_of_actual, score_model

    name = model.meta.get("selected") or network_label(model.network)
    predicted = [inverse_of_actual(model, r["actual"], r.dt) for r in recordings]
    return score_model(model, recordings, name=f"model ({name})", predicted=predicted), predicted


def _open_loop(model, recordings: list):
    import numpy as np

    from piezotrack.learn.simple_inverses import FIR, TRIVIAL, fit_fir_inverse, fit_gain_offset, score_inverses
    from piezotrack.learn.validation import FIR_TAPS_S, describe_segments, warnings_quieted

    with warnings_quieted("piezotrack"):
        predicted = [np.asarray(model.feedforward(r["actual"], allow_extrapolation=True), float) for r in recordings]
    actual = [r["actual"] for r in recordings]
    voltage = [r["voltage"] for r in recordings]
    taps = max(4, int(round(FIR_TAPS_S / recordings[0].dt)))
    trivial = fit_gain_offset(actual, voltage)
    fir = fit_fir_inverse(actual, voltage, past=taps, future=taps)
    segments = [(i, slice(0, r.n)) for i, r in enumerate(recordings)]
    table = score_inverses(
        {
            f"model ({model.kind})": predicted,
            TRIVIAL: [trivial.predict(a) for a in actual],
            f"{FIR} {taps}+{taps} (fitted here)": [fir.predict(a) for a in actual],
        },
        voltage,
        "V",
        held_out=describe_segments(segments, recordings).replace("held-out ", ""),
        notes={TRIVIAL: "gain and offset fitted here"},
    )
    return table, predicted


def _write(out: Path, table, recordings: list, predicted: list, target: str) -> None:
    from piezotrack.io.atomic import atomic_write_text

    atomic_write_text(out / "validation.json", json.dumps(table.to_dict(), indent=2) + "\n")
    atomic_write_text(
        out / "validation.md", "# Validation\n\n```\n" + table.format() + "\n" + table.verdict() + "\n```\n"
    )
    _figure(out / "validation.png", recordings[0], predicted[0], target, table.unit)


def _figure(path: Path, rec, predicted, target: str, unit: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from piezotrack.io.atomic import atomic_write
    from piezotrack.trajectory import unit_shown

    shown = unit_shown(unit)
    t = rec.time
    fig, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(9, 5.5), constrained_layout=True)
    top.plot(t, rec[target], lw=1.0, label=f"recorded {target}")
    top.plot(t, predicted, lw=0.8, label=f"model's {target} from the recorded actual position")
    top.set_ylabel(f"{target} ({shown})")
    fig.suptitle(f"{rec.name or 'recording'}: the inverse applied to the recorded actual position")
    top.legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=2, fontsize=8, frameon=False)
    bottom.plot(t, predicted - rec[target], lw=0.8, color="C3")
    bottom.set_ylabel(f"model − recorded ({shown})")
    bottom.set_xlabel("time (s)")
    with atomic_write(path, "wb") as handle:
        fig.savefig(handle, format="png", dpi=110)
    plt.close(fig)
