"""``reproduce --plant NAME`` on another stroke and ``reproduce --seeds N``, in the tiny configuration.

One module fixture runs the tiny reproduction on ``short_stroke`` with two seeds,
then once more into the same folder (the cache must serve every seed).
"""

from __future__ import annotations

import dataclasses
import json
import re

import numpy as np
import pytest

from piezotrack.cli import main
from piezotrack.errors import DataError
from piezotrack.experiments.plant_scale import stroke_scale
from piezotrack.experiments.reproduce import nurbs_desired, reproduce
from piezotrack.experiments.reproduce_ordering import ordering_text
from piezotrack.experiments.reproduce_report import report_markdown
from piezotrack.experiments.seed_stats import sine_key
from piezotrack.twin import presets

SPREAD = re.compile(r"^\d+\.\d+ \(\d+\.\d+–\d+\.\d+\)$")


@pytest.fixture(scope="module")
def short_runs(tmp_path_factory, tiny_reproduce):
    out = tmp_path_factory.mktemp("short")
    settings = dataclasses.replace(tiny_reproduce, n_seeds=2, seed=4)
    config = presets.load("short_stroke")
    first, path = reproduce(out, settings, plant_config=config, progress=False, command="tiny short")
    report = path.read_text(encoding="utf-8")
    second, _ = reproduce(out, settings, plant_config=config, progress=False, command="tiny short")
    return out, settings, config, first, report, second


def _cells(report: str, method: str) -> list[list[str]]:
    return [
        [c.strip() for c in line.split("|")[1:-1]]
        for line in report.splitlines()
        if line.startswith("| ") and f"| {method} |" in line
    ]


def test_every_test_trajectory_stays_inside_the_short_stroke(short_runs):
    _, settings, config, result, _, _ = short_runs
    lo, hi = presets.working_range(config)
    assert (lo, hi) == (0.0, 15.0)
    tests = {f"{m} at {w:g} rad/s": run["desired"] for w, t in result.sines.items() for m, run in t.runs.items()}
    tests["Table 4 NURBS 1"] = result.ilc.desired["desired"]
    tests["Table 4 NURBS 2"] = nurbs_desired(
        config, settings, settings.seeds()["second NURBS desired trajectory"], "NURBS 2"
    )["desired"]
    tests |= {f"feasibility sine {s.omega_rad_s:g}": s.desired_um for s in result.feasibility.sines}
    tests["feasibility step"] = result.feasibility.step.reference_um
    tests["feasibility hold"] = np.array([result.feasibility.disturbance.hold_um])
    for name, y in tests.items():
        assert lo - 1e-9 <= y.min() and y.max() <= hi + 1e-9, (name, y.min(), y.max())
    # the sines are scaled, not clipped: they span the working range
    sine = result.sines[50.0].runs["PID"]["desired"]
    assert sine.max() == pytest.approx(15.0, abs=1e-4) and sine.min() == pytest.approx(0.0, abs=1e-3)
    # the excitation, the repeatability reference and the modelling tests stay inside the declared stroke
    smin, smax = config.limits.stroke_min_um, config.limits.stroke_max_um
    others = {"repeatability": result.feasibility.repeat.reference_um, "Table 2 test": result.table2.reference}
    for name, y in others.items():
        assert smin <= y.min() and y.max() <= smax, (name, y.min(), y.max())
    for model in (result.closed.model_,):
        p_lo, p_hi = model.envelope.stroke_um
        assert smin <= p_lo and p_hi <= smax and p_hi - p_lo > 10, model.envelope.stroke_um


def test_report_names_the_stroke_and_the_scaled_sine(short_runs):
    _, _, _, _, report, _ = short_runs
    assert "preset `short_stroke`, declared stroke -1.25..16.25 µm, working range 0–15 µm" in report
    assert "7.5 + 7.5 sin(w t) µm, the paper's 30 + 30 sin(w t) µm scaled" in report
    assert "## Table 3: tracking of 7.5 + 7.5 sin(w t) µm" in report
    assert "for orientation only" in report and "paper's rig (60 µm), for orientation: erms" in report
    assert "in 0–15 µm whose 99th percentile of |v| is 150 µm/s" in report  # Table 4: 600 µm/s x 0.25


def test_ordering_gives_the_figures_and_the_rate_dependent_options(short_runs):
    _, _, _, result, report, _ = short_runs
    # short_stroke has an amplifier current limit on: the report says so, with its value
    assert "amplifier.current_max_mA = 100 mA into 1.5 µF" in report
    # the feasibility section names the plant it ran on, not the reference twin
    assert "Plant: the preset `short_stroke` (resolved configuration in `plant.toml`)" in report
    assert "Plant: the reference twin" not in report
    # 7.5 um x 50 rad/s / 0.128 um/V = 2930 V/s, 23x below the 66,667 V/s slew limit
    assert "needs about 2,930 V/s (its peak speed over hysteresis.d_p), 23x below it, so the limit is not" in report
    for w, test in result.sines.items():
        pismc = test.errors["PI-PISMC"].erms_um
        open_mean = result.spread.spread(sine_key(w), "Open-LSTM", "erms_um").mean
        assert f"| {w:g} | {pismc:.4f} | " in report and f"| {pismc / open_mean:.2f} |" in report
    paper = presets.load("paper")
    on_paper = "\n".join(ordering_text(dataclasses.replace(result, plant_config=paper, scale=stroke_scale(paper))))
    assert "hysteresis.alpha_rate_s_per_V = 7.062e-05 s/V" in on_paper and "sensor.delay_samples = 5" in on_paper
    # on the 60 um sine: 30 x 50 / 0.511 = 2935 V/s; alpha x (1 + 7.062e-5 x 2935) = +21 %; 50 rad/s x 0.5 ms
    assert "the loop's alpha grows by 21 %" in on_paper and "phase lag of 1.4 degrees at 50 rad/s" in on_paper
    assert "amplifier.current_max_mA =" not in on_paper and "None of the twin's rate-dependent" not in on_paper
    assert "tuned gains" not in report  # short_stroke keeps the default sliding-mode gains
    as_paper = report_markdown(dataclasses.replace(result, plant_config=presets.load("paper")))
    assert "PI sliding-mode feedback with the plant's own tuned gains (controller.smc_lambda_per_s = " in as_paper
    on_reference = "\n".join(ordering_text(dataclasses.replace(result, plant_config=presets.load("reference"))))
    assert "None of the twin's rate-dependent options is on" in on_reference
    assert "alpha_rate_s_per_V =" not in on_reference and "delay_samples =" not in on_reference


def test_two_seeds_give_two_models_per_learned_method(short_runs):
    out, _, _, result, _, _ = short_runs
    assert result.spread.seeds == (4, 5)
    files = sorted(p.name for p in (out / "cache").glob("*.ptk"))
    # the first seed's Fig. 13 LSTM is Table 2's pos+vel model (same key, one file)
    first = ("closed-lstm", "open-lstm", "fig13-narx", "fig13-gru", "table2-lstm-pos+vel")
    for label in first:
        assert sum(re.fullmatch(f"{re.escape(label)}-[0-9a-f]{{16}}.ptk", f) is not None for f in files) == 1, label
    for label in ("closed-lstm", "open-lstm", "fig13-narx", "fig13-gru", "fig13-lstm"):
        assert sum(re.fullmatch(f"{label}-seed5-[0-9a-f]{{16}}.ptk", f) is not None for f in files) == 1, label
    trained = {c.label: c.key for c in result.cache if c.status == "trained"}
    assert trained["closed-lstm"] != trained["closed-lstm-seed5"]


def test_two_seeds_table_cells_and_config(short_runs):
    out, _, _, result, report, _ = short_runs
    for method in ("Closed-LSTM", "Open-LSTM"):
        rows = _cells(report, method)
        table3 = [r for r in rows if r[0] in {"5", "15", "30", "50"} and len(r) == 10]
        assert len(table3) == 4, rows
        for row in table3:
            assert all(SPREAD.match(c) for c in row[2:6]), row
    for row in _cells(report, "PID"):
        assert not SPREAD.match(row[3]), row  # the baselines ran once
    assert "mean (min–max) over 2 seeds (4, 5)" in report and "holds for each seed" in report
    values = result.spread.spread(sine_key(50.0), "Closed-LSTM", "erms_um").values
    assert len(values) == 2 and values[0] != values[1]  # two different models
    config = json.loads((out / "config.json").read_text(encoding="utf-8"))
    assert config["learned_seeds"] == [4, 5] and config["settings"]["n_seeds"] == 2
    assert {r["seed"] for r in config["per_seed"]} == {4, 5}
    assert config["stroke"]["working_range_um"] == [0.0, 15.0]


def test_rerun_reuses_every_seeds_models(short_runs):
    _, _, _, first, _, second = short_runs
    assert "trained" not in {c.status for c in second.cache}
    assert {"closed-lstm-seed5", "open-lstm-seed5"} <= {c.label for c in second.cache if c.status == "reused"}
    assert [c.key for c in first.cache] == [c.key for c in second.cache]


def test_cli_seeds_and_plant_reach_the_settings(tmp_path, monkeypatch, capsys):
    from piezotrack.experiments import reproduce as reproduce_experiment
    from piezotrack.experiments.reproduce import QUICK

    calls = []

    def fake(out, settings, *, plant_config, progress, command):
        calls.append((settings, plant_config, command))
        raise DataError("stop here")

    monkeypatch.setattr(reproduce_experiment, "reproduce", fake)
    argv = ["reproduce", "--out", str(tmp_path / "r"), "--quick", "--seeds", "3", "--plant", "short_stroke"]
    assert main(argv) == 2 and "stop here" in capsys.readouterr().err
    ((settings, config, command),) = calls
    assert settings == dataclasses.replace(QUICK, n_seeds=3)
    assert config == presets.load("short_stroke") and "--seeds 3" in command and "short_stroke" in command


def test_cli_refuses_zero_seeds(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["reproduce", "--out", str(tmp_path / "r"), "--seeds", "0"])
    assert exit_.value.code == 2
    assert "--seeds: expected a whole number >= 1, got '0'" in capsys.readouterr().err
