"""Fig. 13 on tiny data: all three networks train on the same recordings and are compared."""

from __future__ import annotations

import math

import numpy as np
import pytest

from piezotrack.errors import DataError
from piezotrack.experiments.figures import save_figure
from piezotrack.experiments.networks_compare import (
    NETWORK_LABELS,
    PAPER_FIG13,
    compare_networks,
    evaluate_modelling,
    modelling_figure,
    networks_markdown,
)
from piezotrack.learn.features import FeatureSpec
from piezotrack.trajectory import Trajectory


@pytest.fixture(scope="module")
def tiny_comparison():
    return compare_networks(
        count=4,
        duration_s=0.8,
        tests=2,
        epochs=2,
        hidden=6,
        seed=2,
        features=FeatureSpec("pos+vel", 3, 3, 10),
        seq_len=50,
        threads=1,
        progress=False,
    )


def test_all_three_networks_have_modelling_errors(tiny_comparison):
    result = tiny_comparison
    assert list(result.errors) == ["narx", "gru", "lstm"]
    for name, e in result.errors.items():
        assert math.isfinite(e.epsmax_um) and math.isfinite(e.epsrms_um) and e.epsrms_um > 0
        assert result.traces[name].shape == result.reference.shape
        assert result.train_s[name] > 0
    assert result.settings["count"] == 4 and result.dt == pytest.approx(1e-3)
    assert len({e.epsrms_um for e in result.errors.values()}) == 3  # three different models, not one copied


def test_table_stands_beside_the_paper(tiny_comparison):
    table = networks_markdown(tiny_comparison)
    for name, label in NETWORK_LABELS.items():
        row = next(line for line in table.splitlines() if line.startswith(f"| {label} |"))
        assert f"| {PAPER_FIG13[name][0]:g} | {PAPER_FIG13[name][1]:g} |" in row


def test_figure_is_written(tiny_comparison, tmp_path):
    path = save_figure(modelling_figure(tiny_comparison), tmp_path / "fig13.png")
    assert path.stat().st_size > 10_000


def test_evaluation_needs_tests_and_models():
    with pytest.raises(DataError, match="no test recordings"):
        evaluate_modelling({}, [])
    test = Trajectory(1e-4, {"reference": np.zeros(100), "actual": np.zeros(100)})
    with pytest.raises(DataError, match="no estimators"):
        evaluate_modelling({}, [test])
