"""Can the stage reach the paper's sines at all? Iterative learning on the plant's own loop.

Usage: python benchmarks/stage_reach.py [PLANT ...] [--iterations N] [--lead-ms MS] [--corner-hz HZ]
                                        [--set SECTION.KEY=VALUE ...]

For each plant (preset names or plant TOMLs; default: every preset) and each of the
paper's sines (5, 15, 30, 50 rad/s, scaled to the plant's stroke, four periods, the first
not scored) it runs the library's standard ILC (:class:`piezotrack.baselines.ilc.ILC`) on
the plant's unchanged closed loop: 25 trials, gain 0.6, a 2 ms lead (``--lead-ms``) and a
zero-phase 200 Hz Q filter (``--corner-hz``); the reference stays inside the plant's
stroke and speed. Each trial replays the same sine from rest, so the loop learns the whole
trajectory, creep and hysteresis included, with no model. It prints the measured erms of
the learned reference's replay, the voltage range the loop used and the share of the
scored time at which the voltage sat at a limit.

This bounds what any reference-shaping method (Closed-LSTM included) can do on that
stage: where the ILC itself sits at -30 V short of the sine's bottom, the error is the
stage's reach, not a method's. The ``paper`` preset's creep was chosen with it.
"""

from __future__ import annotations

import argparse
import logging

import numpy as np
from _records import recorded

from piezotrack.analysis.metrics import share_at_limits, tracking_errors
from piezotrack.baselines.ilc import ILC
from piezotrack.cli.checks import positive_float, positive_int
from piezotrack.cli.options import add_plant_settings_option, apply_plant_settings
from piezotrack.experiments.paper import SINE_OMEGAS_RAD_S
from piezotrack.experiments.stages import TAIL_S
from piezotrack.methods import Trials
from piezotrack.twin import PlantConfig, TwinPlant, presets

PERIODS = 4
LEAD_S = 2e-3
CORNER_HZ = 200.0
GAIN = 0.6


def reach(
    config: PlantConfig,
    omega: float,
    *,
    iterations: int = 25,
    lead_s: float = LEAD_S,
    corner_hz: float = CORNER_HZ,
    seed: int = 0,
) -> dict[str, float]:
    """ILC on ``config``'s loop along the scaled sine at ``omega``; the learned reference's replay."""
    rate = config.sampling.rate_hz
    desired = presets.scaled_sine(config, omega, periods=PERIODS, tail_s=TAIL_S)
    skip_s = 2 * np.pi / omega
    k, end = int(round(skip_s * rate)), desired.n - int(round(TAIL_S * rate))
    plant = TwinPlant(config)
    plant.reset(seed=seed)
    ilc = ILC(trials=iterations, gain=GAIN, lead_samples=max(1, int(round(lead_s * rate))), q_cutoff_hz=corner_hz)
    run = ilc.fit(Trials(plant, desired)).track(plant, desired)  # the replay sees fresh sensor noise
    v = run["voltage"][k:end]
    errors = tracking_errors(desired["desired"][:end], run["actual"][:end], dt=desired.dt, skip_s=skip_s)
    return {
        "erms_um": errors.erms_um,
        "v_min": float(v.min()),
        "v_max": float(v.max()),
        "at_limit": share_at_limits(v, *config.voltage_range()),
    }


@recorded
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("plants", nargs="*", help="preset names or plant TOMLs (default: every preset)")
    parser.add_argument("--iterations", type=positive_int, default=25, help="ILC trials per sine (default 25)")
    parser.add_argument("--lead-ms", type=positive_float, default=LEAD_S * 1e3, help="the error's lead, ms (default 2)")
    parser.add_argument(
        "--corner-hz", type=positive_float, default=CORNER_HZ, help="the lowpass corner, Hz (default 200)"
    )
    add_plant_settings_option(parser)  # --set SECTION.KEY=VALUE, as the CLI's, e.g. --set creep.a1=0.13
    args = parser.parse_args()
    logging.basicConfig(level=logging.ERROR)
    print("| plant | w rad/s | ILC erms (µm) | erms / noise rms | voltage used (V) | at a limit |")
    print("|---|---|---|---|---|---|")
    for name in args.plants or presets.names():
        config = apply_plant_settings(presets.load(name), args.plant_settings)
        for w in SINE_OMEGAS_RAD_S:
            r = reach(config, w, iterations=args.iterations, lead_s=args.lead_ms * 1e-3, corner_hz=args.corner_hz)
            print(
                f"| {name} | {w:g} | {r['erms_um']:.4f} | {r['erms_um'] / config.sensor.noise_rms_um:.2f} | "
                f"{r['v_min']:.1f} to {r['v_max']:.1f} | {r['at_limit']:.1%} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
