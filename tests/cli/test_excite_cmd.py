"""``piezotrack excite`` through :func:`piezotrack.cli.main`, on short trajectories."""

import json

import numpy as np
import pytest

from piezotrack.analysis.metrics import share_at_limits
from piezotrack.cli import main
from piezotrack.io import read_trajectories
from piezotrack.trajectories.coverage import coverage

DURATION = "0.05"  # s: 500 samples at the twin's 10 kHz


def excite(tmp_path, name, *extra):
    out = tmp_path / name
    rc = main(["excite", "--out", str(out), "--duration", DURATION, *extra])
    assert rc == 0
    return out


def header(path):
    with open(path, encoding="utf-8") as handle:
        return handle.readline().strip()


def test_writes_the_documented_columns_and_ids(tmp_path):
    out = excite(tmp_path, "ex.csv", "--count", "3")
    assert header(out) == "trajectory,time_s,reference_um,actual_um,true_um,voltage_V"
    runs = read_trajectories(out)
    assert [tr.name for tr in runs] == ["excite0", "excite1", "excite2"]
    for tr in runs:
        assert tr.rate_hz == pytest.approx(10000.0)
        assert tr.n == 500
        assert tr.t0 == 0.0
        # The twin tracked the reference (a PI loop on a 0-60 um actuator).
        assert np.abs(tr["true"] - tr["reference"]).max() < 5.0


def test_same_seed_same_file_other_seed_other_file(tmp_path):
    a = excite(tmp_path, "a.csv", "--count", "2", "--seed", "5")
    b = excite(tmp_path, "b.csv", "--count", "2", "--seed", "5")
    c = excite(tmp_path, "c.csv", "--count", "2", "--seed", "6")
    assert a.read_bytes() == b.read_bytes()
    assert a.read_bytes() != c.read_bytes()


def test_batches_do_not_change_the_recordings(tmp_path):
    # 9 trajectories are recorded in two batches (8 + 1); the first 3 must
    # equal a run of 3, references and sensor noise alike.
    few = read_trajectories(excite(tmp_path, "few.npz", "--count", "3"))
    many = read_trajectories(excite(tmp_path, "many.npz", "--count", "9"))
    assert len(many) == 9
    for a, b in zip(few, many[:3], strict=True):
        for signal in ("reference", "actual", "true", "voltage"):
            np.testing.assert_array_equal(a[signal], b[signal])


def test_noise_is_not_drawn_from_the_reference_stream(tmp_path):
    # random_nurbs(seed=s) draws trajectory j from SeedSequence(s, spawn_key=(j,)),
    # and so does the twin's sensor noise of run j after reset(s): seeding both
    # with --seed would make the noise a replay of the reference's random draws.
    run = read_trajectories(excite(tmp_path, "ex.npz", "--count", "2", "--seed", "4"))[0]
    noise_um = run["actual"] - run["true"]
    same_stream = np.random.default_rng(np.random.SeedSequence(4, spawn_key=(0,)))
    shared = same_stream.standard_normal(run.n) * 0.05
    assert np.std(noise_um) == pytest.approx(0.05, rel=0.2)
    assert not np.allclose(noise_um, shared, atol=1e-9)


def test_references_only_writes_only_the_references(tmp_path):
    refs = excite(tmp_path, "refs.csv", "--count", "3", "--references-only")
    assert header(refs) == "trajectory,time_s,reference_um"
    recorded = read_trajectories(excite(tmp_path, "rec.csv", "--count", "3"))
    for r, tr in zip(read_trajectories(refs), recorded, strict=True):
        assert set(r.signals) == {"reference"}
        np.testing.assert_array_equal(r["reference"], tr["reference"])


def test_prints_and_saves_the_coverage_of_the_references(tmp_path, capsys):
    out = excite(tmp_path, "ex.csv", "--count", "4", "--references-only")
    printed = capsys.readouterr().out
    refs = [tr["reference"] for tr in read_trajectories(out)]
    cov = coverage(refs, 1e-4)
    saved = json.loads((tmp_path / "ex.csv.coverage.json").read_text())
    for key, value in cov.as_dict().items():
        assert saved[key] == pytest.approx(value, rel=1e-12), key
    assert saved["trajectories"] == 4 and saved["signal"] == "reference_um"
    assert f"{cov.position_min_um:.2f} .. {cov.position_max_um:.2f} µm" in printed
    assert f"max {cov.velocity_max_um_s:.0f} µm/s" in printed
    assert f"99th percentile {cov.velocity_p99_um_s:.0f} µm/s" in printed


def test_faster_velocity_gives_faster_references(tmp_path):
    slow = excite(tmp_path, "slow.csv", "--count", "5", "--references-only", "--velocity", "400")
    fast = excite(tmp_path, "fast.csv", "--count", "5", "--references-only")
    p99 = [coverage([tr["reference"] for tr in read_trajectories(p)], 1e-4).velocity_p99_um_s for p in (slow, fast)]
    assert p99[1] > 2 * p99[0]


def test_runs_at_the_plant_files_rate(tmp_path):
    plant = tmp_path / "slow.toml"
    plant.write_text("[sampling]\nrate_hz = 5000.0\n")
    out = excite(tmp_path, "ex.npz", "--count", "2", "--plant", str(plant))
    for tr in read_trajectories(out):
        assert tr.rate_hz == pytest.approx(5000.0)
        assert tr.n == 250


def test_warns_when_recordings_sit_at_the_voltage_limit(tmp_path, caplog):
    capped = tmp_path / "capped.toml"
    capped.write_text("[amplifier]\nv_max = 40.0\n")  # reaches about 20 um of the 0-60 um references
    with caplog.at_level("WARNING", logger="piezotrack"):
        out = excite(tmp_path, "ex.npz", "--count", "2", "--duration", "0.5", "--plant", str(capped))
    runs = read_trajectories(out)
    shares = [share_at_limits(tr["voltage"], -30.0, 40.0) for tr in runs]
    worst = int(np.argmax(shares))
    assert min(shares) > 0.01
    assert (
        f"2 of 2 recordings had the commanded voltage at the loop's limit (-30 or 40 V) for 1% of their time "
        f"or more (worst: excite{worst}, {100 * shares[worst]:.0f}%)"
    ) in caplog.text
    caplog.clear()
    with caplog.at_level("WARNING", logger="piezotrack"):
        excite(tmp_path, "free.npz", "--count", "2", "--duration", "0.5")
    assert "limit" not in caplog.text


@pytest.mark.parametrize(
    ("plant_text", "args", "expected"),
    [
        (None, ["--out", "{tmp}/ex.txt"], "unsupported file type '.txt'"),
        ("[sampling]\nrat = 1.0\n", ["--out", "{tmp}/ex.csv"], "sampling.rat"),
        ('[controller]\nkind = "open"\n', ["--out", "{tmp}/ex.csv"], "controller.kind"),
        ("[limits]\nvelocity_um_s = 500.0\n", ["--out", "{tmp}/ex.csv"], "limits.velocity_um_s"),
        (None, ["--out", "{tmp}/ex.csv", "--velocity", "9000"], "--velocity 9000"),
    ],
)
def test_bad_settings_exit_2_and_write_nothing(tmp_path, capsys, plant_text, args, expected):
    argv = ["excite", "--duration", DURATION, "--count", "5"]
    argv += [a.format(tmp=tmp_path) for a in args]
    if plant_text is not None:
        (tmp_path / "p.toml").write_text(plant_text)
        argv += ["--plant", str(tmp_path / "p.toml")]
    assert main(argv) == 2
    assert expected in capsys.readouterr().err
    assert not list(tmp_path.glob("ex.*"))


def test_missing_plant_file_names_it(tmp_path, capsys):
    missing = tmp_path / "nope.toml"
    argv = ["excite", "--out", str(tmp_path / "ex.csv"), "--plant", str(missing)]
    assert main(argv) == 2
    assert f"--plant {missing}: no such file" in capsys.readouterr().err


@pytest.mark.parametrize("flag", [["--count", "0"], ["--duration", "-1"], ["--seed", "-3"]])
def test_bad_numbers_are_usage_errors(tmp_path, capsys, flag):
    with pytest.raises(SystemExit) as exit_:
        main(["excite", "--out", str(tmp_path / "ex.csv"), *flag])
    assert exit_.value.code == 2
    assert flag[0] in capsys.readouterr().err
