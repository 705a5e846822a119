"""A known sensor delay: the stage's true position on the ``paper`` preset, with and without it declared.

Usage: python benchmarks/sensor_delay.py [--seeds 0,1,2] [--quick] [--workdir DIR]

The ``paper`` preset's sensor reads the position 5 samples (0.5 ms) late. For each seed s,
the CLI default flow on it (``piezotrack excite --plant paper --seed s``, ``piezotrack train
--plant paper --seed s``), then the paper's sines 30 + 30 sin(w t) µm (three periods, the
first skipped, 50 ms past) compensated twice — as ``piezotrack compensate`` does, and as
``piezotrack compensate --sensor-delay-ms 0.5`` does — and played on the preset (noise
seed 0). Prints the true-position and the measured erms of both, per sine, as mean, min
and max over the seeds.

``--quick`` only checks that the script works (4 recordings, 1 epoch, one seed): its
figures mean nothing. The full run trains 3 models (minutes each): run it on an idle machine.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
from _records import recorded
from default_flow import excite_and_train

from piezotrack.analysis.metrics import tracking_errors
from piezotrack.experiments import stages
from piezotrack.experiments.paper import SINE_OMEGAS_RAD_S
from piezotrack.learn.closed_lstm import ClosedLSTM
from piezotrack.learn.model_file import load_model
from piezotrack.trajectories.delay import desired_for_delay
from piezotrack.twin import TwinPlant, presets

PRESET = "paper"
QUICK_EXCITE = ("--count", "4", "--duration", "1.0")
QUICK_TRAIN = ("--epochs", "1")


def scores(model_path: Path, delay_s: float) -> dict[float, tuple[float, float]]:
    """(true erms, measured erms), µm, per sine, of the model compensating for ``delay_s``."""
    config = presets.load(PRESET)
    plant = TwinPlant(config)
    estimator = ClosedLSTM.from_model(load_model(model_path))
    out = {}
    for w in SINE_OMEGAS_RAD_S:
        desired = stages.sine_desired(w, config.sampling.rate_hz, 3, config)
        reference = estimator.compensate(desired_for_delay(desired, delay_s), allow_extrapolation=True)["reference"]
        plant.reset(seed=0)
        run = plant.run(reference)
        end = desired.n - int(round(stages.TAIL_S / desired.dt))
        yd, skip = desired["desired"][:end], 2 * np.pi / w
        out[w] = tuple(
            tracking_errors(yd, run[s][:end], dt=desired.dt, skip_s=skip).erms_um for s in ("true", "actual")
        )
    return out


def spread(values: list[float]) -> str:
    return f"{np.mean(values):.4f} ({min(values):.4f}-{max(values):.4f})"


@recorded
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="0,1,2", help="comma-separated seeds (default 0,1,2)")
    parser.add_argument("--quick", action="store_true", help="a check that the script runs (figures mean nothing)")
    parser.add_argument("--workdir", type=Path, help="keep the recordings and models here (reused when present)")
    args = parser.parse_args()
    seeds = [0] if args.quick else [int(s) for s in args.seeds.split(",")]
    delay_s = TwinPlant(presets.load(PRESET)).sensor_delay_s
    with tempfile.TemporaryDirectory() as tmp:
        work = args.workdir or Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        results = {"undeclared": [], "declared": []}
        for seed in seeds:
            model, _ = excite_and_train(
                work,
                seed,
                excite=("--plant", PRESET, *(QUICK_EXCITE if args.quick else ())),
                train=("--plant", PRESET, *(QUICK_TRAIN if args.quick else ())),
                reuse=args.workdir is not None,
            )
            results["undeclared"].append(scores(model, 0.0))
            results["declared"].append(scores(model, delay_s))
    print(
        f"{PRESET} preset, sensor delay {delay_s * 1e3:g} ms; seeds {','.join(map(str, seeds))}; "
        "erms in µm, mean (min-max) over the seeds"
    )
    print()
    print("| sine | true, delay not declared | true, delay declared | measured, not declared | measured, declared |")
    print("|---|---|---|---|---|")
    for w in SINE_OMEGAS_RAD_S:
        cells = [spread([r[w][i] for r in results[k]]) for i in (0,) for k in ("undeclared", "declared")]
        cells += [spread([r[w][1] for r in results[k]]) for k in ("undeclared", "declared")]
        print(f"| {w:g} rad/s | " + " | ".join(cells) + " |")
    worst = max(r[w][0] for r in results["declared"] for w in SINE_OMEGAS_RAD_S)
    print()
    print(f"worst true erms with the delay declared: {worst:.4f} µm (issue 26's bound: 0.10 µm)")


if __name__ == "__main__":
    main()
