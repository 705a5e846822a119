"""Table 3's ordering: which holds, on the means over the seeds and for each seed, and why.

:func:`ordering` sorts the methods at each frequency by their measured erms
(a learned method's mean over the seeds where the result has several);
:func:`ordering_text` writes the verdict, the PI-PISMC / Open-LSTM figures
behind it, and a sentence drawn from the plant's configuration (its
rate-dependent options, :func:`~piezotrack.experiments.plant_scale.rate_dependent_options`)
and from those figures. Nothing here presumes an outcome.
"""

from __future__ import annotations

from collections.abc import Mapping

from piezotrack.experiments import paper
from piezotrack.experiments.plant_scale import rate_dependent_options
from piezotrack.experiments.reproduce_setup import Reproduction
from piezotrack.experiments.seed_stats import SeedTable, sine_key
from piezotrack.experiments.stages import SineTest

__all__ = ["erms", "ordering", "ordering_text"]

METHODS_TABLE3 = paper.TABLE3_METHODS


def erms(test: SineTest, method: str, spread: SeedTable | None = None, seed: int | None = None) -> float:
    """``method``'s measured erms on ``test``, µm: its mean over the seeds (or seed ``seed``'s)
    where ``spread`` has it, else the single run's."""
    key = sine_key(test.omega_rad_s)
    if spread is not None and spread.has(key, method):
        values = spread.spread(key, method, "erms_um")
        return values.mean if seed is None else values.values[values.seeds.index(seed)]
    return test.errors[method].erms_um


def ordering(
    sines: Mapping[float, SineTest], spread: SeedTable | None = None, seed: int | None = None
) -> dict[float, tuple[list[str], bool]]:
    """Per frequency: methods sorted by measured erms, and whether the paper's order holds.

    With ``spread``, a learned method is placed by its mean erms over the seeds
    (or by seed ``seed``'s figure).
    """
    out = {}
    for w, test in sines.items():
        values = {m: erms(test, m, spread, seed) for m in test.errors}
        order = sorted(values, key=lambda m: values[m])
        out[w] = (order, order == list(METHODS_TABLE3))
    return out


def _ws(ws: list[float]) -> str:
    return ", ".join(f"{w:g}" for w in ws)


def ordering_text(result: Reproduction) -> list[str]:
    """The ordering section: the order per frequency, the verdict, and why (see the module notes)."""
    sines, spread = result.sines, result.spread
    seeds = spread.seeds
    many = len(seeds) > 1
    orders = ordering(sines, spread)
    per_seed = {k: ordering(sines, spread, k) for k in seeds}
    what = f"mean erms over the {len(seeds)} seeds" if many else "erms"
    head = (
        f"| w (rad/s) | measured order, lowest {what} first | paper's order (Closed-LSTM < Open-LSTM < "
        "PI-PISMC < PID) holds |"
    )
    rows = [head + (" holds for each seed |" if many else ""), "|---|---|---|" + ("---|" if many else "")]
    for w, (order, holds) in orders.items():
        row = f"| {w:g} | {' < '.join(order)} | {'yes' if holds else '**no**'} |"
        if many:
            n = sum(per_seed[k][w][1] for k in seeds)
            row += f" {n} of {len(seeds)} |"
        rows.append(row)
    held = [w for w, (_, ok) in orders.items() if ok]
    on = " on the means over the seeds" if many else ""
    if len(held) == len(orders):
        verdict = f"The paper's ordering holds at every frequency{on}."
    else:
        failed = _ws([w for w in orders if w not in held])
        verdict = (
            f"**The paper's ordering does not hold at every frequency**{on} (it fails at {failed} rad/s); "
            "the measured order is in the table. Nothing was tuned to force it."
        )
    if many:
        held_cases = sum(ok for k in seeds for _, ok in per_seed[k].values())
        cases = len(seeds) * len(orders)
        verdict += (
            f" Seed by seed ({', '.join(map(str, seeds))}), it holds in {held_cases} of {cases} "
            "(seed, frequency) cases"
            + (", at every frequency for every seed." if held_cases == cases else " (the last column).")
        )
    return [*rows, "", verdict, "", *_why(result, many), "", _growth(result)]


def _why(result: Reproduction, many: bool) -> list[str]:
    """PI-PISMC against Open-LSTM per frequency, and a sentence from the plant's configuration."""
    sines, spread = result.sines, result.spread
    cell, of_mean = (", mean (min–max)", " (mean)") if many else ("", "")
    rows = [
        f"| w (rad/s) | PI-PISMC erms (µm) | Open-LSTM erms (µm){cell} | PI-PISMC / Open-LSTM{of_mean} |",
        "|---|---|---|---|",
    ]
    ratios = {}
    for w, test in sines.items():
        pismc, open_ = erms(test, "PI-PISMC", spread), erms(test, "Open-LSTM", spread)
        ratios[w] = pismc / open_
        open_cell = (
            spread.spread(sine_key(w), "Open-LSTM", "erms_um").cell()
            if spread.has(sine_key(w), "Open-LSTM")
            else f"{open_:.4f}"
        )
        rows.append(f"| {w:g} | {pismc:.4f} | {open_cell} | {ratios[w]:.2f} |")
    ahead = [w for w, r in ratios.items() if r < 1]
    behind = [w for w, r in ratios.items() if r >= 1]
    residual = result.pismc.model_.rms_residual_
    ws = list(sines)
    config = result.plant_config
    fastest = result.scale.sine_amplitude_um * ws[-1] / config.hysteresis.d_p  # the drive's peak rate, V/s
    options = rate_dependent_options(config, fastest_V_s=fastest, fastest_rad_s=ws[-1])
    growth_p = erms(sines[ws[-1]], "PI-PISMC") / erms(sines[ws[0]], "PI-PISMC")
    growth_o = erms(sines[ws[-1]], "Open-LSTM", spread) / erms(sines[ws[0]], "Open-LSTM", spread)
    facts = []
    if ahead:
        facts.append(f"PI-PISMC is ahead of Open-LSTM at {_ws(ahead)} rad/s")
    if behind:
        facts.append(f"Open-LSTM is ahead of (or level with) PI-PISMC at {_ws(behind)} rad/s")
    text = "; ".join(facts) + (
        f" (the ratio PI-PISMC / Open-LSTM goes from {ratios[ws[0]]:.2f} at {ws[0]:g} rad/s to "
        f"{ratios[ws[-1]]:.2f} at {ws[-1]:g} rad/s; PI-PISMC's erms grows {growth_p:.1f}x over that range, "
        f"Open-LSTM's {growth_o:.1f}x). PI-PISMC's feed-forward is a rate-independent Prandtl-Ishlinskii "
        f"inverse, identified in open loop at one drive rate; its model fits this plant's open-loop "
        f"hysteresis to {residual:.3f} µm rms. "
    )
    if options:
        text += (
            "This plant has rate-dependent options on: " + "; ".join(options) + ". With them the plant's "
            "response depends on how fast it is driven, which a rate-independent inverse does not model and "
            "which the Open-LSTM, trained on open-loop recordings over a range of drive rates, can learn; "
            "the figures above show how far that carries at each frequency."
        )
    else:
        text += (
            "None of the twin's rate-dependent options is on for this plant (hysteresis.alpha_rate_s_per_V, "
            "amplifier.current_max_mA and sensor.delay_samples are all 0): its hysteresis is rate-independent, "
            "the case a Prandtl-Ishlinskii inverse models up to its fit residual, so PI-PISMC's feed-forward "
            "is limited by that residual rather than by the rate; `benchmarks/open_loop_inverses.py` in the "
            "repository compares the two inverses alone and beside the same PI loop."
        )
    return [*rows, "", text]


def _growth(result: Reproduction) -> str:
    sines, spread, scale = result.sines, result.spread, result.scale
    ws = list(sines)
    who = "paper" if scale.comparable else "the paper's rig"
    growth = []
    for m in METHODS_TABLE3:
        lo, hi = erms(sines[ws[0]], m, spread), erms(sines[ws[-1]], m, spread)
        p = paper.TABLE3[ws[-1]][m][1] / paper.TABLE3[ws[0]][m][1]
        growth.append(f"{m} {hi / lo:.1f}x ({who} {p:.1f}x)")
    mean = " (learned methods: of the means over the seeds)" if len(spread.seeds) > 1 else ""
    return f"Growth of erms from {ws[0]:g} to {ws[-1]:g} rad/s{mean}: " + "; ".join(growth) + "."
