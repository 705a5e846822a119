"""``piezotrack excite``: random NURBS training excitation, recorded on the twin.

The references come from :func:`piezotrack.trajectories.excitation.excitation_references`
(specs from slow up to ``--velocity``, see
:func:`piezotrack.trajectories.excitation.excitation_specs`) and are played on the twin in
batches through :func:`piezotrack.trajectories.excitation.record`. What the data set covers
is :func:`piezotrack.trajectories.nurbs.coverage` of the references, the signal
a trained model's envelope is taken from.
"""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from piezotrack.analysis.metrics import AT_LIMIT_WARN_SHARE, share_at_limits
from piezotrack.cli.options import (
    add_command,
    add_count_option,
    add_output_file_option,
    add_plant_option,
    add_seed_option,
    load_plant_config,
    positive_float,
)
from piezotrack.cli.paths import available_memory_bytes, check_inputs, check_memory, check_output
from piezotrack.errors import ConfigError
from piezotrack.io import atomic_write_text, write_trajectories
from piezotrack.io.files import WRITE_SUFFIXES
from piezotrack.plant import PlantLimits, check_true_position
from piezotrack.trajectory import Trajectory
from piezotrack.twin.config import PlantConfig

if TYPE_CHECKING:  # piezotrack.trajectories.excitation and the trajectories load scipy: run() imports them
    from piezotrack.trajectories.coverage import Coverage
    from piezotrack.trajectories.excitation import BandwidthRequest

log = logging.getLogger(__name__)

#: Name of trajectory ``i`` in the file.
NAME = "excite{}"

DESCRIPTION = """\
Generate random NURBS reference trajectories for training and, unless
--references-only, record them on the digital twin.

The references are spread over several speeds, from the paper's slow
control-point spacing (0.2-0.4 s) up to --velocity, the 99th percentile of
|velocity| of the fastest ones; they span -2..62 µm (2 µm past the nominal
0-60 µm working range, so that desired trajectories touching 0 or 60 µm turn
around inside the training data; narrowed to the plant's declared stroke) and
are sampled at the plant's rate (10 kHz for the reference twin).

Output (CSV or .npz, by the suffix of OUT), one row per sample:
  recorded:         trajectory, time_s, reference_um, actual_um, true_um, voltage_V
  --references-only: trajectory, time_s, reference_um
trajectory is the id (excite0, excite1, ...; absent when --count is 1),
actual_um the measured position (with sensor noise), true_um the noise-free
one, voltage_V the amplifier command. The file is written atomically.

With --bandwidth-hz F (and --amplitude-um), the excitation is specified by
what is to be tracked instead: half of the references are the NURBS above,
half band-limited random trajectories up to F Hz with amplitudes (largest
|x - centre|) over the --amplitude-um range; the velocity and acceleration a
sine of the largest amplitude at F needs (2 pi F A, (2 pi F)^2 A) are
printed. Recorded on the twin, the band-limited references are emphasised
by the inverse of the loop's measured magnitude (at most 5x), so that the
measured positions, which a model learns from, move by those amplitudes
above the loop's bandwidth too. The plant's declared limits must allow them (limits.velocity_um_s,
limits.acceleration_um_s2 in the --plant file).

Afterwards the range the references cover (position, |velocity|,
|acceleration|) is printed, which is what a model trained on the data can be
asked to track, and saved as JSON next to OUT (OUT.coverage.json).
"""

EXAMPLES = """\
examples:
  piezotrack excite --out excite.csv
  piezotrack excite --out fast.npz --count 80 --duration 2 --velocity 2000 --seed 7
  piezotrack excite --out rig_refs.csv --references-only   # to play on a real rig
  piezotrack excite --out fast.npz --bandwidth-hz 200 --amplitude-um 2:10 --plant reference_fast
"""


ONE_LINE = "generate training excitation (random NURBS) and record it on the twin"


class _DefaultVelocity:
    """:data:`piezotrack.trajectories.excitation.DEFAULT_VELOCITY_UM_S`, read when ``--help`` is printed:
    importing piezotrack.trajectories.excitation loads scipy, which building the parser does not need."""

    def __str__(self) -> str:
        from piezotrack.trajectories.excitation import DEFAULT_VELOCITY_UM_S

        return f"{DEFAULT_VELOCITY_UM_S:g}"


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = add_command(subparsers, "excite", ONE_LINE, DESCRIPTION, EXAMPLES)
    add_output_file_option(parser, WRITE_SUFFIXES)
    add_count_option(parser, "--count", at_least=1, default=40, help="number of trajectories (default: 40)")
    parser.add_argument(
        "--duration", type=positive_float, default=4.0, metavar="S", help="length of each trajectory, s (default: 4)"
    )
    velocity = parser.add_argument(
        "--velocity",
        type=positive_float,
        default=None,
        metavar="UM_S",
        help="speed of the fastest references: the 99th percentile of their |velocity|, "
        "µm/s (default: %(default_velocity)s on the reference twin's 70 µm stroke, a third above "
        "the paper's fastest test, 30 + 30 sin(50 t) µm, which peaks at 1500 µm/s, so the "
        "turnarounds of that sine lie inside the data; scaled by the stroke on other plants; "
        "these NURBS settings reach up to about 2850 µm/s at 250 x the speed in µm/s^2, and "
        "up to about 3270 µm/s at the reference twin's declared 1e6 µm/s^2)",
    )
    velocity.default_velocity = _DefaultVelocity()  # the %(default_velocity)s above
    parser.add_argument(
        "--bandwidth-hz",
        type=positive_float,
        default=None,
        metavar="F",
        help="specify the excitation by the bandwidth to track, Hz: half the references are "
        "band-limited random trajectories up to F (see --amplitude-um), half the NURBS of --velocity",
    )
    parser.add_argument(
        "--amplitude-um",
        type=_amplitude_range,
        default=None,
        metavar="A|LO:HI",
        help="with --bandwidth-hz: the amplitude (largest |x - centre|, µm) or range of amplitudes "
        "to track (default: 2:10)",
    )
    add_seed_option(
        parser,
        help="random seed (whole number >= 0) of the references and of the twin's "
        "sensor noise; the same seed gives the same file (default: 0)",
    )
    add_plant_option(parser)
    parser.add_argument(
        "--references-only",
        action="store_true",
        help="write the references only (time_s, reference_um, trajectory), e.g. to play "
        "them on a real rig, without running the twin",
    )
    parser.set_defaults(func=run)


def _amplitude_range(text: str) -> tuple[float, float]:
    """``A`` or ``LO:HI`` (µm) as (LO, HI)."""
    parts = text.split(":")
    try:
        values = [float(v) for v in parts]
    except ValueError:
        values = []
    if len(values) == 1:
        values = values * 2
    if len(values) != 2 or not all(np.isfinite(v) and v > 0 for v in values) or values[0] > values[1]:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not an amplitude: give A or LO:HI in µm, positive, LO <= HI (e.g. 5 or 2:10)"
        )
    return values[0], values[1]


#: Amplitude range of --bandwidth-hz when --amplitude-um is not given, um.
DEFAULT_AMPLITUDE_UM = (2.0, 10.0)


def _out_path(text: str, plant: str | None = None) -> Path:
    return check_output(text, "--out", suffixes=WRITE_SUFFIXES, inputs=[plant], sidecars=(SIDECAR,))


#: Estimated peak memory per sample of one trajectory, bytes: the reference,
#: the four recorded signals, the stacked table and its text when written.
BYTES_PER_SAMPLE = {"recorded": 200, "references": 64}


def estimate_bytes(count: int, duration_s: float, rate_hz: float, *, references_only: bool) -> float:
    """Rough peak memory of an excite request, bytes."""
    per = BYTES_PER_SAMPLE["references" if references_only else "recorded"]
    return float(count) * (duration_s * rate_hz + 1) * per


def _check_size(args: argparse.Namespace, rate_hz: float, substeps: int) -> None:
    from piezotrack.twin.plant import MAX_WORK_SUBSTEPS  # here: --help does not load numba

    if not args.references_only:
        work = args.count * (args.duration * rate_hz) * substeps
        if work > MAX_WORK_SUBSTEPS:
            fit = max(1, int(MAX_WORK_SUBSTEPS // (args.duration * rate_hz * substeps)))
            raise ConfigError(
                f"--count {args.count} x --duration {args.duration:g} s at {rate_hz:g} Hz with "
                f"{substeps} substeps is {work:.3g} integration steps, more than the "
                f"{MAX_WORK_SUBSTEPS:.3g} allowed (minutes of CPU); about --count {fit} would fit"
            )
    need = estimate_bytes(args.count, args.duration, rate_hz, references_only=args.references_only)
    per_traj = estimate_bytes(1, args.duration, rate_hz, references_only=args.references_only)
    limit = available_memory_bytes()
    fit_count = int(limit // per_traj)
    fit_duration = limit / (
        args.count * rate_hz * BYTES_PER_SAMPLE["references" if args.references_only else "recorded"]
    )
    advice = (
        f"at most --count {fit_count} of --duration {args.duration:g} s, or --duration "
        f"{fit_duration:.3g} s with --count {args.count}, would fit"
        if fit_count >= 1
        else f"--duration {fit_duration:.3g} s with --count {args.count} would fit"
    )
    check_memory(
        need,
        f"--count {args.count} x --duration {args.duration:g} s at {rate_hz:g} Hz "
        f"({args.count * args.duration * rate_hz:.3g} samples)",
        advice,
        limit_bytes=limit,
    )


#: The ending of the coverage JSON written beside OUT.
SIDECAR = ".coverage.json"


#: Fewest samples a reference may have: its speed and acceleration (the coverage) need three, a band-limited
#: one four.
MIN_SAMPLES = {"nurbs": 3, "bandlimited": 4}
#: Periods of --bandwidth-hz a band-limited reference lasts at least (its spectrum has bins 1/duration apart).
MIN_BANDWIDTH_PERIODS = 2


def _check_duration(duration_s: float, rate_hz: float, bandwidth_hz: float | None) -> None:
    """Refuse a --duration shorter than the excitation needs, naming the minimum."""
    samples = int(round(duration_s * rate_hz))
    need = MIN_SAMPLES["nurbs" if bandwidth_hz is None else "bandlimited"]
    if samples < need:
        raise ConfigError(
            f"--duration {duration_s:g} s is {samples} sample(s) at the plant's {rate_hz:g} Hz; each reference needs "
            f"at least {need} (its speed and acceleration are measured over them), so give --duration "
            f"{need / rate_hz:g} or more (a trajectory to train on lasts seconds)"
        )
    if bandwidth_hz is not None and duration_s < MIN_BANDWIDTH_PERIODS / bandwidth_hz:
        raise ConfigError(
            f"--duration {duration_s:g} s is shorter than the {MIN_BANDWIDTH_PERIODS / bandwidth_hz:g} s "
            f"({MIN_BANDWIDTH_PERIODS} periods of --bandwidth-hz {bandwidth_hz:g}) a band-limited reference needs "
            f"(its frequencies lie 1/duration apart); give --duration {MIN_BANDWIDTH_PERIODS / bandwidth_hz:g} "
            "or more"
        )


def sidecar_path(out: Path) -> Path:
    """Where the coverage JSON of ``out`` goes: ``OUT.coverage.json``."""
    return out.with_name(out.name + SIDECAR)


def _check_speeds(
    velocity_um_s: float, acceleration_um_s2: float, limits: PlantLimits, request: BandwidthRequest | None = None
) -> None:
    """Refuse references faster than the plant declares it accepts, or, given the bandwidth ``request``
    whose speeds these are, a bandwidth excitation that needs more than the plant declares."""
    for what, value, limit, key, unit in (
        ("|velocity|", velocity_um_s, limits.velocity_um_s, "limits.velocity_um_s", "µm/s"),
        ("|acceleration|", acceleration_um_s2, limits.acceleration_um_s2, "limits.acceleration_um_s2", "µm/s^2"),
    ):
        if not value > limit:  # a NaN speed is not refused here
            continue
        if request is None:
            raise ConfigError(
                f"the references reach a {what} of {value:.4g} {unit}, above the plant's "
                f"limit {limit:.4g} {unit} ({key}); lower --velocity or raise {key} in the "
                "--plant file"
            )
        raise ConfigError(
            f"tracking {request.amplitude_um[1]:g} µm at --bandwidth-hz {request.bandwidth_hz:g} needs a "
            f"{what} of {value:.4g} {unit}, above the plant's declared limit {limit:.4g} {unit} ({key}); "
            f"lower --bandwidth-hz or the largest --amplitude-um, or raise {key} in the --plant file "
            "where the plant's physics allow it"
        )


def _loop_magnitude(plant, seed: int):
    """|T(f)| of the plant's closed loop, measured (multisine, noise seeded), interpolated in log frequency."""
    from piezotrack.analysis.frequency_response import measure

    plant.reset(seed=seed)  # the same seed, the same measurement and so the same references
    response = measure(plant)
    f = np.asarray(response.frequency_hz, float)
    mag = 10 ** (np.asarray(response.magnitude_db, float) / 20)
    log.info("closed loop measured: -3 dB at %.1f Hz", response.bandwidth_hz)
    return lambda x: np.interp(np.log(np.maximum(x, 1e-9)), np.log(f), mag)


def _describe_request(request: BandwidthRequest) -> str:
    lo, hi = request.amplitude_um
    return (
        f"asked for: tracking up to {request.bandwidth_hz:g} Hz at amplitudes {lo:g} .. {hi:g} µm, "
        f"which needs |velocity| up to {request.velocity_um_s:.0f} µm/s and |acceleration| up to "
        f"{request.acceleration_um_s2:.3g} µm/s^2 (a {hi:g} µm sine at {request.bandwidth_hz:g} Hz)"
    )


def _describe(cov: Coverage) -> str:
    return "\n".join(
        [
            "coverage of the references (what a model trained on this data can be asked for):",
            f"  position        {cov.position_min_um:.2f} .. {cov.position_max_um:.2f} µm",
            f"  |velocity|      max {cov.velocity_max_um_s:.0f} µm/s, "
            f"99th percentile {cov.velocity_p99_um_s:.0f} µm/s (over all samples)",
            f"  |acceleration|  max {cov.acceleration_max_um_s2:.3g} µm/s^2",
        ]
    )


def _warn_voltage_limit(recordings: list[Trajectory], config: PlantConfig) -> None:
    """Warn when recordings' voltage sat at a limit: there the loop did not follow its reference."""
    low, high = config.voltage_range()
    shares = {r.name: share_at_limits(r["voltage"], low, high) for r in recordings if "voltage" in r}
    hit = {name: share for name, share in shares.items() if share >= AT_LIMIT_WARN_SHARE}
    if hit:
        worst = max(hit, key=hit.__getitem__)
        log.warning(
            "%d of %d recordings had the commanded voltage at the loop's limit (%g or %g V) for %.0f%% of "
            "their time or more (worst: %s, %.0f%%); there the loop did not follow its reference, and a "
            "model learns nothing true of those samples: lower --velocity, or narrow the plant's "
            "[limits] stroke_min_um..stroke_max_um",
            len(hit),
            len(shares),
            low,
            high,
            100 * AT_LIMIT_WARN_SHARE,
            worst,
            100 * hit[worst],
        )


def _references(args: argparse.Namespace, plant: Any, seed: np.random.SeedSequence) -> tuple[list, Any]:
    """The excitation references ``args`` asks for on ``plant``, and the bandwidth request (or None)."""
    from piezotrack.trajectories.excitation import (
        BandwidthRequest,
        bandwidth_references,
        excitation_references,
        limit_options,
        training_range,
    )

    rate_hz = 1.0 / plant.dt
    positions = training_range(plant.limits.stroke_um)
    log.info("generating %d references of %g s at %g Hz", args.count, args.duration, rate_hz)
    request = None
    if args.amplitude_um is not None and args.bandwidth_hz is None:
        raise ConfigError("--amplitude-um needs --bandwidth-hz (the bandwidth to track at those amplitudes)")
    try:
        if args.bandwidth_hz is None:
            references = excitation_references(
                args.count,
                args.duration,
                rate_hz,
                seed=seed,
                velocity_um_s=args.velocity,
                stroke_um=positions,
                **limit_options(plant.limits),
            )
            return references, None
        amplitude = args.amplitude_um or DEFAULT_AMPLITUDE_UM
        request = BandwidthRequest.of(args.bandwidth_hz, amplitude)
        _check_speeds(request.velocity_um_s, request.acceleration_um_s2, plant.limits, request)
        magnitude = None if args.references_only else _loop_magnitude(plant, args.seed)
        references = bandwidth_references(
            args.count,
            args.duration,
            rate_hz,
            bandwidth_hz=args.bandwidth_hz,
            amplitude_um=amplitude,
            stroke_um=positions,
            velocity_um_s=args.velocity,
            **limit_options(plant.limits),
            seed=seed,
            loop_magnitude=magnitude,
        )
        return references, request
    except ConfigError as exc:
        if request is not None:
            raise ConfigError(
                f"cannot make references for --bandwidth-hz {args.bandwidth_hz:g} --amplitude-um "
                f"{request.amplitude_um[0]:g}:{request.amplitude_um[1]:g}: {exc}"
            ) from None
        raise ConfigError(
            f"cannot make references reaching --velocity {args.velocity:g} µm/s: {exc}. "
            "From the command line: lower --velocity, or raise limits.velocity_um_s or limits.acceleration_um_s2 "
            "in the --plant file"
        ) from None


def _recordings(args: argparse.Namespace, plant: Any, config: PlantConfig, references: list, seed: int) -> list:
    """The references played on the twin (noise seeded with ``seed``), checked, with a progress bar."""
    from tqdm.auto import tqdm  # here, not at the top: --help does not load it

    from piezotrack.trajectories.excitation import record_batches

    names = [NAME.format(i) for i in range(args.count)]
    plant.reset(seed=seed)
    with tqdm(total=args.count, desc="recording", unit="traj", disable=None) as bar:
        trajectories = record_batches(plant, references, names=names, on_batch=bar.update)
    for tr in trajectories:  # a loop out of control records no training data
        check_true_position(tr, plant.limits, f"recording {tr.name!r}")
    _warn_voltage_limit(trajectories, config)
    return trajectories


def _report(args: argparse.Namespace, out: Path, rate_hz: float, request: Any, cov: Any) -> str:
    """Write the coverage side file next to ``out``; returns its path."""
    report = {
        "data": out.name,
        "signal": "reference_um",
        "trajectories": args.count,
        "duration_s": args.duration,
        "rate_hz": rate_hz,
        "seed": args.seed,
        "velocity_um_s": args.velocity,
        **(
            {}
            if request is None
            else {
                "bandwidth_hz": request.bandwidth_hz,
                "amplitude_um": list(request.amplitude_um),
                "needed_velocity_um_s": request.velocity_um_s,
                "needed_acceleration_um_s2": request.acceleration_um_s2,
            }
        ),
        **cov.as_dict(),
    }
    sidecar = sidecar_path(out)
    atomic_write_text(sidecar, json.dumps(report, indent=2) + "\n")
    return sidecar


def run(args: argparse.Namespace) -> int:
    from piezotrack.trajectories.coverage import coverage
    from piezotrack.trajectories.excitation import default_velocity
    from piezotrack.twin.plant import TwinPlant

    check_inputs({"--plant": args.plant})
    out = _out_path(args.out, args.plant)
    config = load_plant_config(args)
    plant = TwinPlant(config)
    if plant.feedback == "open":
        raise ConfigError(
            "excite records the closed loop, but the --plant file sets controller.kind = "
            "'open' (which ignores the reference); use 'pi' or 'pismc'"
        )
    rate_hz = 1.0 / plant.dt
    _check_duration(args.duration, rate_hz, args.bandwidth_hz)
    if args.velocity is None:
        args.velocity = default_velocity(plant.limits.stroke_um)
    _check_size(args, rate_hz, config.sampling.substeps)
    # Independent streams for the references and the sensor noise: the twin's
    # run j and random_nurbs' trajectory j would otherwise both draw from
    # SeedSequence(seed, spawn_key=(j,)).
    refs_seed, noise_seed = np.random.SeedSequence(args.seed).spawn(2)
    references, request = _references(args, plant, refs_seed)
    cov = coverage(references, plant.dt)
    _check_speeds(cov.velocity_max_um_s, cov.acceleration_max_um_s2, plant.limits)
    if args.references_only:
        names = [NAME.format(i) for i in range(args.count)]
        trajectories = [
            Trajectory(plant.dt, {"reference": ref}, name=name) for ref, name in zip(references, names, strict=True)
        ]
    else:
        trajectories = _recordings(args, plant, config, references, int(noise_seed.generate_state(1)[0]))
    write_trajectories(out, trajectories)
    sidecar = _report(args, out, rate_hz, request, cov)
    what = "references" if args.references_only else "recordings"
    print(
        f"wrote {args.count} {what} of {args.duration:g} s at {rate_hz:g} Hz to {out}\n"
        + ("" if request is None else _describe_request(request) + "\n")
        + f"{_describe(cov)}\n"
        f"coverage saved to {sidecar}"
    )
    return 0
