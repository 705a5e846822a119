"""Help texts and docs state the defaults the code uses (taken from the code, not typed)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from piezotrack.cli import build_parser, main
from piezotrack.learn.defaults import DEFAULT_INTERPOLATION, DEFAULT_MODEL_RATE_HZ, DEFAULT_WINDOW_MS

DOCS = Path(__file__).resolve().parents[2] / "docs"


def command_help(name: str) -> str:
    sub = next(a for a in build_parser()._actions if a.__class__.__name__ == "_SubParsersAction")
    return " ".join(sub.choices[name].format_help().split())  # line breaks as spaces


def test_demo_help_gives_the_default_model_rate():
    text = command_help("demo")
    assert f"a {DEFAULT_MODEL_RATE_HZ:g} Hz model" in text
    assert "1 kHz" not in text


def test_identify_help_gives_the_default_model_rate():
    text = command_help("identify")
    assert f"(default {DEFAULT_MODEL_RATE_HZ:g}, or the loop rate if slower)" in text


def test_excite_help_gives_the_default_velocity():
    from piezotrack.trajectories.excitation import DEFAULT_VELOCITY_UM_S

    assert f"(default: {DEFAULT_VELOCITY_UM_S:g} on the reference twin's" in command_help("excite")


def test_deployment_doc_gives_the_default_preview():
    """docs/deployment.md's preview for train's defaults on a 10 kHz loop is the one the code computes."""
    from piezotrack.deploy.streaming import preview_samples
    from piezotrack.learn.closed_lstm import ClosedLSTM
    from piezotrack.learn.features import FeatureSpec, Timing

    # what train builds: its features and timing, the input filter designed at the loop rate
    spec, _ = ClosedLSTM(
        features=FeatureSpec(interpolation=DEFAULT_INTERPOLATION),
        timing=Timing(None, DEFAULT_WINDOW_MS, DEFAULT_WINDOW_MS),
    ).resolve_features(1e4)
    samples = preview_samples(spec)
    text = " ".join((DOCS / "deployment.md").read_text(encoding="utf-8").split())
    found = re.search(r"\*\*P = (\d+) samples = (\d+(?:\.\d+)?) ms\*\*", text)
    assert found, "the bold default preview is gone from docs/deployment.md"
    assert (int(found[1]), float(found[2])) == (samples, round(samples / 1e4 * 1e3, 1))
    assert f"H = {spec.filter_half}" in text
    assert f"m = {spec.future} and D = {spec.decimation}" in text


def test_version_is_the_installed_one(capsys):
    from importlib.metadata import version

    import piezotrack

    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0
    printed = capsys.readouterr().out.strip()
    assert printed == f"piezotrack {piezotrack.__version__}" == f"piezotrack {version('piezotrack')}"
