"""The reproduction in a tiny configuration: report, HTML, cache reuse; the quick one via the CLI."""

from __future__ import annotations

import dataclasses
import re

import pytest

from piezotrack.cli import main
from piezotrack.errors import DataError
from piezotrack.experiments.report_html import markdown_to_html, write_html
from piezotrack.experiments.reproduce import METHODS_TABLE3, ordering, reproduce

HEADINGS = [
    "## Closed-loop feasibility on the twin (paper Sec. 4.2)",
    "## Table 2: modelling error of the feature sets (Sec. 4.3)",
    "## Fig. 13: NARX, GRU and LSTM (Sec. 4.4)",
    "## Table 3: tracking of 30 + 30 sin(w t) µm (Sec. 4.6.1)",
    "## Table 4: ILC, Closed-LSTM and PID on a random NURBS trajectory (Sec. 4.6.2)",
]


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory, tiny_reproduce):
    out = tmp_path_factory.mktemp("repro")
    first, path = reproduce(out, tiny_reproduce, progress=False, command="tiny test")
    first_report = path.read_text(encoding="utf-8")
    second, path = reproduce(out, tiny_reproduce, progress=False, command="tiny test")
    return out, first, first_report, second, path.read_text(encoding="utf-8")


def test_report_has_every_table_and_figure(two_runs):
    out, first, report, _, _ = two_runs
    for heading in HEADINGS:
        assert heading in report, heading
    assert "ILC erms per trial" in report and "not retrained" in report
    images = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", report)
    assert len(images) >= 13
    for name in images:
        assert (out / name).is_file(), name
    for method in METHODS_TABLE3:
        assert f"| 50 | {method} |" in report
    for name in ("plant.toml", "config.json"):
        assert (out / name).is_file()
    assert set(first.sines) == {5.0, 15.0, 30.0, 50.0}
    assert all(len(order) == 4 for order, _ in ordering(first.sines).values())


def test_report_explains_where_pismc_beats_open_lstm(two_runs):
    _, first, report, _, _ = two_runs
    ahead = [w for w, t in first.sines.items() if t.errors["PI-PISMC"].erms_um < t.errors["Open-LSTM"].erms_um]
    assert ("PI-PISMC is ahead of Open-LSTM" in report) == bool(ahead)
    if ahead:
        assert f"{first.pismc.model_.rms_residual_:.3f} µm rms" in report


def test_html_is_self_contained(two_runs):
    out, _, report, _, _ = two_runs
    page = (out / "report.html").read_text(encoding="utf-8")
    sources = re.findall(r'<img [^>]*src="([^"]+)"', page)
    assert len(sources) == len(re.findall(r"!\[", report))
    assert all(src.startswith("data:image/png;base64,") for src in sources)
    assert "<table>" in page and "<h2>Table 4" in page


def test_second_run_reuses_the_cache(two_runs):
    _, first, _, second, report = two_runs
    assert {c.status for c in first.cache} >= {"trained"}
    assert "trained" not in {c.status for c in second.cache}
    reused = [c.label for c in second.cache if c.status == "reused"]
    assert "open-lstm" in reused and "fig13-gru" in reused
    assert "**reused** from `cache/" in report
    assert [c.key for c in first.cache] == [c.key for c in second.cache]


def test_markdown_subset():
    page = markdown_to_html("# T\n\n- a **b**\n- `c<d`\n\n```\nx < y\n```\n\ntext & more\nsame para")
    assert "<ul>" in page and "<strong>b</strong>" in page and "<code>c&lt;d</code>" in page
    assert "<pre><code>x &lt; y\n</code></pre>" in page
    assert "<p>text &amp; more\nsame para</p>" in page


def test_images_are_embedded_and_urls_kept(tmp_path):
    (tmp_path / "fig.png").write_bytes(b"\x89PNG fake")
    page = markdown_to_html("# R\n\n![a](fig.png) and ![b](https://example.org/b.png)", base_dir=tmp_path)
    sources = re.findall(r'<img [^>]*src="([^"]+)"', page)
    assert sources == ["data:image/png;base64,iVBORyBmYWtl", "https://example.org/b.png"]
    assert "<title>R</title>" in page


def test_missing_image_is_an_error(tmp_path):
    (tmp_path / "r.md").write_text("# R\n\n![gone](gone.png)\n", encoding="utf-8")
    with pytest.raises(DataError, match="gone.png"):
        write_html(tmp_path / "r.md")


def test_cli_flags_reach_the_settings(tmp_path, monkeypatch, capsys):
    """``reproduce --quick --seed 3 --threads 2`` runs QUICK with that seed and thread count."""
    from piezotrack.experiments import reproduce as reproduce_experiment
    from piezotrack.experiments.reproduce import QUICK
    from piezotrack.twin import PlantConfig

    calls = []

    def fake(out, settings, *, plant_config, progress, command):
        calls.append((out, settings, plant_config, progress, command))
        raise DataError("stop here")

    monkeypatch.setattr(reproduce_experiment, "reproduce", fake)
    plant = tmp_path / "p.toml"
    plant.write_text("[controller]\nkp_V_per_um = 0.2\n")
    argv = [
        "reproduce",
        "--out",
        str(tmp_path / "r"),
        "--quick",
        "--seed",
        "3",
        "--threads",
        "2",
        "--plant",
        str(plant),
        "--no-progress",
    ]
    assert main(argv) == 2 and "stop here" in capsys.readouterr().err
    ((out, settings, config, progress, command),) = calls
    assert settings == dataclasses.replace(QUICK, seed=3, threads=2)
    assert config.controller.kp_V_per_um == 0.2 and config.sensor == PlantConfig().sensor
    assert progress is False and "--quick" in command and "--seed 3" in command


@pytest.mark.slow
def test_quick_reproduction_via_the_cli(tmp_path):
    """The real ``--quick`` variant, end to end (at most ten minutes on a 2-core CPU)."""
    assert main(["reproduce", "--out", str(tmp_path), "--quick", "--no-progress"]) == 0
    report = (tmp_path / "report.md").read_text(encoding="utf-8")
    assert "**quick variant**" in report
    for heading in HEADINGS:
        assert heading in report
    assert (tmp_path / "report.html").stat().st_size > 100_000
