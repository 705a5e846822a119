"""Calibrate the ``paper`` preset: fit a few twin parameters to the paper's PID and PI-PISMC rows.

Usage: python benchmarks/paper_calibrate.py [--evals N] [--delay SAMPLES]

Minimises, with Nelder-Mead (scipy), the squared log-ratios of the twin's
PID and PI-PISMC erms (measured output) to the paper's Table 3 rows at the
four sine frequencies, over the rate-dependent hysteresis gain, a fast
creep branch (fraction, time constant) and the PI gains, with PI-PISMC at
its default gains. Prints the best parameters as TOML for the preset file.
The PI-PISMC gains are then tuned separately, on a trajectory that is not
a test sine (benchmarks/paper_preset.py --tune).
"""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np
from scipy.optimize import minimize

from piezotrack import paper
from piezotrack.baselines.pismc import PIPISMC
from piezotrack.experiments.stages import TAIL_S, sine_desired
from piezotrack.metrics import tracking_errors
from piezotrack.twin import PlantConfig, TwinPlant

PERIODS = 4


def table_rows(config: PlantConfig, gains: dict | None = None, *, seed: int = 0) -> dict[float, tuple[float, float]]:
    """PID and PI-PISMC erms (measured output, µm) at each of the paper's sines: {w: (pid, pismc)}."""
    plant = TwinPlant(config)
    plant.reset(seed=seed)
    method = PIPISMC(seed=seed, **(gains or {})).fit(TwinPlant(config))
    out = {}
    for w in paper.SINE_OMEGAS_RAD_S:
        desired = sine_desired(w, config.sampling.rate_hz, PERIODS)
        end = desired.n - int(round(TAIL_S * config.sampling.rate_hz))
        yd = desired["desired"]
        pid = plant.run(yd)
        pis = method.track(TwinPlant(config), desired)
        skip = 2 * np.pi / w
        out[w] = tuple(tracking_errors(yd[:end], r["actual"][:end], dt=desired.dt, skip_s=skip).erms_um
                       for r in (pid, pis))
    return out


def config_of(theta: np.ndarray, delay: int) -> PlantConfig:
    alpha_rate, a1, tau1, kp, ti = (math.exp(v) for v in theta)
    return PlantConfig().replace(
        hysteresis={"alpha_rate_s_per_V": alpha_rate},
        creep={"a1": min(a1, 0.45), "tau1_s": tau1},
        controller={"kp_V_per_um": kp, "ti_s": ti},
        sensor={"delay_samples": delay},
    )


def loss(theta: np.ndarray, delay: int, pid_weight: float = 4.0, gains: dict | None = None) -> float:
    try:
        rows = table_rows(config_of(theta, delay), gains)
    except ValueError:  # unstable or diverged: ConfigError / DataError
        return 1e3
    total = 0.0
    for w, (pid, pis) in rows.items():
        total += pid_weight * math.log(pid / paper.TABLE3[w]["PID"][1]) ** 2
        total += math.log(pis / paper.TABLE3[w]["PI-PISMC"][1]) ** 2
    return total


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--evals", type=int, default=120)
    parser.add_argument("--delay", type=int, default=0, help="sensor.delay_samples (fixed)")
    parser.add_argument("--pid-weight", type=float, default=20.0,
                        help="weight of the PID row's squared log-ratios against PI-PISMC's (default 20)")
    parser.add_argument("--start", type=float, nargs=5, default=[7.4e-5, 0.187, 0.29, 0.184, 0.217e-3],
                        metavar=("ALPHA_RATE", "A1", "TAU1", "KP", "TI"))
    parser.add_argument("--gains", type=float, nargs=3, default=None, metavar=("LAMBDA", "K", "PHI"),
                        help="PI-PISMC's smc_lambda_per_s, smc_gain_V, smc_boundary_um (default: its own)")
    args = parser.parse_args()
    gains = None if args.gains is None else dict(zip(("smc_lambda_per_s", "smc_gain_V", "smc_boundary_um"),
                                                      args.gains, strict=True))
    x0 = np.log(args.start)
    best = [math.inf, x0]

    def f(theta):
        value = loss(theta, args.delay, args.pid_weight, gains)
        if value < best[0]:
            best[0], best[1] = value, theta.copy()
            print(f"loss {value:.4f} at {np.round(np.exp(theta), 6).tolist()}", flush=True)
        return value

    minimize(f, x0, method="Nelder-Mead", options={"maxfev": args.evals, "xatol": 1e-3, "fatol": 1e-4,
                                                    "initial_simplex": None})
    config = config_of(best[1], args.delay)
    for w, (pid, pis) in table_rows(config, gains).items():
        t = paper.TABLE3[w]
        print(f"w={w:g}: PID {pid:.4f} (paper {t['PID'][1]:.4f}) PI-PISMC {pis:.4f} (paper {t['PI-PISMC'][1]:.4f})")
    h, c, k = config.hysteresis, config.creep, config.controller
    print(f"[hysteresis]\nalpha_rate_s_per_V = {h.alpha_rate_s_per_V:.4g}\n[creep]\na1 = {c.a1:.4g}\n"
          f"tau1_s = {c.tau1_s:.4g}\n[controller]\nkp_V_per_um = {k.kp_V_per_um:.4g}\nti_s = {k.ti_s:.4g}\n"
          f"[sensor]\ndelay_samples = {args.delay}")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
