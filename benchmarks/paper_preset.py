"""The ``paper`` preset beside the paper: PID and PI-PISMC rows of Table 3, and PI-PISMC's tuned gains.

Usage: python benchmarks/paper_preset.py [--tune] [--evals N] [--starts] [--tuning multisine|excitation]
                                         [--feedback-only] [--plant NAME|FILE] [--set SECTION.KEY=VALUE ...]

Prints, at each of the paper's sines (30 + 30 sin(w t) µm, four periods,
the first skipped), the erms of the measured output of plain PI (the
paper's PID row) and of PI-PISMC, beside the paper's Table 3 and their
ratio. PI-PISMC runs with the sliding-mode gains stored in the preset's
``[controller]`` table (smc_lambda_per_s, smc_gain_V, smc_boundary_um).

``--tune`` first tunes those three gains with Nelder-Mead (scipy) from each of
four starting gains (:data:`STARTS`), keeps the lowest tuning erms, and prints
them as TOML for the preset file; then the rows. It tunes on trajectories that
are NOT test sines: by default (``--tuning excitation``) six 3 s references of
``piezotrack excite``'s kind (seed 11), which reach the test sines' speeds;
``--tuning multisine`` a 0.5-10 Hz multisine on 5-55 µm (3 s, seed 11).

``--starts`` instead prints the rows of each start's optimum: the tuning erms
can be flat along a ridge of gains whose rows differ. ``--feedback-only`` adds
the row of PI-PISMC's feedback alone at the same gains (its feed-forward set to
zero): how much of PI-PISMC's lead over PID its inverse model makes. ``--set`` overrides plant
parameters (e.g. ``--set sensor.filter_corner_hz=400``) to try a calibration.
"""

from __future__ import annotations

import argparse

import numpy as np
from _records import recorded
from scipy.optimize import minimize

from piezotrack.analysis.metrics import tracking_errors
from piezotrack.baselines.pismc import PIPISMC
from piezotrack.experiments import paper
from piezotrack.experiments.stages import TAIL_S, sine_desired
from piezotrack.trajectories import families
from piezotrack.trajectories.excitation import plant_references
from piezotrack.trajectory import Trajectory
from piezotrack.twin import PlantConfig, TwinPlant, presets

PERIODS = 4
GAINS = ("smc_lambda_per_s", "smc_gain_V", "smc_boundary_um")
#: Starting gains of ``--starts`` (lambda 1/s, K V, phi um): PIPISMC's defaults first.
STARTS = ((3000.0, 5.0, 20.0), (1000.0, 15.0, 6.0), (300.0, 5.0, 2.0), (10000.0, 50.0, 30.0))


def preset_gains(config: PlantConfig) -> dict[str, float]:
    """The PI sliding-mode gains stored in ``config``'s controller table."""
    return {g: getattr(config.controller, g) for g in GAINS}


def tuning_trajectory(rate_hz: float) -> Trajectory:
    """The trajectory the gains are tuned on: a 3 s multisine on 0-60 µm, none of the test sines."""
    x = families.multisine(3.0, rate_hz, frequencies_hz=(0.5, 1.5, 3.0, 6.0, 10.0), seed=11)
    return Trajectory(1 / rate_hz, {"desired": x}, name="tuning multisine")


def tuning_excitation(config: PlantConfig, count: int = 6) -> list[Trajectory]:
    """``--tuning excitation``: ``count`` 3 s references of ``piezotrack excite --plant``'s kind (seed 11).

    They span the plant's working range at the excitation's cycle of speeds (about 80 to
    2,200 µm/s on ``paper``), the speeds of the test sines included; none is a sine.
    """
    refs = plant_references(count, 3.0, config.sampling.rate_hz, config.limits.motion, seed=11)
    return [Trajectory(config.dt, {"desired": r}, name=f"tuning excitation {i}") for i, r in enumerate(refs)]


def erms(desired: np.ndarray, run: Trajectory, dt: float, skip_s: float, end: int) -> float:
    return tracking_errors(desired[:end], run["actual"][:end], dt=dt, skip_s=skip_s).erms_um


def tune(
    config: PlantConfig,
    *,
    evals: int = 300,
    seed: int = 0,
    start: tuple[float, float, float] | None = None,
    on: str = "excitation",
) -> tuple[dict[str, float], float]:
    """PI-PISMC gains minimising erms (Nelder-Mead in log space) on ``on``'s trajectories.

    ``on`` is ``"excitation"`` (:func:`tuning_excitation`, the rms of their erms; the
    default) or ``"multisine"`` (:func:`tuning_trajectory`). Starts from ``start`` (lambda, K,
    phi), by default :class:`~piezotrack.baselines.pismc.PIPISMC`'s default gains.
    """
    method = PIPISMC(seed=seed).fit(TwinPlant(config))
    start = dict(zip(GAINS, start, strict=True)) if start else {g: getattr(method, g) for g in GAINS}
    tracks = [tuning_trajectory(config.sampling.rate_hz)] if on == "multisine" else tuning_excitation(config)

    def loss(theta: np.ndarray) -> float:
        for name, value in zip(GAINS, np.exp(theta), strict=True):
            setattr(method, name, float(value))  # the model is fitted once; only the feedback changes
        squares = []
        for desired in tracks:
            try:
                run = method.track(TwinPlant(config), desired)
            except ValueError:  # an unstable gain set diverges (DataError) or is refused (ConfigError)
                return 1e3
            squares.append(erms(desired["desired"], run, desired.dt, 0.5, desired.n) ** 2)
        return float(np.sqrt(np.mean(squares)))

    x0 = np.log([start[g] for g in GAINS])
    result = minimize(loss, x0, method="Nelder-Mead", options={"maxfev": evals, "xatol": 1e-2, "fatol": 1e-4})
    return dict(zip(GAINS, (float(v) for v in np.exp(result.x)), strict=True)), float(result.fun)


class FeedbackOnly(PIPISMC):
    """PI-PISMC with its feed-forward set to zero: the PI sliding-mode feedback alone (``--feedback-only``)."""

    def feedforward(self, desired_um: np.ndarray) -> np.ndarray:
        return np.zeros_like(np.asarray(desired_um, dtype=float))


def rows(
    config: PlantConfig, gains: dict[str, float], *, seed: int = 0, method_class: type[PIPISMC] = PIPISMC
) -> dict[float, tuple[float, float]]:
    """{w: (PID erms, PI-PISMC erms)} at the paper's sines, µm (measured output)."""
    plant = TwinPlant(config)
    plant.reset(seed=seed)
    method = method_class(seed=seed, **gains).fit(TwinPlant(config))
    out = {}
    for w in paper.SINE_OMEGAS_RAD_S:
        desired = sine_desired(w, config.sampling.rate_hz, PERIODS)
        end = desired.n - int(round(TAIL_S * config.sampling.rate_hz))
        yd = desired["desired"]
        skip = 2 * np.pi / w
        out[w] = (
            erms(yd, plant.run(yd), desired.dt, skip, end),
            erms(yd, method.track(TwinPlant(config), desired), desired.dt, skip, end),
        )
    return out


def tune_best(config: PlantConfig, *, evals: int = 300, on: str = "excitation") -> tuple[dict[str, float], float]:
    """:func:`tune` from each of :data:`STARTS`; the gains of the lowest tuning erms (the first on a tie)."""
    found = [tune(config, evals=evals, start=start, on=on) for start in STARTS]
    return min(found, key=lambda pair: pair[1])


def with_overrides(config: PlantConfig, items: list[str]) -> PlantConfig:
    """``config`` with ``SECTION.KEY=VALUE`` overrides (values as TOML would read them: int, float)."""
    sections: dict[str, dict[str, float | int]] = {}
    for item in items:
        key, _, value = item.partition("=")
        section, _, name = key.partition(".")
        if not (section and name and value):
            raise SystemExit(f"--set {item!r}: give SECTION.KEY=VALUE, e.g. sensor.filter_corner_hz=400")
        sections.setdefault(section, {})[name] = int(value) if value.lstrip("-").isdigit() else float(value)
    return config.replace(**sections) if sections else config


def print_starts(config: PlantConfig, evals: int, on: str = "excitation") -> None:
    """Tune from each of :data:`STARTS`; print each optimum's tuning erms and PI-PISMC's ratios to the paper."""
    print(
        "| start (lambda, K, phi) | tuned (lambda, K, phi) | tuning erms | "
        + " | ".join(f"{w:g} rad/s" for w in paper.SINE_OMEGAS_RAD_S)
        + " |"
    )
    print("|---|---|---|" + "---|" * len(paper.SINE_OMEGAS_RAD_S))
    for start in STARTS:
        gains, best = tune(config, evals=evals, start=start, on=on)
        table = rows(config, gains)
        cells = " | ".join(f"{pis:.4f} ({pis / paper.TABLE3[w]['PI-PISMC'][1]:.2f}x)" for w, (_, pis) in table.items())
        tuned = ", ".join(f"{v:.4g}" for v in gains.values())
        print(f"| {', '.join(f'{v:g}' for v in start)} | {tuned} | {best:.4f} | {cells} |", flush=True)


@recorded
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--plant", default="paper", help="preset name or TOML file (default: paper)")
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
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="SECTION.KEY=VALUE",
        help="override a plant parameter (repeatable), e.g. sensor.filter_corner_hz=400",
    )
    args = parser.parse_args()
    config = with_overrides(presets.load(args.plant), args.set)
    if args.starts:
        print_starts(config, args.evals, args.tuning)
        return
    gains = preset_gains(config)
    if args.tune:
        gains, best = tune_best(config, evals=args.evals, on=args.tuning)
        print(
            f"tuned on the {args.tuning}, best of {len(STARTS)} starts (erms {best:.4f} um); for the "
            "preset's [controller] table:"
        )
        for name, value in gains.items():
            print(f"{name} = {value:.4g}")
    else:
        print("PI-PISMC gains (the preset's): " + ", ".join(f"{k} = {v:g}" for k, v in gains.items()))
    defaults = {g: getattr(PIPISMC(), g) for g in GAINS}
    print("(PI-PISMC untuned: PIPISMC's defaults " + ", ".join(f"{k} = {v:g}" for k, v in defaults.items()) + ")")
    print(
        "\n| w rad/s | PID | paper PID | ratio | PI-PISMC tuned | PI-PISMC untuned | paper PI-PISMC "
        "| ratio tuned | ratio untuned |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    worst = [0.0, 0.0, 0.0]
    table = rows(config, gains)
    untuned = rows(config, defaults)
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
    if args.feedback_only:
        alone = rows(config, gains, method_class=FeedbackOnly)
        print(
            "\nPI-PISMC's feedback alone (feed-forward zero), same gains; each beside PID and the paper's "
            "PI-PISMC / PID:"
        )
        for w, (pid, pis) in alone.items():
            p = paper.TABLE3[w]
            print(
                f"w = {w:g} rad/s: {pis:.4f} um ({pis / pid:.2f}x PID); with its feed-forward "
                f"{table[w][1] / pid:.3f}x PID; the paper's PI-PISMC {p['PI-PISMC'][1] / p['PID'][1]:.3f}x its PID"
            )
    lo, hi = min(table), max(table)
    paper_growth = paper.TABLE3[hi]["PI-PISMC"][1] / paper.TABLE3[lo]["PI-PISMC"][1]
    print(
        f"PI-PISMC growth from {lo:g} to {hi:g} rad/s: {table[hi][1] / table[lo][1]:.1f}x (paper {paper_growth:.1f}x)"
    )


if __name__ == "__main__":
    main()
