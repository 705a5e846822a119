import dataclasses

import pytest

from piezotrack.cli import main
from piezotrack.experiments.demo import DemoSettings, run_demo, table3_markdown, write_demo_report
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
    assert load_model(tmp_path / "model.ptk").spec == TINY.features
    assert "| 50 | Closed-LSTM |" in table3_markdown(result)


def test_settings_are_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        TINY.count = 5


@pytest.mark.slow
def test_quick_demo_meets_the_issue_targets(tmp_path, capsys):
    """`piezotrack demo --quick` end to end; the accuracy targets of the full demo, relaxed for quick."""
    assert main(["demo", "--out", str(tmp_path), "--quick", "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "| 50 | Closed-LSTM |" in out
    rows = [line.split("|") for line in out.splitlines() if "| Closed-LSTM |" in line]
    erms = {int(r[1]): float(r[4]) for r in rows}
    assert all(erms[w] <= 0.12 for w in (5, 15, 30)) and erms[50] <= 0.15
    assert (tmp_path / "report.md").exists()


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
