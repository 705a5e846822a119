"""The twin's configuration: TOML round trip, unknown keys, impossible values, types."""

import dataclasses
import re
import sys

import pytest

from piezotrack.errors import ConfigError
from piezotrack.twin.config import PlantConfig, from_dict, load_config, show, validate

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


@pytest.fixture
def write_toml(tmp_path):
    def write(text, name="plant.toml"):
        path = tmp_path / name
        path.write_text(text, encoding="utf-8")
        return path

    return write


def _all_keys(config):
    for sec in dataclasses.fields(config):
        section = getattr(config, sec.name)
        for f in dataclasses.fields(section):
            yield sec.name, f


# --------------------------------------------------------------------------- show / round trip


def test_show_is_valid_toml_that_round_trips_the_default():
    config = PlantConfig()
    data = tomllib.loads(show(config))
    assert from_dict(data) == config
    # complete: every key of every section is there
    assert {(s, f.name) for s, f in _all_keys(config)} == {(s, k) for s, table in data.items() for k in table}


def test_show_round_trips_a_changed_config():
    config = PlantConfig().replace(
        sampling={"rate_hz": 20_000.0, "substeps": 4},
        hysteresis={"gamma": -0.004, "beta": 0.02},
        friction={"sigma1_Ns_per_um": 1.5e-5, "fc_N": 30.0, "fs_N": 40.0},
        controller={"kind": "open", "ti_s": 2.5e-4},
    )
    assert from_dict(tomllib.loads(show(config))) == config


def test_show_names_every_unit():
    text = show(PlantConfig())
    for section, f in _all_keys(PlantConfig()):
        unit = f.metadata.get("unit")
        if unit:
            line = next(ln for ln in text.splitlines() if re.match(rf"{f.name}\s*=", ln))
            assert f"[{unit}]" in line, (section, f.name)
    assert "derived: mass" in text


def test_load_config_overrides_a_subset(write_toml):
    path = write_toml("[controller]\nkp_V_per_um = 0.2\n\n[sensor]\nnoise_rms_um = 0\n")
    config = load_config(path)
    assert config.controller.kp_V_per_um == 0.2
    assert config.sensor.noise_rms_um == 0.0 and isinstance(config.sensor.noise_rms_um, float)
    assert config.hysteresis == PlantConfig().hysteresis
    assert load_config(None) == PlantConfig()


# --------------------------------------------------------------------------- unknown names


def test_unknown_section_is_named(write_toml):
    with pytest.raises(ConfigError, match=r"unknown section \[sensors\].*known sections"):
        load_config(write_toml("[sensors]\nnoise_rms_um = 0.1\n"))


def test_unknown_key_is_named_with_the_known_ones(write_toml):
    path = write_toml("[sampling]\nrate = 5000.0\n")
    with pytest.raises(ConfigError) as err:
        load_config(path)
    message = str(err.value)
    assert "sampling.rate" in message and str(path) in message and "rate_hz" in message


def test_invalid_toml_names_the_file(write_toml):
    path = write_toml("[sampling\nrate_hz = 1\n")
    with pytest.raises(ConfigError, match=re.escape(str(path))):
        load_config(path)


# --------------------------------------------------------------------------- impossible values


@pytest.mark.parametrize(
    ("overrides", "key"),
    [
        ({"mechanics": {"stiffness_N_per_um": -35.0}}, "mechanics.stiffness_N_per_um"),
        ({"mechanics": {"damping_ratio": -0.1}}, "mechanics.damping_ratio"),
        ({"hysteresis": {"beta": 0.003, "gamma": 0.003}}, "hysteresis.beta"),
        ({"hysteresis": {"beta": 0.002, "gamma": -0.003}}, "hysteresis.beta"),
        ({"hysteresis": {"alpha": 1.0}}, "hysteresis.alpha"),
        ({"creep": {"a1": 0.6, "a2": 0.5}}, "creep.a1"),
        ({"friction": {"fs_N": 1.0}}, "friction.fs_N"),
        ({"amplifier": {"v_max": -40.0}}, "amplifier.v_max"),
        ({"controller": {"kind": "pid"}}, "controller.kind"),
        ({"limits": {"stroke_max_um": -10.0}}, "limits.stroke_max_um"),
        ({"sampling": {"substeps": 0}}, "sampling.substeps"),
    ],
)
def test_impossible_values_name_the_key(overrides, key):
    with pytest.raises(ConfigError, match=re.escape(key)):
        from_dict(overrides)


def test_loop_rate_too_slow_for_the_plant():
    with pytest.raises(ConfigError) as err:
        from_dict({"sampling": {"substeps": 1}})  # 10 kHz integration, 3 kHz amplifier
    message = str(err.value)
    assert message.startswith("sampling.rate_hz") and "substeps" in message
    assert "30000" in message  # says what would be enough
    from_dict({"sampling": {"substeps": 3}})  # 30 kHz is enough


def test_loop_rate_below_twice_the_feedback_corner():
    with pytest.raises(ConfigError, match=r"sampling\.rate_hz.*twice the feedback filter"):
        from_dict({"sampling": {"rate_hz": 1500.0, "substeps": 100}})


def test_replace_validates():
    with pytest.raises(ConfigError, match="mechanics.resonance_hz"):
        PlantConfig().replace(mechanics={"resonance_hz": 0.0})


def test_validate_accepts_the_default():
    validate(PlantConfig())


# --------------------------------------------------------------------------- types


@pytest.mark.parametrize(
    ("overrides", "pattern"),
    [
        ({"sampling": {"rate_hz": "fast"}}, r"sampling\.rate_hz must be a number"),
        ({"sampling": {"rate_hz": True}}, r"sampling\.rate_hz must be a number"),
        ({"sampling": {"substeps": 2.5}}, r"sampling\.substeps must be a whole number"),
        ({"sampling": {"substeps": True}}, r"sampling\.substeps must be a whole number"),
        ({"controller": {"kind": 1}}, r"controller\.kind must be a string"),
        ({"creep": {"tau1_s": [0.1]}}, r"creep\.tau1_s must be a number"),
        ({"sensor": 0.05}, r"\[sensor\] must be a table"),
    ],
)
def test_wrong_types_name_the_key(overrides, pattern):
    with pytest.raises(ConfigError, match=pattern):
        from_dict(overrides)


def test_wrong_type_in_a_file_names_the_file(write_toml):
    path = write_toml('[mechanics]\nstiffness_N_per_um = "35"\n')
    with pytest.raises(ConfigError, match=r"mechanics\.stiffness_N_per_um in .*plant\.toml"):
        load_config(path)


def test_config_errors_are_value_errors():
    with pytest.raises(ValueError):
        from_dict({"nope": {}})


@pytest.mark.parametrize(
    "old, new", [("velocity_max_um_per_s", "velocity_um_s"), ("acceleration_max_um_per_s2", "acceleration_um_s2")]
)
def test_a_renamed_limits_key_names_its_new_name_and_the_file(write_toml, old, new):
    path = write_toml(f"[limits]\n{old} = 800.0\n")
    with pytest.raises(
        ConfigError,
        match=rf"limits\.{old} in .*\.toml was renamed limits\.{new}.*"
        rf"write {new} = 800\.0 in \[limits\]",
    ):
        load_config(path)


def test_the_limits_section_is_the_range_of_motion_under_its_names(write_toml):
    config = load_config(write_toml("[limits]\nvelocity_um_s = 800.0\nacceleration_um_s2 = 2e5\n"))
    assert config.limits.motion.velocity_um_s == 800.0
    assert config.limits.motion.acceleration_um_s2 == 2e5
    assert config.limits.motion.stroke_um == (-5.0, 65.0)
    assert "velocity_um_s = 800.0" in show(config)
