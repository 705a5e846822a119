"""A 100 Hz position-servo log as a lab writes it, through the CLI with read options only (issue 23).

The logs are made here from twin runs and written as the servo's software
exports them: headerless, tab-separated, time in ms, positions in mm,
columns target, demand, actual, speed and current, the actual position
quantised to 0.1 µm. The loop is logged at 100 Hz (the twin's 10 kHz loop
given a reference held for 10 ms, sampled at the end of each hold), and
its amplifier's current limit makes it run at a speed limit after each
square-wave step: saturated, where its inverse is not unique. Three
square-wave logs and two sine sweeps; one sweep is held out, either way.
"""

import json

import numpy as np
import pytest

from piezotrack.cli import main
from piezotrack.experiments.lab_logs import (
    SERVO_LOG_COLUMNS,
    SERVO_LOG_READ,
    logged_run,
    saturating_config,
    sine_sweep,
    square_wave,
    write_servo_log,
)
from piezotrack.io import read_trajectories
from piezotrack.learn.simple_inverses import fit_fir_inverse
from piezotrack.twin import TwinPlant

LOG_HZ = 100
COLUMNS = ",".join(SERVO_LOG_COLUMNS)
READ = ["--columns", COLUMNS, "--ignore", "target,speed,current", "--delimiter", "tab"]
OPTIONS = SERVO_LOG_READ

LOGS = {
    "sq1": square_wave(2.0, 10, 50, 12, LOG_HZ),
    "sq2": square_wave(1.0, 20, 40, 12, LOG_HZ),
    "sq3": square_wave(3.0, 5, 55, 12, LOG_HZ),
    "sweepA": sine_sweep(0.2, 4.0, 10, 50, 30, LOG_HZ),
    "sweepB": sine_sweep(0.3, 3.0, 15, 45, 30, LOG_HZ),
}


@pytest.fixture(scope="module")
def servo_logs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("servo")
    plant = TwinPlant(saturating_config())
    for seed, (name, ref_log) in enumerate(LOGS.items()):
        write_servo_log(folder / f"{name}.tsv", logged_run(plant, ref_log, LOG_HZ, seed=seed, quantum_um=0.1))
    return folder


def _read(path):
    (rec,) = read_trajectories(path, options=OPTIONS)
    return rec


def _unsaturated(rec, speed_limit):
    """Where the inverse is unique: below 90 % of the speed limit, within 5 µm of the reference, ±5 samples."""
    speed = np.abs(np.gradient(rec["actual"], rec.dt))
    bad = (speed >= 0.9 * speed_limit) | (np.abs(rec["reference"] - rec["actual"]) > 5.0)
    bad = np.convolve(bad.astype(float), np.ones(11), mode="same") > 0
    return ~bad


def _second_difference_rms(x):
    return float(np.sqrt(np.mean(np.diff(x, 2) ** 2)))


@pytest.mark.parametrize("held_out, trained_sweep", [("sweepB", "sweepA"), ("sweepA", "sweepB")])
def test_a_held_out_servo_log_through_the_cli(servo_logs, tmp_path, capsys, held_out, trained_sweep):
    train_files = [str(servo_logs / f"{n}.tsv") for n in ("sq1", "sq2", "sq3", trained_sweep)]
    model = tmp_path / "servo.ptk"
    assert main(["train", "--data", *train_files, "--out", str(model), "--no-progress", *READ]) == 0
    out = capsys.readouterr().out
    # the data's pathologies are found and said
    assert "at 100 Hz" in out
    assert "quantised in steps of 0.1" in out
    assert "samples out of training: saturated" in out
    assert "envelope and the slew limit come from the actual motion" in out
    assert "validation on" in out and "trivial" in out and "linear" in out
    # the slew limit is the loop's real speed, not the square waves' infinite one
    from piezotrack.learn.model_file import load_model

    fitted = load_model(model)
    speed_limit = max(float(np.max(np.abs(np.diff(_read(f)["actual"])))) * LOG_HZ for f in train_files)
    assert fitted.rate_limit_um_s <= 1.01 * speed_limit
    assert fitted.envelope.velocity_um_s <= 1.01 * speed_limit

    # validate on the held-out sweep: the inverse applied to its recorded actual position
    report = tmp_path / "validation"
    held = str(servo_logs / f"{held_out}.tsv")
    assert main(["validate", "--model", str(model), "--data", held, "--out", str(report), *READ]) == 0
    table = json.loads((report / "validation.json").read_text())
    assert table["unit"] == "um" and (report / "validation.png").stat().st_size > 0
    rec = _read(held)

    # the measure: where the loop is not saturated, the model against the simple inverses fitted on
    # the training files (all samples, and the unsaturated ones), at most their best plus 5 % of the
    # reference's rms
    train_recs = [_read(f) for f in train_files]
    keep = _unsaturated(rec, speed_limit)
    masks = [_unsaturated(r, speed_limit) for r in train_recs]
    firs = [
        fit_fir_inverse(
            [r["actual"] for r in train_recs], [r["reference"] for r in train_recs], past=4, future=4, masks=m
        )
        for m in (None, masks)
    ]
    ref = rec["reference"]

    def err(pred):
        return float(np.sqrt(np.mean((pred - ref)[keep] ** 2)))

    simple = min([err(rec["actual"])] + [err(f.predict(rec["actual"])) for f in firs])
    desired = tmp_path / "desired.csv"
    compensated = tmp_path / "compensated.csv"
    desired_read = [
        "--columns",
        COLUMNS.replace("actual_mm", "desired_mm"),
        "--ignore",
        "target,speed,current,reference_mm",
        "--delimiter",
        "tab",
    ]
    assert main(["compensate", "--model", str(model), "--desired", held, "--out", str(compensated), *desired_read]) == 0
    (out_rec,) = read_trajectories(compensated)
    model_err = err(out_rec["reference"])
    ref_rms = float(np.sqrt(np.mean((ref - ref.mean()) ** 2)))
    print(f"{held_out}: model {model_err:.4f} um, best simple {simple:.4f} um, reference rms {ref_rms:.2f} um")
    assert model_err <= simple + 0.05 * ref_rms
    # the compensated reference does not chatter
    assert _second_difference_rms(out_rec["reference"]) <= 3.0 * _second_difference_rms(ref)
    assert not desired.exists()
    # written back in the lab's units and layout, it holds the same reference, and reads back unchanged
    lab = tmp_path / "for_the_rig.csv"
    assert (
        main(
            [
                "compensate",
                "--model",
                str(model),
                "--desired",
                held,
                "--out",
                str(lab),
                *desired_read,
                "--write-units",
                "reference=mm,desired=mm",
                "--write-time-unit",
                "ms",
                "--write-delimiter",
                ";",
                "--write-decimal",
                ",",
            ]
        )
        == 0
    )
    first = lab.read_text().splitlines()[:2]
    assert first[0] == "time_ms;desired_mm;reference_mm" and "," in first[1] and "." not in first[1]
    (back,) = read_trajectories(lab)
    np.testing.assert_allclose(back["reference"], out_rec["reference"], rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(back.time, out_rec.time, atol=1e-9)
