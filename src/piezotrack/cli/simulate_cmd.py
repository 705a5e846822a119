"""``piezotrack simulate``: play reference trajectories on the digital twin.

Reads references with :func:`piezotrack.io.read_trajectories`, plays each
(``--repeat`` times, with fresh sensor noise each run) on a
:class:`~piezotrack.twin.TwinPlant` and writes what the twin measured with
:func:`piezotrack.io.write_trajectories` (atomically).
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from piezotrack.analysis.metrics import AT_LIMIT_WARN_SHARE, share_at_limits
from piezotrack.cli.options import (
    add_command,
    add_input_files_option,
    add_output_file_option,
    add_plant_option,
    add_read_options,
    add_seed_option,
    load_plant_config,
    positive_int,
    read_options,
)
from piezotrack.cli.paths import available_memory_bytes, check_inputs, check_memory, check_output
from piezotrack.errors import DataError
from piezotrack.io import read_trajectories, write_trajectories
from piezotrack.io.files import READ_SUFFIXES, WRITE_SUFFIXES
from piezotrack.plant import check_true_position
from piezotrack.trajectory import Trajectory
from piezotrack.twin.config import PlantConfig

log = logging.getLogger(__name__)

#: The signals written, in this order (columns reference_um, actual_um, true_um, voltage_V).
SIGNALS = ("reference", "actual", "true", "voltage")

DESCRIPTION = """\
Play reference trajectories on the digital twin (closed loop: PI controller,
amplifier, hysteresis, creep, mechanics with friction, noisy sensor).

Input (CSV, .mat or .npz, by the suffix of IN): columns
  time_s        sample times, s, uniformly spaced at the plant's rate
                (10 kHz = 0.0001 s for the reference twin; see --plant)
  reference_um  the reference position yr, µm, inside the plant's stroke
  trajectory    optional id column when the file holds several trajectories
                (rows of one trajectory contiguous)
Other columns are read but not played; text columns are left out. Files in
other layouts (no header, ';' and decimal commas, ms, mm, HDF5): see the read
options below.

Output (CSV or .npz, by the suffix of OUT), one row per sample:
  trajectory    id, present when there are several trajectories or --repeat > 1;
                with --repeat N the runs of trajectory NAME are NAME-r0 ... NAME-r<N-1>
  time_s        as in the input, s
  reference_um  the reference played, µm
  actual_um     the measured position (with sensor noise), µm
  true_um       the true (noise-free) position, µm
  voltage_V     the voltage commanded to the amplifier, V

Each run starts at rest at its first reference sample. Run k (counting every
run in file order) draws its noise from --seed and k, so the same seed and
input give the same output file.
"""

EXAMPLES = """\
examples:
  piezotrack simulate --reference sine.csv --out run.csv
  piezotrack simulate --reference tests.csv --out runs.npz --repeat 20 --seed 3
  piezotrack simulate --reference ref.csv --out run.csv --plant rig.toml
"""


ONE_LINE = "play reference trajectories (time_s, reference_um) on the digital twin"


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = add_command(subparsers, "simulate", ONE_LINE, DESCRIPTION, EXAMPLES)
    add_input_files_option(
        parser, "--reference", help=f"reference file ({', '.join(READ_SUFFIXES)}) with time_s and reference_um columns"
    )
    add_output_file_option(parser, WRITE_SUFFIXES)
    add_plant_option(parser)
    add_seed_option(
        parser,
        help="seed of the twin's sensor noise (whole number >= 0); the same seed gives the same output (default: 0)",
    )
    parser.add_argument(
        "--repeat",
        type=positive_int,
        default=1,
        metavar="N",
        help="play each trajectory N times, each with its own sensor noise (default: 1)",
    )
    add_read_options(parser)
    parser.set_defaults(func=run)


#: Estimated peak memory per output sample, bytes (four signals, the table and its text).
BYTES_PER_SAMPLE = 200


def _out_path(text: str, *inputs: str | None) -> Path:
    return check_output(text, "--out", inputs=inputs, suffixes=WRITE_SUFFIXES)


def _warn_voltage_limit(run_: Trajectory, config: PlantConfig) -> None:
    """Warn when the twin's commanded voltage sat at a limit: there it could not follow the reference."""
    low, high = config.voltage_range()
    share = share_at_limits(run_["voltage"], low, high)
    if share >= AT_LIMIT_WARN_SHARE:
        log.warning(
            "%s: the commanded voltage sat at the loop's limit (%g or %g V) for %.0f%% of the run; there "
            "the twin could not follow the reference (a slower, smaller or more central trajectory stays "
            "inside)",
            run_.name or "the run",
            low,
            high,
            100 * share,
        )


def run(args: argparse.Namespace) -> int:
    from tqdm.auto import tqdm  # here, not at the top: --help does not load it

    check_inputs({"--reference": args.reference, "--plant": args.plant})
    out = _out_path(args.out, args.reference, args.plant)
    from piezotrack.twin.plant import TwinPlant

    config = load_plant_config(args)
    plant = TwinPlant(config)
    references = read_trajectories(
        args.reference, options=read_options(args), required=("reference",), expected_rate_hz=config.sampling.rate_hz
    )
    samples = sum(r.n for r in references)
    check_memory(
        float(samples) * args.repeat * BYTES_PER_SAMPLE,
        f"--repeat {args.repeat} of {samples} reference samples",
        f"at most --repeat {max(1, int(available_memory_bytes() // max(1, samples * BYTES_PER_SAMPLE)))} would fit; "
        "or split the reference file",
    )
    plant.reset(seed=args.seed)
    named = len(references) > 1 or args.repeat > 1
    results: list[Trajectory] = []
    with tqdm(total=len(references) * args.repeat, desc="simulate", unit="run", disable=None) as bar:
        for ref in references:
            for i in range(args.repeat):
                try:
                    run_ = plant.run(ref)
                except DataError as exc:
                    raise DataError(f"{args.reference}: trajectory {ref.name!r}: {exc}", suggest=exc.suggest) from None
                name = f"{ref.name}-r{i}" if args.repeat > 1 else ref.name
                check_true_position(run_, plant.limits, f"{args.reference}: trajectory {name!r}")
                results.append(
                    Trajectory(ref.dt, {s: run_[s] for s in SIGNALS}, t0=ref.t0, name=name if named else ref.name)
                )
                _warn_voltage_limit(results[-1], config)
                bar.update()
    write_trajectories(out, results, signals=SIGNALS)
    print(
        f"wrote {len(results)} run{'s' if len(results) != 1 else ''} of the twin "
        f"({sum(r.n for r in results)} samples at {results[0].rate_hz:g} Hz) to {out}"
    )
    return 0
