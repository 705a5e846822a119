from piezotrack.cli import main
from piezotrack.experiments.features_compare import compare_features, write_features_report


def test_three_feature_sets_are_compared_and_reported(tmp_path):
    result = compare_features(count=3, duration_s=1.0, epochs=1, tests=1, progress=False)
    assert list(result.errors) == ["pos", "pos+vel", "pos+vel+acc"]
    for e in result.errors.values():
        assert 0 < e.epsrms_um <= e.epsmax_um
    report = write_features_report(result, tmp_path)
    text = report.read_text()
    assert "| pos+vel |" in text and "0.0565" in text  # measured row and the paper's beside it
    assert (tmp_path / "modelling_error.png").stat().st_size > 1000


def test_cli_features_compare(tmp_path, capsys):
    assert main(["features-compare", "--out", str(tmp_path), "--count", "3", "--duration", "1",
                 "--epochs", "1", "--no-progress"]) == 0
    assert "pos+vel+acc" in capsys.readouterr().out
    assert (tmp_path / "features.md").exists()
