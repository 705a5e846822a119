"""The reproduction's tracking-against-frequency section: in the tiny run, left out by
``--no-bandwidth``, skipped with a note on a plant of other physics."""

from __future__ import annotations

import dataclasses
import json
import re

import pytest

from piezotrack.cli import main
from piezotrack.errors import DataError
from piezotrack.experiments import tracking_bandwidth as tb
from piezotrack.experiments.reproduce import STAGES, reproduce
from piezotrack.experiments.reproduce_bandwidth import FIGURE, HEADING, section_plant
from piezotrack.twin import presets


@pytest.fixture(scope="module")
def with_section(tmp_path_factory, tiny_reproduce):
    out = tmp_path_factory.mktemp("repro-bw")
    result, path = reproduce(out, tiny_reproduce, progress=False, command="tiny test")
    return out, result, path.read_text(encoding="utf-8")


def test_tiny_run_has_the_section(with_section):
    out, result, report = with_section
    assert HEADING in report
    section = report.split(HEADING, 1)[1].split("\n## ", 1)[0]
    assert "Skipped" not in section
    first = result.bandwidth.first
    assert first is not None and not result.bandwidth.skipped
    assert len(first.rows) == len(tb.bandwidth_tests(result.plant_config.sampling.rate_hz))
    for method in tb.COMPARED:
        assert f"{method} erms (%)" in section
    assert "| sine 5 µm | 150 |" in section and "| band-limited 5 µm | 100 |" in section
    assert f"--plant {tb.FAST_PRESET}" in section and "--model-rate 2000" in section
    assert f"({FIGURE})" in section and (out / FIGURE).read_bytes()[:4] == b"\x89PNG"
    assert first.model["model_rate_hz"] == pytest.approx(2000.0) and first.model["interpolation"] == "cubic"
    config = json.loads((out / "config.json").read_text(encoding="utf-8"))
    rows = config["tracking_bandwidth"]["by_seed"]["0"]["rows"]
    assert len(rows) == len(first.rows) and set(rows[0]["erms_percent"]) == set(tb.COMPARED)
    assert "Tracking against frequency" in result.timings_s and STAGES[-1] == "Tracking against frequency"
    labels = [c.label for c in result.cache]
    assert "fast-closed-lstm" in labels
    # the HTML embeds the figure too
    page = (out / "report.html").read_text(encoding="utf-8")
    assert len(re.findall(r"<img ", page)) == len(re.findall(r"!\[", report))


def test_no_bandwidth_leaves_it_out(tmp_path, tiny_reproduce):
    settings = dataclasses.replace(tiny_reproduce, bandwidth=False)
    result, path = reproduce(tmp_path, settings, progress=False)
    report = path.read_text(encoding="utf-8")
    assert result.bandwidth.first is None and "--no-bandwidth" in result.bandwidth.skipped
    section = report.split(HEADING, 1)[1].split("\n## ", 1)[0]
    assert "Skipped: skipped by --no-bandwidth" in section
    assert FIGURE not in report and not (tmp_path / FIGURE).exists()
    assert "fast-closed-lstm" not in [c.label for c in result.cache]


def test_section_runs_on_the_reference_physics_only():
    fast = presets.load("reference_fast")
    assert section_plant(presets.load("reference")) == (fast, "")
    assert section_plant(fast) == (fast, "")
    plant, why = section_plant(presets.load("short_stroke"))
    assert plant is None and "reference_fast" in why and "skipped" in why


def test_cli_no_bandwidth_reaches_the_settings(tmp_path, monkeypatch, capsys):
    from piezotrack.experiments import reproduce as reproduce_experiment

    calls = []

    def fake(out, settings, *, plant_config, progress, command):
        calls.append((settings, command))
        raise DataError("stop here")

    monkeypatch.setattr(reproduce_experiment, "reproduce", fake)
    for extra, expected in (([], True), (["--no-bandwidth"], False)):
        argv = ["reproduce", "--out", str(tmp_path / "r"), "--quick", "--no-progress", *extra]
        assert main(argv) == 2 and "stop here" in capsys.readouterr().err
        settings, command = calls.pop()
        assert settings.bandwidth is expected and ("--no-bandwidth" in command) is not expected
