"""Calibrate the ``paper`` preset: fit a few twin parameters to the paper's PID and PI-PISMC rows.

Usage: python benchmarks/paper_calibrate.py [--evals N] [--delay SAMPLES] [--quick]
       python benchmarks/paper_calibrate.py --tuned [--evals N] [--delay SAMPLES] [--inner-evals N]
                                            [--ti-evals N] [--quick]

Minimises, with Nelder-Mead (scipy), the squared log-ratios of the twin's
PID and PI-PISMC erms (measured output) to the paper's Table 3 rows at the
four sine frequencies (PID's weighted by ``--pid-weight``).

Without ``--tuned`` (the first calibration): over the rate-dependent
hysteresis gain, a fast creep branch (fraction, time constant) and the PI
gains, starting from the reference twin, with PI-PISMC at its default gains.

With ``--tuned`` (a second calibration, whose result the ``paper`` preset
does not hold; see the README): starting from the first calibration's result
(:data:`FIRST`) with ``sensor.delay_samples`` set to ``--delay``, over the
fast creep branch (a1, tau1_s) and the amplifier's corner
(amplifier.bandwidth_hz), with PI-PISMC's gains *tuned* at every step (best
of two starts of :func:`piezotrack.baselines.pismc_tuning.tune_pismc_gains` on
excite-style references, ``--inner-evals`` each), so the physics must hold a tuned
PI-PISMC, not a default one, to the row. Then the PI integral time alone is
refitted (Kp kept, ``--ti-evals`` evaluations) so that the PID row's worst ratio is smallest.

Prints the best parameters as TOML for a preset file. The PI-PISMC gains
are then tuned in full, on trajectories that are not test sines
(benchmarks/paper_preset.py --tune).

``--quick``: two sine periods and one 1 s tuning reference, a check that the script
runs (give small ``--evals``, ``--inner-evals`` and ``--ti-evals`` too; its numbers mean nothing).
"""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np
from _records import recorded, table
from scipy.optimize import minimize

from piezotrack.baselines.pismc import PIPISMC
from piezotrack.baselines.pismc_tuning import best_tuning, tune_pismc_gains_from, tuning_references
from piezotrack.experiments import paper
from piezotrack.experiments.stages import sine_tests
from piezotrack.twin import PlantConfig, TwinPlant

#: Periods of each test sine (the first skipped); 2 with ``--quick``.
PERIODS = {False: 4, True: 2}

#: The two starting gains (lambda 1/s, K V, phi um) of ``--tuned``'s inner tuning.
INNER_STARTS = ((1000.0, 15.0, 6.0), (300.0, 20.0, 5.0))


def config_of(theta: np.ndarray, delay: int) -> PlantConfig:
    alpha_rate, a1, tau1, kp, ti = (math.exp(v) for v in theta)
    return PlantConfig().replace(
        hysteresis={"alpha_rate_s_per_V": alpha_rate},
        creep={"a1": min(a1, 0.45), "tau1_s": tau1},
        controller={"kp_V_per_um": kp, "ti_s": ti},
        sensor={"delay_samples": delay},
    )


def rows(config: PlantConfig, gains: dict[str, float], quick: bool = False) -> dict[float, tuple[float, float]]:
    """{w: (PID erms, PI-PISMC erms)} at the paper's sines, µm (measured output, the first period skipped)."""
    plant = TwinPlant(config)
    plant.reset(seed=0)
    method = PIPISMC(seed=0, **gains).fit(TwinPlant(config))
    tests = sine_tests(plant, {"PI-PISMC": method}, periods=PERIODS[quick])
    return {w: (t.errors["PID"].erms_um, t.errors["PI-PISMC"].erms_um) for w, t in tests.items()}


def loss(
    theta: np.ndarray, delay: int, pid_weight: float = 4.0, gains: dict | None = None, quick: bool = False
) -> float:
    try:
        table = rows(config_of(theta, delay), gains or {}, quick)
    except ValueError:  # unstable or diverged: ConfigError / DataError
        return 1e3
    return row_loss(table, pid_weight)


#: The first calibration's result (without ``--tuned``, delay 5): where ``--tuned`` starts.
FIRST = {
    "hysteresis": {"alpha_rate_s_per_V": 7.062e-5},
    "creep": {"a1": 0.1785, "tau1_s": 1.481},
    "controller": {"kp_V_per_um": 0.1669, "ti_s": 1.954e-4},
    "sensor": {"delay_samples": 5},
}


def tuned_config(theta: np.ndarray, delay: int, ti_s: float | None = None) -> PlantConfig:
    """The first calibration with creep (a1, tau1_s), amplifier corner and delay replaced (and Ti, if given)."""
    a1, tau1, bandwidth = (math.exp(v) for v in theta)
    controller = dict(FIRST["controller"], **({"ti_s": ti_s} if ti_s else {}))
    return PlantConfig().replace(
        **dict(
            FIRST,
            creep={"a1": min(a1, 0.45), "tau1_s": tau1},
            amplifier={"bandwidth_hz": bandwidth},
            sensor={"delay_samples": delay},
            controller=controller,
        )
    )


def tuned_rows(
    config: PlantConfig, inner_evals: int, quick: bool = False
) -> tuple[dict[float, tuple[float, float]], dict]:
    """:func:`rows` with PI-PISMC's gains tuned first (best of :data:`INNER_STARTS`, on excite-style references)."""
    plant = TwinPlant(config)
    references = tuning_references(plant, count=1, duration_s=1.0) if quick else tuning_references(plant)
    gains = best_tuning(tune_pismc_gains_from(plant, references, INNER_STARTS, evals=inner_evals)).gains
    return rows(config, gains, quick), gains


def row_loss(table: dict[float, tuple[float, float]], pid_weight: float) -> float:
    total = 0.0
    for w, (pid, pis) in table.items():
        total += pid_weight * math.log(pid / paper.TABLE3[w]["PID"][1]) ** 2
        total += math.log(pis / paper.TABLE3[w]["PI-PISMC"][1]) ** 2
    return total


def ratios(table: dict[float, tuple[float, float]], column: int, method: str) -> str:
    return " / ".join(f"{r[column] / paper.TABLE3[w][method][1]:.3f}" for w, r in table.items())


def fit_ti(theta: np.ndarray, delay: int, evals: int = 40, quick: bool = False) -> float:
    """The PI integral time (Kp kept) that makes the PID row's worst |log ratio| smallest."""

    def worst(log_ti: np.ndarray) -> float:
        try:
            table = rows(tuned_config(theta, delay, math.exp(log_ti[0])), {}, quick)
        except ValueError:
            return 1e3
        return max(abs(math.log(pid / paper.TABLE3[w]["PID"][1])) for w, (pid, _) in table.items())

    x0 = np.log([FIRST["controller"]["ti_s"]])
    result = minimize(worst, x0, method="Nelder-Mead", options={"maxfev": evals, "xatol": 1e-4, "fatol": 1e-5})
    return float(math.exp(result.x[0]))


def main_tuned(args: argparse.Namespace) -> None:
    x0 = np.log(args.tuned_start)
    best = [math.inf, x0]

    def f(theta):
        try:
            table, gains = tuned_rows(tuned_config(theta, args.delay), args.inner_evals, args.quick)
        except ValueError:  # unstable or diverged: ConfigError / DataError
            return 1e3
        value = row_loss(table, args.pid_weight)
        if value < best[0]:
            best[0], best[1] = value, theta.copy()
        print(
            f"{'*' if best[0] == value else ' '} loss {value:.4f} at a1, tau1_s, bandwidth_hz = "
            f"{np.round(np.exp(theta), 4).tolist()}: PID {ratios(table, 0, 'PID')}, PI-PISMC "
            f"{ratios(table, 1, 'PI-PISMC')} of the paper (gains {[round(v, 3) for v in gains.values()]})",
            flush=True,
        )
        return value

    minimize(f, x0, method="Nelder-Mead", options={"maxfev": args.evals, "xatol": 1e-2, "fatol": 1e-3})
    ti = fit_ti(best[1], args.delay, args.ti_evals, args.quick)
    config = tuned_config(best[1], args.delay, ti)
    refitted = rows(config, {}, args.quick)
    print(f"PID with Ti refitted: {ratios(refitted, 0, 'PID')} of the paper")
    table(
        "second calibration, Ti refitted: PID erms (µm) beside the paper's",
        ["w rad/s", "PID", "paper PID", "ratio"],
        [[w, pid, paper.TABLE3[w]["PID"][1], pid / paper.TABLE3[w]["PID"][1]] for w, (pid, _) in refitted.items()],
    )
    c, a = config.creep, config.amplifier
    print(
        f"[creep]\na1 = {c.a1:.4g}\ntau1_s = {c.tau1_s:.4g}\n[amplifier]\nbandwidth_hz = {a.bandwidth_hz:.4g}\n"
        f"[sensor]\ndelay_samples = {args.delay}\n[controller]\nti_s = {ti:.4g}"
    )


@recorded
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--evals", type=int, default=120)
    parser.add_argument("--delay", type=int, default=0, help="sensor.delay_samples (fixed)")
    parser.add_argument(
        "--pid-weight",
        type=float,
        default=20.0,
        help="weight of the PID row's squared log-ratios against PI-PISMC's (default 20)",
    )
    parser.add_argument(
        "--start",
        type=float,
        nargs=5,
        default=[7.4e-5, 0.187, 0.29, 0.184, 0.217e-3],
        metavar=("ALPHA_RATE", "A1", "TAU1", "KP", "TI"),
    )
    parser.add_argument(
        "--gains",
        type=float,
        nargs=3,
        default=None,
        metavar=("LAMBDA", "K", "PHI"),
        help="PI-PISMC's smc_lambda_per_s, smc_gain_V, smc_boundary_um (default: its own)",
    )
    parser.add_argument(
        "--tuned", action="store_true", help="the second calibration: PI-PISMC tuned at every step (see above)"
    )
    parser.add_argument(
        "--tuned-start",
        type=float,
        nargs=3,
        default=[FIRST["creep"]["a1"], FIRST["creep"]["tau1_s"], 120.0],
        metavar=("A1", "TAU1", "BANDWIDTH_HZ"),
        help="--tuned's starting point",
    )
    parser.add_argument(
        "--inner-evals",
        type=int,
        default=80,
        help="--tuned: most evaluations of each inner PI-PISMC tuning (default 80)",
    )
    parser.add_argument(
        "--ti-evals", type=int, default=40, help="--tuned: most evaluations of the integral time's refit (default 40)"
    )
    parser.add_argument("--quick", action="store_true", help="two sine periods: checks that the script runs")
    args = parser.parse_args()
    if args.tuned:
        main_tuned(args)
        return
    gains = (
        None
        if args.gains is None
        else dict(zip(("smc_lambda_per_s", "smc_gain_V", "smc_boundary_um"), args.gains, strict=True))
    )
    x0 = np.log(args.start)
    best = [math.inf, x0]

    def f(theta):
        value = loss(theta, args.delay, args.pid_weight, gains, args.quick)
        if value < best[0]:
            best[0], best[1] = value, theta.copy()
            print(f"loss {value:.4f} at {np.round(np.exp(theta), 6).tolist()}", flush=True)
        return value

    minimize(
        f,
        x0,
        method="Nelder-Mead",
        options={"maxfev": args.evals, "xatol": 1e-3, "fatol": 1e-4, "initial_simplex": None},
    )
    config = config_of(best[1], args.delay)
    figures = []
    for w, (pid, pis) in rows(config, gains or {}, args.quick).items():
        t = paper.TABLE3[w]
        print(f"w={w:g}: PID {pid:.4f} (paper {t['PID'][1]:.4f}) PI-PISMC {pis:.4f} (paper {t['PI-PISMC'][1]:.4f})")
        figures.append([w, pid, t["PID"][1], pis, t["PI-PISMC"][1]])
    table(
        "calibrated twin: erms (µm) beside the paper's",
        ["w rad/s", "PID", "paper PID", "PI-PISMC", "paper PI-PISMC"],
        figures,
    )
    h, c, k = config.hysteresis, config.creep, config.controller
    print(
        f"[hysteresis]\nalpha_rate_s_per_V = {h.alpha_rate_s_per_V:.4g}\n[creep]\na1 = {c.a1:.4g}\n"
        f"tau1_s = {c.tau1_s:.4g}\n[controller]\nkp_V_per_um = {k.kp_V_per_um:.4g}\nti_s = {k.ti_s:.4g}\n"
        f"[sensor]\ndelay_samples = {args.delay}"
    )
    sys.stdout.flush()


if __name__ == "__main__":
    main()
