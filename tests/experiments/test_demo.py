import dataclasses

import pytest

from piezotrack.cli import main
from piezotrack.experiments.demo import (
    DemoSettings,
    erms_ratios,
    run_demo,
    summary_line,
    table3_markdown,
    table_text,
    write_demo_report,
)
from piezotrack.learn.features import FeatureSpec
from piezotrack.learn.model_file import load_model

TINY = DemoSettings(
    count=4,
    duration_s=1.0,
    velocity_um_s=800.0,
    epochs=2,
    periods=2,
    features=FeatureSpec("pos+vel", 4, 4, 10),
    allow_extrapolation=True,
)


def test_tiny_demo_writes_the_report(tmp_path):
    result = run_demo(TINY, progress=False)
    assert set(result.sines) == {5, 15, 30, 50}
    # the PID row is the twin's, independent of training
    assert result.sines[5].pid_errors.erms_um == pytest.approx(0.3764, rel=0.05)
    report = write_demo_report(result, tmp_path, command="test")
    text = report.read_text()
    for heading in ("Table 3", "Other trajectory families", "Figures"):
        assert heading in text
    for name in ("tracking_errors", "hysteresis_loops", "erms_vs_frequency", "training_curves"):
        assert (tmp_path / f"{name}.png").stat().st_size > 1000
    # the saved spec is the demo's, plus the input filter's taps that fitting designs
    assert dataclasses.replace(load_model(tmp_path / "model.ptk").spec, input_filter=()) == TINY.features
    assert "| 50 | Closed-LSTM |" in table3_markdown(result)
    html = (tmp_path / "report.html").read_text()
    assert "<table>" in html and html.count("data:image/png;base64,") == 4
    # the terminal table fits 100 columns and names the baseline the PI loop
    table = table_text(result)
    assert max(len(line) for line in table.splitlines()) <= 100
    assert "PI loop" in table and "7.96" in table
    ratios = erms_ratios(result)
    assert ratios[50] == pytest.approx(result.sines[50].pid_errors.erms_um / result.sines[50].lstm_errors.erms_um)
    line = summary_line(result)
    assert "lower erms than the plain PI loop" in line and line in text


def test_settings_are_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        TINY.count = 5


@pytest.mark.slow
def test_quick_demo_meets_the_issue_targets(tmp_path, capsys):
    """`piezotrack demo --quick` end to end; the accuracy targets of the full demo, relaxed for quick."""
    assert main(["demo", "--out", str(tmp_path), "--quick", "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("piezotrack demo: record 32 excitation runs")
    rows = [line.split() for line in out.splitlines() if line[:7].strip().replace(".", "").isdigit()]
    erms = {int(r[1]): float(r[4]) for r in rows}  # f, w, |, PI loop, Closed-LSTM, ...
    assert set(erms) == {5, 15, 30, 50}
    assert all(erms[w] <= 0.12 for w in (5, 15, 30)) and erms[50] <= 0.15
    assert max(len(line) for line in out.splitlines() if not line.startswith("report: ")) <= 100
    assert "lower erms than the plain PI loop" in out
    assert (tmp_path / "report.md").exists() and (tmp_path / "report.html").exists()


def test_tiny_demo_over_two_seeds(tmp_path):
    """``demo --seeds 2``: Closed-LSTM as mean (min–max) over two runs of the flow, PID once."""
    import json
    import re

    spread = re.compile(r"^\d+\.\d+ \(\d+\.\d+–\d+\.\d+\)$")
    result = run_demo(dataclasses.replace(TINY, n_seeds=2, seed=3), progress=False)
    assert result.spread.seeds == (3, 4)
    erms = result.spread.spread("sine 50 rad/s", "Closed-LSTM", "erms_um").values
    assert erms[0] != erms[1]  # two models
    table = table3_markdown(result)
    closed = [r.split("|") for r in table.splitlines() if "| Closed-LSTM |" in r]
    assert len(closed) == 4 and all(spread.match(c.strip()) for r in closed for c in r[3:8]), closed
    pid = [r.split("|") for r in table.splitlines() if "| PID |" in r]
    assert len(pid) == 4 and not any(spread.match(r[4].strip()) for r in pid)
    text = write_demo_report(result, tmp_path, command="test").read_text()
    assert "mean (min–max) over 2 seeds (3, 4)" in text
    families = [r.split("|") for r in text.splitlines() if r.startswith("| chirp") or r.startswith("| triangle")]
    assert families and all(spread.match(r[3].strip()) and spread.match(r[5].strip()) for r in families)
    config = json.loads((tmp_path / "config.json").read_text())
    assert config["seeds"] == [3, 4] and config["demo"]["n_seeds"] == 2
    assert {r["seed"] for r in config["per_seed"]} == {3, 4}


def test_demo_cli_seeds_reach_the_settings(tmp_path, monkeypatch):
    from piezotrack.experiments import demo as demo_lib

    seen = []

    def fake(settings, plant_config, *, progress):
        seen.append(settings)
        raise SystemExit(0)

    monkeypatch.setattr(demo_lib, "run_demo", fake)
    with pytest.raises(SystemExit):
        main(["demo", "--out", str(tmp_path / "d"), "--quick", "--seeds", "2", "--seed", "5"])
    assert seen == [dataclasses.replace(demo_lib.QUICK, n_seeds=2, seed=5)]


def test_tiny_demo_on_the_short_stroke_preset(tmp_path):
    """``demo --plant short_stroke``: every test on the preset's 0-15 um, the report says so."""
    from piezotrack.twin import presets

    config = presets.load("short_stroke")
    result = run_demo(TINY, config, progress=False)
    runs = [c.pid for c in result.sines.values()] + [c.pid for c in result.families]
    for run in runs:
        assert 0.0 - 1e-9 <= run["desired"].min() and run["desired"].max() <= 15.0 + 1e-9, run.name
    assert max(c.pid["desired"].max() for c in result.sines.values()) == pytest.approx(15.0, abs=1e-4)
    lo, hi = result.estimator.model_.envelope.stroke_um
    assert config.limits.stroke_min_um <= lo and hi <= config.limits.stroke_max_um
    text = write_demo_report(result, tmp_path, command="test").read_text()
    assert "## Table 3: tracking of 7.5 + 7.5 sin(w t) µm, the paper's 30 + 30 scaled" in text
    assert "for orientation only" in text and "paper's rig (60 µm), for orientation: erms" in text


def test_demo_cli_says_what_it_will_do_first(tmp_path, monkeypatch, capsys):
    """The first line comes before the heavy imports and the run, and names the sizes and a rough time."""
    from piezotrack.experiments import demo as demo_lib

    def fake(settings, plant_config, *, progress):
        print("RUN")
        raise SystemExit(0)

    monkeypatch.setattr(demo_lib, "run_demo", fake)
    with pytest.raises(SystemExit):
        main(["demo", "--out", str(tmp_path / "d"), "--quick"])
    lines = capsys.readouterr().out.splitlines()
    first = " ".join(line.strip() for line in lines[: lines.index("RUN")])
    assert lines[0].startswith("piezotrack demo: record 32 excitation runs of 3 s")
    assert "up to 40 epochs" in first and "roughly" in first and "2-core" in first
    assert max(len(line) for line in lines) <= 100


def test_rough_duration_scales_with_the_training_size():
    from piezotrack.experiments.demo_settings import FULL, MEASURED_RUN, QUICK, rough_duration_s

    full = dataclasses.replace(FULL, epochs=int(MEASURED_RUN["epochs"]))
    assert rough_duration_s(full) == pytest.approx(MEASURED_RUN["train_s"] + MEASURED_RUN["other_s"])
    assert rough_duration_s(QUICK) < rough_duration_s(FULL) < rough_duration_s(dataclasses.replace(FULL, n_seeds=2))


def _fake_result(pid, closed):
    """What summary_line reads of a DemoResult: each sine's PI loop erms and Closed-LSTM's (mean over seeds)."""
    from types import SimpleNamespace

    sines = {w: SimpleNamespace(pid_errors=SimpleNamespace(erms_um=p)) for w, p in pid.items()}
    spread = SimpleNamespace(spread=lambda key, method, figure: SimpleNamespace(mean=closed[float(key.split()[1])]))
    return SimpleNamespace(sines=sines, spread=spread)


def test_summary_line_is_computed_from_the_run():
    result = _fake_result(
        {5.0: 0.38, 15.0: 1.14, 30.0: 2.28, 50.0: 3.79}, {5.0: 0.05, 15.0: 0.05, 30.0: 0.05, 50.0: 0.1}
    )
    assert erms_ratios(result)[5.0] == pytest.approx(7.6)
    line = summary_line(result)
    assert line == "Closed-LSTM: 7.6-46x lower erms than the plain PI loop (sines 0.8-8.0 Hz, measured output).", line
    worse = summary_line(_fake_result({5.0: 0.38, 50.0: 3.79}, {5.0: 0.05, 50.0: 7.58}))
    assert "lower erms than the plain PI loop at 1 of 2 sines (up to 7.6x lower)" in worse
    assert "higher at the others (up to 2x higher)" in worse
