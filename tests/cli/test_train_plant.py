"""``piezotrack train --plant``: the model's stroke stays inside the plant's declared stroke (issue 13:
on long_stroke the data's range +-10 % let a compensated sine pass the stage's 130 µm)."""

import argparse

import numpy as np
import pytest

from piezotrack.cli.options import plant_argument
from piezotrack.cli.train_cmd import _stroke
from piezotrack.errors import ConfigError
from piezotrack.trajectory import Trajectory


def _recordings(lo, hi):
    ref = np.linspace(lo, hi, 50)
    return [Trajectory(1e-4, {"reference": ref, "actual": ref})]


def _args(plant=None, stroke=None):
    return argparse.Namespace(plant=None if plant is None else plant_argument(plant), stroke=stroke)


def test_without_plant_the_recorded_references_set_the_stroke_with_no_margin():
    # None: ClosedLSTM takes the recorded references' range (issue 23: a margin could reach past the stage)
    assert _stroke(_args(), _recordings(-4.0, 124.0)) is None
    assert _stroke(_args(stroke=(0.0, 50.0)), _recordings(-4.0, 124.0)) == (0.0, 50.0)


def test_with_plant_the_stroke_is_the_plants_declared_stroke():
    assert _stroke(_args("long_stroke"), _recordings(-4.0, 124.0)) == pytest.approx((-10.0, 130.0))
    assert _stroke(_args("long_stroke"), _recordings(20.0, 70.0)) == pytest.approx((-10.0, 130.0))


def test_a_stroke_given_outside_the_plants_is_refused_naming_both():
    with pytest.raises(ConfigError, match=r"--stroke -20,60 µm .*\[-10, 130\] µm"):
        _stroke(_args("long_stroke", (-20.0, 60.0)), _recordings(0.0, 50.0))


def test_train_help_names_plant(capsys):
    from piezotrack.cli import main

    with pytest.raises(SystemExit):
        main(["train", "--help"])
    assert "--plant" in capsys.readouterr().out
