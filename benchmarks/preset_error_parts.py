"""Where a model's error on a preset's scaled paper sines comes from: drift, fundamental, harmonics, rest.

Usage: python benchmarks/preset_error_parts.py MODEL [MODEL ...] PLANT [--seed N] [--periods N] [--true]

MODEL is a model file (``piezotrack train``; several: one block of rows each, e.g. the models
of several training seeds), PLANT a preset name or plant TOML. For each of
the paper's sines (5, 15, 30, 50 rad/s, scaled to the plant's stroke, four periods, the first
not scored; ``--periods N``: N periods, only the last three scored, a longer lead-in) it
tracks the sine with the model and fits the measured error with a constant and a drift, the
sine's fundamental, and its harmonics 2-5 (least squares); it prints the erms (and the
true-position erms) and the rms of each part, and of what is left (mostly the sensor noise,
whose rms the last column gives). A learned model at the noise floor leaves only "rest".
``--true``: the same parts of the true-position error instead (the twin's noise-free
position): "rest" is then the motion the fed-back sensor noise drives, the floor no
compensator of the reference removes.
Last, the share of the scored samples at which the commanded voltage sat at the
controller's or amplifier's limit: there the error is the stage's reach, not the model's.
"""

from __future__ import annotations

import argparse
import logging

import numpy as np
from _records import recorded, table

from piezotrack.analysis.metrics import share_at_limits
from piezotrack.experiments.paper import SINE_OMEGAS_RAD_S
from piezotrack.experiments.stages import TAIL_S, score
from piezotrack.learn.closed_lstm import ClosedLSTM
from piezotrack.learn.model_file import load_model
from piezotrack.twin import TwinPlant, presets

HARMONICS = 5


def parts(error: np.ndarray, omega: float, rate_hz: float) -> dict[str, float]:
    """Rms (µm) of the least-squares parts of ``error``: drift, fundamental, harmonics 2..5, rest."""
    t = np.arange(error.size) / rate_hz
    cols = [np.ones_like(t), t]
    for h in range(1, HARMONICS + 1):
        cols += [np.sin(h * omega * t), np.cos(h * omega * t)]
    x = np.column_stack(cols)
    c, *_ = np.linalg.lstsq(x, error, rcond=None)

    def rms(v: np.ndarray) -> float:
        return float(np.sqrt(np.mean(v**2)))

    return {
        "drift": rms(x[:, :2] @ c[:2]),
        "fundamental": rms(x[:, 2:4] @ c[2:4]),
        "harmonics 2-5": rms(x[:, 4:] @ c[4:]),
        "rest": rms(error - x @ c),
    }


@recorded
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("models", nargs="+", metavar="MODEL", help="model file(s)")
    parser.add_argument("plant", help="preset name or plant TOML")
    parser.add_argument("--seed", type=int, default=1, help="twin noise seed (default 1)")
    parser.add_argument(
        "--periods",
        type=int,
        default=4,
        help="periods of each sine; all but the last three are lead-in, not scored (default 4)",
    )
    parser.add_argument("--true", action="store_true", help="the parts of the true-position error")
    args = parser.parse_args()
    if args.periods < 4:
        raise SystemExit(f"--periods {args.periods}: give 4 or more (the last three are scored)")
    logging.basicConfig(level=logging.ERROR)
    config = presets.load(args.plant)
    rate = config.sampling.rate_hz
    signal = "true" if args.true else "actual"
    for path in args.models:
        model = ClosedLSTM.from_model(load_model(path))
        print(
            f"{path} on {args.plant}: erms (true) and the rms of the parts of the {signal} position's error, µm; "
            f"sensor noise {config.sensor.noise_rms_um:g} µm rms"
        )
        figures = []
        for w in SINE_OMEGAS_RAD_S:
            desired = presets.scaled_sine(config, w, periods=args.periods, tail_s=TAIL_S)
            plant = TwinPlant(config)
            plant.reset(seed=args.seed)
            lead_s = (args.periods - 3) * 2 * np.pi / w
            s = score(model, plant, desired, skip_s=lead_s, allow_extrapolation=True)
            k = int(round(lead_s * rate))
            error = s.run[signal][k : s.end] - desired["desired"][k : s.end]
            found = parts(error, w, rate)
            at_limit = share_at_limits(s.run["voltage"][k : s.end], *config.voltage_range())
            print(
                f"w = {w:4.0f} rad/s: erms {s.errors.erms_um:.4f} (true {s.true_errors.erms_um:.4f}); "
                + ", ".join(f"{name} {v:.4f}" for name, v in found.items())
                + f"; voltage at a limit {at_limit:.1%} of the time"
            )
            figures.append([w, s.errors.erms_um, s.true_errors.erms_um, *found.values(), at_limit])
        table(
            f"{path} on {args.plant}: erms and the rms of the parts of the {signal} position's error (µm)",
            ["w rad/s", "erms", "erms true", *found, "voltage at a limit (share)"],
            figures,
        )


if __name__ == "__main__":
    main()
