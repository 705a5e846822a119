"""``identify`` then ``feedforward`` on a lab-like open-loop file, written here from a twin run.

The file is what a lab writes: headerless, ';'-separated, decimal commas, time in ms; at
5 kHz: 3.3 s at rest, a -87 V step whose mechanics ring, then a 1 Hz ±150 V sine. The
first 7 s are identified with read options only; the rest's measured displacement is fed
forward and the voltage compared with the one applied. Plus each open-loop pathology:
a loop of the wrong orientation, a fit that explains nothing, a PI model at 100 Hz.
"""

from __future__ import annotations

import json
import logging
import re

import numpy as np
import pytest

from piezotrack.baselines.identify import load_feedforward
from piezotrack.cli import main
from piezotrack.experiments.lab_logs import (
    OPEN_LOOP_LAB_READ,
    OPEN_LOOP_RATE_HZ,
    open_loop_lab_recording,
    write_open_loop_lab_file,
)
from piezotrack.io import read_trajectories

SPLIT_S = 7.0


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    d = tmp_path_factory.mktemp("lab")
    t, v, y = open_loop_lab_recording()
    k = int(round(SPLIT_S * OPEN_LOOP_RATE_HZ))
    write_open_loop_lab_file(d / "stack.csv", t[:k], v[:k], y[:k])
    write_open_loop_lab_file(d / "rest.csv", t[k:], y[k:])
    return d, v[k:]


@pytest.fixture(scope="module")
def pi_file(lab):
    d, _ = lab
    args = [
        "identify",
        "--data",
        str(d / "stack.csv"),
        "--method",
        "pi",
        "--out",
        str(d / "pi.ptk"),
        "--columns",
        "time_s,voltage_V,actual_um",
        *OPEN_LOOP_LAB_READ,
    ]
    return args


def test_identify_pi_leaves_out_the_rest_and_the_step_and_prints_the_validation(lab, pi_file, capsys):
    d, _ = lab
    assert main(pi_file) == 0
    out = capsys.readouterr().out
    assert "left out 0.00-3.42 s: rest, then a -87 V step with ringing; fitting 3.42-7.00 s" in out
    assert "validation on" in out and "PI inverse" in out and "trivial" in out and "FIR" in out
    table = load_feedforward(d / "pi.ptk").validation
    assert table is not None and table.unit == "V" and table.learned.name == "PI inverse"
    assert table.learned_beats_simple()
    meta = json.loads(json.dumps(load_feedforward(d / "pi.ptk").method.meta_))
    assert meta["validation"]["rows"][0]["name"] == "PI inverse"


def test_identify_keep_transients_fits_them(lab, tmp_path, capsys):
    d, _ = lab
    args = [
        "identify",
        "--data",
        str(d / "stack.csv"),
        "--method",
        "pi",
        "--out",
        str(tmp_path / "k.ptk"),
        "--columns",
        "time_s,voltage_V,actual_um",
        *OPEN_LOOP_LAB_READ,
        "--keep-transients",
    ]
    assert main(args) == 0
    assert "kept 0.00-3.42 s" in capsys.readouterr().out


def test_pi_feedforward_on_the_rest_starts_from_its_cycle_with_a_warning(lab, pi_file, caplog, capsys):
    d, applied = lab
    assert main(pi_file) == 0
    out = d / "volts.csv"
    ff = [
        "feedforward",
        "--model",
        str(d / "pi.ptk"),
        "--desired",
        str(d / "rest.csv"),
        "--out",
        str(out),
        "--columns",
        "time_s,desired_um",
        *OPEN_LOOP_LAB_READ,
    ]
    with caplog.at_level(logging.WARNING):
        assert main(ff) == 0
    assert "starts mid-cycle" in caplog.text
    (run,) = read_trajectories(out)
    error = run["voltage"] - applied
    # measured on the twin (seed 1): 0.42 V rms, 0.77 V at most in the first 0.1 s; issue target 2.0 V
    assert rms(error) < 1.0, rms(error)
    assert np.abs(error[:500]).max() < 3.0
    # from the demagnetised state instead, the first samples miss by tens of volts
    assert main([*ff, "--initial-state", "rest"]) == 0
    (run,) = read_trajectories(out)
    assert np.abs(run["voltage"] - applied)[:500].max() > 10.0


def test_open_lstm_feeds_forward_the_noisy_displacement_with_read_options_only(lab, tmp_path, capsys, caplog):
    """The training low-pass goes over the desired displacement too (one signal path), so its
    sensor noise is neither refused for its speed nor fed to the network; the window is chosen
    on validation among the default ones, and the choice is printed."""
    d, applied = lab
    model = tmp_path / "lstm.ptk"
    args = [
        "identify",
        "--data",
        str(d / "stack.csv"),
        "--method",
        "open-lstm",
        "--out",
        str(model),
        "--columns",
        "time_s,voltage_V,actual_um",
        *OPEN_LOOP_LAB_READ,
        "--epochs",
        "40",
        "--hidden",
        "16",
        "--threads",
        "1",
        "--seed",
        "0",
        "--no-progress",
    ]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "Open-LSTM" in out and "PI inverse" in out and "untrained" in out
    tried = re.search(r"window: (\S+) ms, the lowest validation error of those tried \((.*) rms\)", out)
    assert tried is not None, out
    scores = dict(re.findall(r"(\d+,\d+) ms ([\d.]+) V", tried.group(2)))
    assert set(scores) == {"8,8", "20,20", "40,40"}
    assert float(scores[tried.group(1)]) == min(float(v) for v in scores.values())
    ff = [
        "feedforward",
        "--model",
        str(model),
        "--desired",
        str(d / "rest.csv"),
        "--out",
        str(tmp_path / "v.csv"),
        "--columns",
        "time_s,desired_um",
        *OPEN_LOOP_LAB_READ,
    ]
    with caplog.at_level(logging.WARNING):
        assert main(ff) == 0
    assert "starts mid-cycle" in caplog.text and "own first cycle" in caplog.text
    (run,) = read_trajectories(tmp_path / "v.csv")
    error = run["voltage"] - applied
    # measured (seed 0, 40 epochs, 16 units, the 40 ms window chosen): 1.22 V rms over the whole rest
    # (1.92-2.08 V over seeds 0-1 with the old 8 ms window and 64 units)
    assert np.isfinite(error).all() and rms(error) < 1.5, rms(error)
    assert rms(error[:1000]) < 3.0 and rms(error[-1000:]) < 3.0, (rms(error[:1000]), rms(error[-1000:]))
    # smoothing further still works, and from its rest state with the preview stopped dead (before)
    # the ends are far worse
    assert main([*ff, "--smooth-hz", "20"]) == 0
    (run,) = read_trajectories(tmp_path / "v.csv")
    assert rms(run["voltage"] - applied) < 1.5
    assert main([*ff, "--smooth-hz", "20", "--initial-state", "rest", "--final-state", "rest"]) == 0
    (run,) = read_trajectories(tmp_path / "v.csv")
    before = run["voltage"] - applied
    assert rms(before[:1000]) > 8.0 and rms(before[-1000:]) > 8.0, (rms(before[:1000]), rms(before[-1000:]))


def test_identify_pi_at_100_hz_needs_no_window(tmp_path, capsys):
    t = np.arange(1500) / 100.0
    u = 75 - 75 * np.cos(2 * np.pi * 0.5 * t)
    from piezotrack.baselines.prandtl_ishlinskii import play

    y = play(u, [0.0, 30.0, 60.0]) @ [0.3, 0.1, 0.05] + np.random.default_rng(0).normal(0, 0.02, t.size)
    write_open_loop_lab_file(tmp_path / "slow.csv", t, u, y)
    args = [
        "identify",
        "--data",
        str(tmp_path / "slow.csv"),
        "--method",
        "pi",
        "--out",
        str(tmp_path / "s.ptk"),
        "--columns",
        "time_s,voltage_V,actual_um",
        *OPEN_LOOP_LAB_READ,
    ]
    assert main(args) == 0, capsys.readouterr().err
    assert "window" not in capsys.readouterr().err


def sine_loop(tmp_path, name: str, y_of):
    t = np.arange(8000) / 2000.0
    u = 75 - 75 * np.cos(2 * np.pi * t)
    from piezotrack.baselines.prandtl_ishlinskii import play

    y = y_of(u, play(u, [0.0, 30.0, 60.0]) @ [0.3, 0.1, 0.05])
    write_open_loop_lab_file(tmp_path / name, t, u, y)
    return [
        "identify",
        "--data",
        str(tmp_path / name),
        "--method",
        "pi",
        "--out",
        str(tmp_path / "o.ptk"),
        "--columns",
        "time_s,voltage_V,actual_um",
        *OPEN_LOOP_LAB_READ,
    ]


def test_identify_refuses_a_loop_of_the_wrong_orientation(tmp_path, capsys):
    args = sine_loop(tmp_path, "swapped.csv", lambda u, y: y[::-1].copy())  # output leading input
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "clockwise" in err and "swapped columns" in err and "--accept-orientation" in err
    assert not (tmp_path / "o.ptk").exists()
    code = main([*args, "--accept-orientation"])
    captured = capsys.readouterr()
    # accepted, it is fitted with the warning, or found to explain nothing
    assert (code == 0 and "accepted" in captured.out) or (code == 2 and "explains nothing" in captured.err)


def test_identify_refuses_a_fit_that_explains_nothing(tmp_path, capsys):
    rng = np.random.default_rng(1)
    args = sine_loop(tmp_path, "noise.csv", lambda u, y: rng.normal(0.0, 5.0, u.size))
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "explains nothing" in err and "rms" in err and "columns" in err


def test_feedforward_warns_when_the_model_did_not_beat_a_simple_inverse(lab, tmp_path, capsys, caplog):
    d, _ = lab
    model = tmp_path / "lin.ptk"
    args = [
        "identify",
        "--data",
        str(d / "stack.csv"),
        "--method",
        "linear",
        "--out",
        str(model),
        "--columns",
        "time_s,voltage_V,actual_um",
        *OPEN_LOOP_LAB_READ,
        "--threads",
        "1",
        "--no-progress",
    ]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "consider --method pi" in out  # the twin is PI-like: its inverse wins
    table = load_feedforward(model).validation
    ff = [
        "feedforward",
        "--model",
        str(model),
        "--desired",
        str(d / "rest.csv"),
        "--out",
        str(tmp_path / "v.csv"),
        "--columns",
        "time_s,desired_um",
        *OPEN_LOOP_LAB_READ,
        "--smooth-hz",
        "20",
    ]
    with caplog.at_level(logging.WARNING):
        assert main(ff) == 0
    assert ("does NOT beat" in caplog.text) == (not table.learned_beats_simple())


def test_validate_refuses_a_recording_at_another_rate_than_the_network_was_identified_at(lab, tmp_path, capsys):
    d, _ = lab
    model = tmp_path / "lin.ptk"
    assert (
        main(
            [
                "identify",
                "--data",
                str(d / "stack.csv"),
                "--method",
                "linear",
                "--out",
                str(model),
                "--columns",
                "time_s,voltage_V,actual_um",
                *OPEN_LOOP_LAB_READ,
                "--no-progress",
            ]
        )
        == 0
    )
    capsys.readouterr()
    read = ["--columns", "time_s,voltage_V,actual_um", *OPEN_LOOP_LAB_READ]
    assert main(["validate", "--model", str(model), "--data", str(d / "stack.csv"), *read]) == 0
    assert "model (" in capsys.readouterr().out
    # the same recording resampled to half the rate: the network would run at a rate it never saw
    assert main(["validate", "--model", str(model), "--data", str(d / "stack.csv"), *read, "--resample", "2500"]) == 2
    assert "Hz" in capsys.readouterr().err
