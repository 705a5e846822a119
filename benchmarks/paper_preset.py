"""The ``paper`` preset beside the paper: PID and PI-PISMC rows of Table 3, and PI-PISMC's tuned gains.

Usage: python benchmarks/paper_preset.py [--tune] [--evals N] [--starts] [--tuning multisine|excitation]
                                         [--feedback-only] [--plant NAME|FILE] [--set SECTION.KEY=VALUE ...]
                                         [--quick]

Prints, at each of the paper's sines (30 + 30 sin(w t) µm, four periods,
the first skipped), the erms of the measured output of plain PI (the
paper's PID row) and of PI-PISMC, beside the paper's Table 3 and their
ratio. PI-PISMC runs with the sliding-mode gains stored in the preset's
``[controller]`` table (smc_lambda_per_s, smc_gain_V, smc_boundary_um).

``--tune`` first tunes those three gains with Nelder-Mead from each of four
starting gains (:data:`piezotrack.baselines.pismc_tuning.STARTS`), keeps the
lowest tuning erms, and prints them as TOML for the preset file; then the rows.
It tunes (:func:`piezotrack.baselines.pismc_tuning.tune_pismc_gains`) on
trajectories that are NOT test sines: by default (``--tuning excitation``) six
3 s references of ``piezotrack excite``'s kind (seed 11), which reach the test
sines' speeds; ``--tuning multisine`` a 0.5-10 Hz multisine on 5-55 µm (3 s, seed 11).

``--starts`` instead prints the rows of each start's optimum: the tuning erms
can be flat along a ridge of gains whose rows differ. ``--feedback-only`` adds
the row of PI-PISMC's feedback alone at the same gains (its feed-forward set to
zero): how much of PI-PISMC's lead over PID its inverse model makes. ``--set`` overrides plant
parameters (e.g. ``--set sensor.filter_corner_hz=400``, the CLI's option) to try a calibration.
``--quick``: two sine periods and one 1 s tuning reference, a check that the script runs
(its numbers mean nothing).
"""

from __future__ import annotations

import argparse

import numpy as np
from _records import recorded

from piezotrack.baselines.pismc import PIPISMC
from piezotrack.baselines.pismc_tuning import (
    GAINS,
    STARTS,
    best_tuning,
    tune_pismc_gains_from,
    tuning_multisine,
    tuning_references,
)
from piezotrack.cli.options import add_plant_settings_option, load_plant_config, plant_argument
from piezotrack.experiments import paper
from piezotrack.experiments.stages import sine_tests
from piezotrack.twin import PlantConfig, TwinPlant

PERIODS = 4


class FeedbackOnly(PIPISMC):
    """PI-PISMC with its feed-forward set to zero: the PI sliding-mode feedback alone (``--feedback-only``)."""

    def feedforward(self, desired_um: np.ndarray) -> np.ndarray:
        return np.zeros_like(np.asarray(desired_um, dtype=float))


def rows(
    config: PlantConfig,
    gains: dict[str, float],
    *,
    periods: int = PERIODS,
    seed: int = 0,
    method_class: type[PIPISMC] = PIPISMC,
) -> dict[float, tuple[float, float]]:
    """{w: (PID erms, PI-PISMC erms)} at the paper's sines, µm (measured output, the first period skipped)."""
    plant = TwinPlant(config)
    plant.reset(seed=seed)
    method = method_class(seed=seed, **gains).fit(TwinPlant(config))
    tests = sine_tests(plant, {"PI-PISMC": method}, periods=periods)
    return {w: (t.errors["PID"].erms_um, t.errors["PI-PISMC"].erms_um) for w, t in tests.items()}


def tuning_trajectories(plant: TwinPlant, on: str, quick: bool) -> list:
    """``--tuning``'s trajectories (one of 1 s with ``--quick``)."""
    duration = 1.0 if quick else 3.0
    if on == "multisine":
        return [tuning_multisine(plant, duration_s=duration)]
    return tuning_references(plant, count=1 if quick else 6, duration_s=duration)


def print_starts(config: PlantConfig, tunings: list, periods: int) -> None:
    """Each start's optimum: its tuning erms and PI-PISMC's ratios to the paper."""
    print(
        "| start (lambda, K, phi) | tuned (lambda, K, phi) | tuning erms | "
        + " | ".join(f"{w:g} rad/s" for w in paper.SINE_OMEGAS_RAD_S)
        + " |"
    )
    print("|---|---|---|" + "---|" * len(paper.SINE_OMEGAS_RAD_S))
    for t in tunings:
        table = rows(config, t.gains, periods=periods)
        cells = " | ".join(f"{pis:.4f} ({pis / paper.TABLE3[w]['PI-PISMC'][1]:.2f}x)" for w, (_, pis) in table.items())
        tuned = ", ".join(f"{v:.4g}" for v in t.gains.values())
        start = ", ".join(f"{v:g}" for v in t.start.values())
        print(f"| {start} | {tuned} | {t.erms_um:.4f} | {cells} |", flush=True)


def print_rows(config: PlantConfig, gains: dict[str, float], periods: int, feedback_only: bool) -> None:
    """The rows at ``gains`` and at PIPISMC's defaults beside the paper's, and the growth with frequency."""
    defaults = {g: getattr(PIPISMC(), g) for g in GAINS}
    print("(PI-PISMC untuned: PIPISMC's defaults " + ", ".join(f"{k} = {v:g}" for k, v in defaults.items()) + ")")
    print(
        "\n| w rad/s | PID | paper PID | ratio | PI-PISMC tuned | PI-PISMC untuned | paper PI-PISMC "
        "| ratio tuned | ratio untuned |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    worst = [0.0, 0.0, 0.0]
    table = rows(config, gains, periods=periods)
    untuned = rows(config, defaults, periods=periods)
    for w, (pid, pis) in table.items():
        raw = untuned[w][1]
        p_pid, p_pis = paper.TABLE3[w]["PID"][1], paper.TABLE3[w]["PI-PISMC"][1]
        worst = [
            max(worst[0], abs(pid / p_pid - 1)),
            max(worst[1], abs(pis / p_pis - 1)),
            max(worst[2], abs(raw / p_pis - 1)),
        ]
        print(
            f"| {w:g} | {pid:.4f} | {p_pid:.4f} | {pid / p_pid:.3f} | {pis:.4f} | {raw:.4f} | {p_pis:.4f} "
            f"| {pis / p_pis:.3f} | {raw / p_pis:.3f} |"
        )
    print(
        f"\nworst deviation: PID {worst[0]:.1%} (target 5 %), PI-PISMC tuned {worst[1]:.1%}, untuned "
        f"{worst[2]:.1%} (target 25 %)"
    )
    if feedback_only:
        alone = rows(config, gains, periods=periods, method_class=FeedbackOnly)
        print(
            "\nPI-PISMC's feedback alone (feed-forward zero), same gains; each beside PID and the paper's "
            "PI-PISMC / PID:"
        )
        for w, (pid, pis) in alone.items():
            p = paper.TABLE3[w]
            print(
                f"w = {w:g} rad/s: {pis:.4f} µm ({pis / pid:.2f}x PID); with its feed-forward "
                f"{table[w][1] / pid:.3f}x PID; the paper's PI-PISMC {p['PI-PISMC'][1] / p['PID'][1]:.3f}x its PID"
            )
    lo, hi = min(table), max(table)
    paper_growth = paper.TABLE3[hi]["PI-PISMC"][1] / paper.TABLE3[lo]["PI-PISMC"][1]
    print(
        f"PI-PISMC growth from {lo:g} to {hi:g} rad/s: {table[hi][1] / table[lo][1]:.1f}x (paper {paper_growth:.1f}x)"
    )


@recorded
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument(
        "--plant", default="paper", type=plant_argument, help="preset name or TOML file (default: paper)"
    )
    add_plant_settings_option(parser)
    parser.add_argument("--tune", action="store_true", help="tune the PI-PISMC gains first")
    parser.add_argument(
        "--evals",
        type=int,
        default=300,
        help="most tuning evaluations (default 300; Nelder-Mead stops sooner once converged)",
    )
    parser.add_argument(
        "--starts", action="store_true", help="tune from each of several starting gains and print each optimum's rows"
    )
    parser.add_argument(
        "--tuning",
        choices=("multisine", "excitation"),
        default="excitation",
        help="tune on six excite-style references that reach the test sines' speeds (default) "
        "or on the 0.5-10 Hz multisine",
    )
    parser.add_argument(
        "--feedback-only",
        action="store_true",
        help="also print PI-PISMC's feedback alone (no feed-forward) at the same gains",
    )
    parser.add_argument("--quick", action="store_true", help="tiny sizes: checks that the script runs")
    args = parser.parse_args()
    config = load_plant_config(args)
    periods = 2 if args.quick else PERIODS
    gains = {g: getattr(config.controller, g) for g in GAINS}
    if args.starts or args.tune:
        plant = TwinPlant(config)
        tunings = tune_pismc_gains_from(plant, tuning_trajectories(plant, args.tuning, args.quick), evals=args.evals)
        if args.starts:
            print_starts(config, tunings, periods)
            return
        best = best_tuning(tunings)
        gains = best.gains
        print(
            f"tuned on the {args.tuning}, best of {len(STARTS)} starts (erms {best.erms_um:.4f} µm); for the "
            "preset's [controller] table:"
        )
        for name, value in gains.items():
            print(f"{name} = {value:.4g}")
    else:
        print("PI-PISMC gains (the preset's): " + ", ".join(f"{k} = {v:g}" for k, v in gains.items()))
    print_rows(config, gains, periods, args.feedback_only)


if __name__ == "__main__":
    main()
