"""Named presets: listed, loaded by name or path, limits valid, twins stable, trajectories scaled."""

from __future__ import annotations

import argparse

import numpy as np
import pytest

from piezotrack.cli.options import load_plant_config
from piezotrack.errors import ConfigError
from piezotrack.experiments.stages import sine_desired
from piezotrack.twin import PlantConfig, TwinPlant, presets, stability
from piezotrack.twin.config import read_preset_table

REQUIRED = ("reference", "paper", "short_stroke", "long_stroke", "slow_creep")


def test_the_presets_are_listed_reference_first():
    found = presets.names()
    assert found[0] == "reference"
    assert set(REQUIRED) <= set(found)


def test_reference_is_the_default_twin():
    assert presets.load("reference") == PlantConfig()


@pytest.mark.parametrize("name", REQUIRED)
def test_each_preset_names_its_class_and_sources(name):
    entry = presets.info(name)
    assert entry.stage_class and entry.source
    assert entry.path.name == f"{name}.toml"


def test_an_unknown_name_is_refused_with_the_list():
    with pytest.raises(ConfigError) as info:
        presets.load("papr")
    for name in REQUIRED:
        assert name in str(info.value)


def test_a_file_wins_over_a_preset_of_the_same_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "paper").write_text("[sensor]\nnoise_rms_um = 0.2\n")
    assert presets.load("paper").sensor.noise_rms_um == 0.2
    assert load_plant_config(argparse.Namespace(plant="paper")).sensor.noise_rms_um == 0.2


def test_load_plant_config_takes_a_name_and_refuses_an_unknown_one():
    assert load_plant_config(argparse.Namespace(plant="short_stroke")) == presets.load("short_stroke")
    with pytest.raises(ConfigError, match="--plant shortstroke.*short_stroke"):
        load_plant_config(argparse.Namespace(plant="shortstroke"))


def test_a_bad_preset_table_key_is_named(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[preset]\nstage = "x"\n')
    with pytest.raises(ConfigError, match="preset.stage"):
        read_preset_table(bad)


@pytest.mark.parametrize("name", REQUIRED)
def test_each_preset_is_valid_stable_and_its_limits_fit_its_physics(name):
    c = presets.load(name)
    assert stability.spectral_radius(c) < stability.STABLE_RADIUS
    lo, hi = presets.working_range(c)
    assert hi > lo
    # the working range is reachable inside the amplifier's range (static, virgin curve)
    from piezotrack.twin.plant import equilibrium_voltage

    assert equilibrium_voltage(hi, c) < c.amplifier.v_max
    # the declared speed is within what the current-limited amplifier can slew
    from piezotrack.twin.plant import slew_limit_V_per_s

    assert c.limits.velocity_um_s <= slew_limit_V_per_s(c) * c.hysteresis.d_p
    # the paper's fastest sine, scaled to this stroke, is inside the declared limits
    d = presets.scaled_sine(c, 50.0, periods=1)["desired"]
    c.limits.motion.require(d, c.dt, what="scaled 50 rad/s sine")


@pytest.mark.parametrize("name", REQUIRED)
def test_each_presets_pi_loop_tracks_its_scaled_slow_sine(name):
    c = presets.load(name)
    desired = presets.scaled_sine(c, 5.0, periods=1, tail_s=0.0)["desired"]
    plant = TwinPlant(c)
    plant.reset(seed=0)
    run = plant.run(desired)
    lo, hi = presets.working_range(c)
    # settles to within 5 % of the stroke after the first quarter period
    late = slice(len(desired) // 4, None)
    assert np.max(np.abs(run["true"][late] - desired[late])) < 0.05 * (hi - lo)


def test_scaled_sine_on_the_reference_is_the_papers_sine():
    ref = presets.load("reference")
    for w in (5.0, 50.0):
        np.testing.assert_allclose(
            presets.scaled_sine(ref, w, periods=4)["desired"], sine_desired(w, 10_000.0, 4)["desired"], atol=1e-12
        )


def test_scaled_sine_keeps_the_fractions_of_the_stroke():
    c = presets.load("short_stroke")
    d = presets.scaled_sine(c, 5.0, periods=1)["desired"]
    lo, hi = presets.working_range(c)
    assert (lo, hi) == pytest.approx((0.0, 15.0))
    assert d.min() == pytest.approx(lo, abs=1e-6) and d.max() == pytest.approx(hi, abs=1e-6)
    assert d[0] == pytest.approx((lo + hi) / 2)


def test_pyproject_ships_the_preset_files_as_package_data():
    import sys
    from pathlib import Path

    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover
        import tomli as tomllib
    pyproject = Path(__file__).resolve().parents[2] / "pyproject.toml"
    data = tomllib.loads(pyproject.read_text())
    assert "twin/presets/*.toml" in data["tool"]["setuptools"]["package-data"]["piezotrack"]
