"""``--set SECTION.KEY=VALUE``: one twin parameter over ``--plant``, on every command that takes a plant."""

from __future__ import annotations

import argparse
import sys

import numpy as np
import pytest

from piezotrack.cli import build_parser, main
from piezotrack.cli.options import add_plant_option, load_plant_config
from piezotrack.cli.reproduce_cmd import _command as reproduce_command
from piezotrack.io import read_trajectory, write_trajectories
from piezotrack.trajectory import Trajectory
from piezotrack.twin import PlantConfig, presets
from piezotrack.twin.config import from_dict

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

#: Commands with a --plant of their own that do not take --set yet (wired by whoever edits them).
WITHOUT_SET: set[str] = set()


def _run(*argv) -> int:
    return main([str(a) for a in argv])


def _config(*argv: str) -> PlantConfig:
    parser = argparse.ArgumentParser()
    add_plant_option(parser)
    return load_plant_config(parser.parse_args(list(argv)))


def _shown(capsys, *argv: str) -> PlantConfig:
    assert _run("plant", "show", *argv) == 0
    return from_dict(tomllib.loads(capsys.readouterr().out))


def test_simulate_with_a_setting_changes_the_noise(tmp_path):
    t = np.arange(4000) * 1e-4
    ref = tmp_path / "ref.csv"
    write_trajectories(ref, [Trajectory(1e-4, {"reference": 30 + 10 * np.sin(2 * np.pi * 5 * t)})])
    noise = {}
    for label, extra in (("default", []), ("set", ["--set", "sensor.noise_rms_um=0.01"])):
        out = tmp_path / f"run_{label}.csv"
        assert _run("simulate", "--reference", ref, "--out", out, "--plant", "reference", "--seed", 1, *extra) == 0
        run = read_trajectory(out)
        noise[label] = float(np.std(run["actual"] - run["true"]))
    assert noise["default"] == pytest.approx(0.05, rel=0.1)
    assert noise["set"] == pytest.approx(0.01, rel=0.1)


def test_settings_go_over_the_plant_file_or_preset(capsys):
    config = _shown(capsys, "--plant", "paper", "--set", "creep.a1=0.2", "--set", "controller.kind=pismc")
    paper = presets.load("paper")
    assert config.creep.a1 == 0.2 and config.controller.kind == "pismc"
    assert config.creep.tau1_s == paper.creep.tau1_s and config.hysteresis == paper.hysteresis
    # over the reference twin without --plant; values read as TOML reads them; the last of one key wins
    config = _config(
        "--set", "sensor.delay_samples=3", "--set", "sampling.rate_hz=5e3", "--set", "sampling.rate_hz=4000"
    )
    assert config.sensor.delay_samples == 3 and config.sampling.rate_hz == 4000.0
    assert config.replace(sensor={"delay_samples": 0}, sampling={"rate_hz": 1e4}) == PlantConfig()
    assert _config() == PlantConfig()


@pytest.mark.parametrize(
    ("setting", "says"),
    [
        ("sensor.noise=0.01", "unknown key sensor.noise; known keys of [sensor]: noise_rms_um, filter_corner_hz"),
        ("sensors.noise_rms_um=0.01", "unknown section [sensors]; known sections: sampling, amplifier"),
        ("sensor.noise_rms_um=20", "sensor.noise_rms_um: 20 µm is outside the physically meaningful range [0, 10]"),
        ("sensor.delay_samples=2.5", "sensor.delay_samples must be a whole number, got 2.5"),
        ("controller.kind=pid", "controller.kind: must be one of pi, pismc, open, got 'pid'"),
        ("controller.kp_V_per_um=50", "unstable"),
    ],
)
def test_a_bad_setting_is_refused_naming_it(capsys, setting, says):
    assert _run("plant", "show", "--set", setting) == 2
    err = capsys.readouterr().err.strip()
    assert f"error: --set {setting}: " in err and says in err, err
    assert "Traceback" not in err and len(err.splitlines()) <= 2


@pytest.mark.parametrize(
    "text", ["noise_rms_um=0.01", "sensor.noise_rms_um", "sensor.noise_rms_um=", ".x=1", "a.b.c=1"]
)
def test_a_setting_not_of_the_form_section_key_value_is_a_usage_error(capsys, text):
    with pytest.raises(SystemExit) as exc:
        _run("simulate", "--reference", "x.csv", "--out", "y.csv", "--set", text)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "argument --set" in err and "give SECTION.KEY=VALUE, e.g. sensor.noise_rms_um=0.01" in err


def _commands() -> dict[str, argparse.ArgumentParser]:
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    out = {}
    for name, parser in sub.choices.items():
        inner = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        out.update({f"{name} {n}": p for n, p in inner[0].choices.items()} if inner else {name: parser})
    return out


def test_every_command_that_takes_a_plant_takes_settings():
    commands = _commands()
    flags = {name: {f for a in p._actions for f in a.option_strings} for name, p in commands.items()}
    with_plant = {name for name, f in flags.items() if "--plant" in f}
    with_set = {name for name, f in flags.items() if "--set" in f}
    assert {"simulate", "excite", "plant show", "demo", "reproduce", "features-compare", "tune"} <= with_set
    assert with_set <= with_plant
    assert with_plant - with_set <= WITHOUT_SET, with_plant - with_set


def test_reports_repeat_the_settings():
    """reproduce's report says the command it ran, --set included, as a shell would read it back."""
    args = build_parser().parse_args(["reproduce", "--out", "r", "--plant", "paper", "--set", 'controller.kind="pi"'])
    assert (
        reproduce_command(args) == "piezotrack reproduce --out r --seed 0 --plant paper --set 'controller.kind=\"pi\"'"
    )
