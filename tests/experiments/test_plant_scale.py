"""The paper's tests on a plant's stroke, and the per-seed figures' table."""

from __future__ import annotations

import numpy as np
import pytest

from piezotrack.errors import ConfigError
from piezotrack.experiments import stages
from piezotrack.experiments.plant_scale import rate_dependent_options, stroke_scale
from piezotrack.experiments.seed_stats import SeedRow, SeedTable, Spread, learned_seeds
from piezotrack.trajectories import families
from piezotrack.twin import presets


def test_the_reference_sine_is_the_papers_bit_for_bit():
    config = presets.load("reference")
    sine = stages.sine_desired(50.0, 1e4, 3, config)["desired"]
    assert np.array_equal(sine, families.sine(3 * 2 * np.pi / 50 + stages.TAIL_S, 1e4, omega_rad_s=50.0))
    assert np.array_equal(sine, stages.sine_desired(50.0, 1e4, 3)["desired"])


@pytest.mark.parametrize("name", presets.names())
def test_every_preset_scales_the_sine_into_its_working_range(name):
    config = presets.load(name)
    scale = stroke_scale(config)
    lo, hi = scale.working_range_um
    sine = stages.sine_desired(15.0, config.sampling.rate_hz, 2, config)["desired"]
    assert sine.min() == pytest.approx(lo, abs=1e-3 * (hi - lo)) and sine.max() == pytest.approx(hi, rel=1e-6)
    assert scale.sine_text() == f"{(lo + hi) / 2:g} + {(hi - lo) / 2:g} sin(w t) µm"
    assert scale.preset == name and scale.comparable == (name in ("reference", "paper"))
    t_lo, t_hi = scale.training_range_um
    assert config.limits.stroke_min_um < t_lo < lo and hi < t_hi < config.limits.stroke_max_um
    text = scale.describe()
    assert (" for orientation only" in text) != scale.comparable


def test_a_custom_plant_is_not_a_like_for_like_target():
    import dataclasses

    config = presets.load("reference")
    custom = dataclasses.replace(config, controller=dataclasses.replace(config.controller, kp_V_per_um=0.2))
    scale = stroke_scale(custom)
    assert scale.preset is None and not scale.comparable and "custom plant" in scale.describe()


def test_rate_dependent_options_are_read_from_the_config():
    assert rate_dependent_options(presets.load("reference")) == []
    paper = " ".join(rate_dependent_options(presets.load("paper")))
    assert "hysteresis.alpha_rate_s_per_V = 7.062e-05 s/V" in paper and "sensor.delay_samples = 5, 0.5 ms" in paper
    assert "current_max_mA" not in paper
    short = rate_dependent_options(presets.load("short_stroke"))
    assert short == ["an amplifier current limit (amplifier.current_max_mA = 100 mA into 1.5 µF: at most 66,667 V/s)"]


def test_seed_table_spreads_and_refuses_missing_seeds():
    rows = tuple(SeedRow("sine 5 rad/s", "Closed-LSTM", "erms_um", s, v) for s, v in ((3, 0.06), (4, 0.02), (5, 0.04)))
    table = SeedTable((3, 4, 5), rows)
    spread = table.spread("sine 5 rad/s", "Closed-LSTM", "erms_um")
    assert (spread.mean, spread.min, spread.max) == (pytest.approx(0.04), 0.02, 0.06)
    assert spread.cell() == "0.0400 (0.0200–0.0600)"
    assert table.value("sine 5 rad/s", "Closed-LSTM", "erms_um", 4) == 0.02
    assert Spread((0,), (0.05,)).cell() == "0.0500" and Spread((0, 1), (0.05, float("nan"))).cell() == "—"
    with pytest.raises(ConfigError, match=r"erms_um of Open-LSTM on 'sine 5 rad/s' for seeds \[\]"):
        table.spread("sine 5 rad/s", "Open-LSTM", "erms_um")
    short = SeedTable((3, 4, 5, 6), rows)
    with pytest.raises(ConfigError, match=r"for seeds \[3, 4, 5\], not for every seed \[3, 4, 5, 6\]"):
        short.spread("sine 5 rad/s", "Closed-LSTM", "erms_um")


def test_learned_seeds():
    assert learned_seeds(7, 3) == (7, 8, 9)
    with pytest.raises(ConfigError, match="--seeds must be a whole number >= 1"):
        learned_seeds(0, 0)
