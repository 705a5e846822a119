import numpy as np
import pytest

from piezotrack.cli import main
from piezotrack.experiments.features_compare import compare_features, write_features_report


def test_three_feature_sets_are_compared_and_reported(tmp_path):
    result = compare_features(count=3, duration_s=1.0, epochs=1, tests=1, progress=False)
    assert list(result.errors) == ["pos", "pos+vel", "pos+vel+acc"]
    skip = int(round(0.1 / result.dt))  # one test: its errors are those of the first test's trace
    for name, e in result.errors.items():
        gap = result.traces[name][skip:] - result.reference[skip:]
        assert e.epsrms_um == pytest.approx(np.sqrt(np.mean(gap**2)), rel=1e-9)
        assert e.epsmax_um == pytest.approx(np.max(np.abs(gap)), rel=1e-9)
    assert len({e.epsrms_um for e in result.errors.values()}) == 3  # three different models
    report = write_features_report(result, tmp_path)
    text = report.read_text()
    row = next(line for line in text.splitlines() if line.startswith("| pos+vel |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert float(cells[2]) == pytest.approx(result.errors["pos+vel"].epsrms_um, abs=1e-4)
    assert cells[4:] == ["0.2557", "0.0565", "0.18"]  # the paper's Table 2 row beside the measured one
    assert (tmp_path / "modelling_error.png").stat().st_size > 1000


def test_cli_features_compare(tmp_path, capsys):
    assert (
        main(
            [
                "features-compare",
                "--out",
                str(tmp_path),
                "--count",
                "3",
                "--duration",
                "1",
                "--epochs",
                "1",
                "--no-progress",
            ]
        )
        == 0
    )
    assert "pos+vel+acc" in capsys.readouterr().out
    assert (tmp_path / "features.md").exists()
