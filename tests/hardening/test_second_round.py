"""Issue 24, "Hardening, second round": each defect ends in a correct result or a one-line refusal.

Defect 1 (speed guards) has its own property tests (test_speed_guards_properties.py);
the readers' defects are the reader tests'. Everything here builds its data in tmp_path.
"""

from __future__ import annotations

import dataclasses
import sys

import numpy as np
import pytest

from piezotrack import cli
from piezotrack.cli.paths import NAME_MAX, check_inputs, check_output
from piezotrack.deploy.c_export import generate_c
from piezotrack.errors import ConfigError, DataError, PathError, shown
from piezotrack.io import read_trajectories, write_trajectories
from piezotrack.io.atomic import _temp_stem, atomic_write_text
from piezotrack.learn.defaults import default_stroke
from piezotrack.learn.features import FeatureSpec
from piezotrack.learn.model import Envelope, InverseModel
from piezotrack.learn.model_file import save_model
from piezotrack.learn.networks import build_network
from piezotrack.plant import PlantLimits, check_true_position
from piezotrack.sweep.spec import MAX_TRIALS, parse_spec
from piezotrack.trajectory import Trajectory
from piezotrack.twin import PlantConfig, stability
from piezotrack.twin.config import from_dict

DT = 1e-4


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    errors = [line for line in err if ": error: " in line]
    assert errors, err
    assert "Traceback" not in "\n".join(err)
    return errors[-1]


@pytest.fixture(scope="module")
def tiny_model() -> InverseModel:
    """An untrained network with its weights at zero: it passes the desired trajectory through, calmly."""
    import torch

    spec = FeatureSpec().validate()
    net = build_network("lstm", spec.n_inputs, hidden=4, layers=1, dropout=0.0, skip=True, seed=0).eval()
    with torch.no_grad():
        for parameter in net.parameters():
            parameter.zero_()
    return InverseModel(net, spec, DT, (-5.0, 65.0), 3000.0, Envelope((-2.0, 62.0), 2000.0, 3e5))


@pytest.fixture()
def model_file(tmp_path, tiny_model):
    path = tmp_path / "m.ptk"
    save_model(path, tiny_model)
    return path


# --------------------------------------------------------------------------- 2: PI-SMC limit cycle


def test_a_switching_gain_that_limit_cycles_is_refused_naming_the_key_and_a_safe_range():
    with pytest.raises(ConfigError) as info:
        from_dict({"controller": {"kind": "pismc", "smc_gain_V": 100.0}})
    text = str(info.value)
    assert text.startswith("controller.smc_gain_V:") and "limit-cycle" in text
    assert "below about" in text and "\n" not in text


def test_gentle_switching_gains_pass_the_check():
    for gains in ({}, {"smc_gain_V": 5.0, "smc_boundary_um": 20.0, "smc_lambda_per_s": 3000.0}):
        config = from_dict({"controller": {"kind": "pismc", **gains}})
        assert stability.switching_chatter_um(config) <= stability.chatter_limit_um(config)
    assert stability.switching_chatter_um(PlantConfig()) == 0.0  # a PI loop has no switching law


def test_a_run_far_outside_the_stroke_is_refused():
    limits = PlantLimits(stroke_um=(0.0, 60.0))
    good = Trajectory(DT, {"reference": np.full(50, 30.0), "true": np.linspace(-5.0, 70.0, 50)})
    check_true_position(good, limits)  # an overshoot of a few um is a measurement
    bad = Trajectory(DT, {"reference": np.full(50, 30.0), "true": np.linspace(-186.0, 247.0, 50)})
    with pytest.raises(DataError, match=r"true position reached 247 µm at t = 0.0049 s .*nothing is written"):
        check_true_position(bad, limits, "run 0")


def test_simulate_writes_nothing_when_the_loop_runs_away(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(stability, "switching_chatter_um", lambda c: 0.0)  # as if the check had missed it
    plant = tmp_path / "smc.toml"
    plant.write_text("[controller]\nkind = 'pismc'\nsmc_gain_V = 100\n")
    t = np.arange(10000) * DT
    ref = tmp_path / "sine.csv"
    write_trajectories(
        ref, [Trajectory(DT, {"reference": 30 + 20 * np.sin(2 * np.pi * 2 * t)}, name="s")], signals=["reference"]
    )
    out = tmp_path / "run.csv"
    assert cli.main(["simulate", "--reference", str(ref), "--out", str(out), "--plant", str(plant)]) == 2
    assert "outside the plant's stroke" in _one_error_line(capsys)
    assert not out.exists()


# --------------------------------------------------------------------------- 3: outputs that are inputs, long names


def test_export_onnx_refuses_to_overwrite_its_model(model_file, capsys):
    before = model_file.read_bytes()
    onnx_model = model_file.with_suffix(".onnx")
    onnx_model.write_bytes(before)
    code = cli.main(["export", "--model", str(onnx_model), "--format", "onnx", "--out", str(onnx_model)])
    assert code == 2 and "is also an input" in _one_error_line(capsys)
    assert onnx_model.read_bytes() == before


def test_export_c_refuses_to_write_over_its_model(tmp_path, model_file, capsys):
    inside = tmp_path / "pzcomp.h"
    inside.write_bytes(model_file.read_bytes())
    code = cli.main(["export", "--model", str(inside), "--format", "c", "--out", str(tmp_path)])
    assert code == 2 and "writes pzcomp.h there, which is also an input" in _one_error_line(capsys)
    assert inside.read_bytes() == model_file.read_bytes()


@pytest.mark.parametrize("command", ["feasibility", "reproduce"])
def test_a_report_folder_holding_the_plant_file_is_refused_before_any_work(tmp_path, command, capsys):
    plant = tmp_path / "plant.toml"
    text = "# my stage, measured 2026-01-05\n[controller]\nkp_V_per_um = 0.2  # tuned by hand\n"
    plant.write_text(text)
    assert cli.main([command, "--out", str(tmp_path), "--plant", str(plant)]) == 2
    assert "writes plant.toml there, which is also an input" in _one_error_line(capsys)
    assert plant.read_text() == text


def test_a_long_legal_output_name_is_written(tmp_path):
    target = tmp_path / ("r" * (NAME_MAX - 4) + ".csv")  # 255 bytes: legal, its temp name is not
    atomic_write_text(target, "x")
    assert target.read_text() == "x"
    assert [p.name for p in tmp_path.iterdir()] == [target.name]  # no temporary file left
    assert len(f".{_temp_stem(target.name)}.XXXXXXXX.tmp".encode()) <= NAME_MAX


def test_simulate_with_a_250_character_out_name_writes_it(tmp_path):
    ref = tmp_path / "ref.csv"
    write_trajectories(ref, [Trajectory(DT, {"reference": np.full(200, 30.0)}, name="r")], signals=["reference"])
    out = tmp_path / ("s" * 246 + ".csv")
    assert cli.main(["simulate", "--reference", str(ref), "--out", str(out)]) == 0
    assert read_trajectories(out)[0].n == 200


def test_excite_writes_an_out_whose_side_file_temp_name_was_too_long(tmp_path):
    out = tmp_path / ("e" * 233 + ".csv")  # 237 characters: OUT.coverage.json is 251, its temp name was 265
    assert cli.main(["excite", "--out", str(out), "--count", "2", "--duration", "0.5", "--references-only"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == [out.name, out.name + ".coverage.json"]


def test_excite_refuses_an_out_whose_side_file_name_is_too_long_before_writing(tmp_path, capsys):
    out = tmp_path / ("e" * 241 + ".csv")  # 245 characters: OUT.coverage.json would be 259
    assert cli.main(["excite", "--out", str(out), "--count", "2", "--duration", "0.5"]) == 2
    line = _one_error_line(capsys)
    assert "side file" in line and ".coverage.json" in line and "at most 241 bytes" in line
    assert list(tmp_path.iterdir()) == []


def test_a_name_past_name_max_is_refused_up_front(tmp_path):
    with pytest.raises(PathError, match=r"256 bytes, longer than the 255"):
        check_output(tmp_path / ("x" * 252 + ".csv"))


# --------------------------------------------------------------------------- 4, 5, 6: sweep grid, bench, export extra


def test_a_huge_sweep_grid_is_refused_from_its_axis_lengths():
    grid = {f"k{i}": list(range(10)) for i in range(7)}  # 1e7 combinations, never expanded
    data = {
        "plants": ["reference"],
        "seeds": [0],
        "methods": [{"name": "pid", "grid": grid}],
        "trajectories": {"sines": [5.0]},
    }
    with pytest.raises(ConfigError, match=rf"10,000,000 trials, more than the {MAX_TRIALS:,}"):
        parse_spec(data)


@pytest.mark.parametrize("steps", ["99999999999", "1", "-5", "many"])
def test_bench_steps_are_bounded_by_the_parser(steps, capsys):
    with pytest.raises(SystemExit) as info:
        cli.main(["bench", "--random-network", "lstm", "--steps", steps])
    assert info.value.code == 2
    assert "--steps" in capsys.readouterr().err


def test_export_onnx_without_the_extra_names_it(model_file, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "onnx", None)  # import onnx now raises ImportError
    out = model_file.with_name("m.onnx")
    assert cli.main(["export", "--model", str(model_file), "--format", "onnx", "--out", str(out)]) == 2
    assert 'pip install "piezotrack[export]"' in _one_error_line(capsys)
    assert not out.exists()


# --------------------------------------------------------------------------- 7, 8, 9, 10, 11, 12


def test_compensate_names_the_trajectory_that_leaves_the_envelope(tmp_path, model_file, capsys):
    t = np.arange(2000) * DT
    desired = tmp_path / "d.csv"
    write_trajectories(
        desired,
        [
            Trajectory(DT, {"desired": 30 + 5 * np.sin(2 * np.pi * 5 * t)}, name="calm"),
            Trajectory(DT, {"desired": 30 + 25 * np.sin(2 * np.pi * 40 * t)}, name="wild"),
        ],
        signals=["desired"],
    )
    code = cli.main(
        ["compensate", "--model", str(model_file), "--desired", str(desired), "--out", str(tmp_path / "o.csv")]
    )
    assert code == 2 and "trajectory 'wild'" in _one_error_line(capsys)


def test_references_that_do_not_move_say_so():
    with pytest.raises(DataError, match=r"do not move: every sample is 30 µm"):
        default_stroke([np.full(100, 30.0), np.full(50, 30.0)])


def test_a_huge_value_in_a_plant_file_gives_a_short_message():
    with pytest.raises(ConfigError) as info:
        from_dict({"controller": {"kp_V_per_um": [1.0] * 200_000}})
    assert len(str(info.value)) < 300 and "200000 items" in str(info.value)
    with pytest.raises(ConfigError, match="must be finite"):
        from_dict({"controller": {"kp_V_per_um": 10**400}})
    assert len(shown("x" * 10**6)) < 150


def test_excite_checks_the_duration_up_front(tmp_path, capsys):
    for duration, samples in (("0.0001", 1), ("0.0002", 2)):
        assert cli.main(["excite", "--out", str(tmp_path / "e.csv"), "--duration", duration]) == 2
        line = _one_error_line(capsys)
        assert f"--duration {duration} s is {samples} sample(s)" in line and "0.0003 or more" in line
        assert "--velocity" not in line
    assert cli.main(["excite", "--out", str(tmp_path / "e.csv"), "--duration", "0.01", "--bandwidth-hz", "20"]) == 2
    assert "shorter than the 0.1 s (2 periods of --bandwidth-hz 20)" in _one_error_line(capsys)
    assert list(tmp_path.iterdir()) == []


def test_duplicate_inputs_of_one_flag_are_refused(tmp_path, capsys):
    a = tmp_path / "a.csv"
    a.write_text("time_s,reference_um,actual_um\n0,1,1\n0.0001,2,2\n")
    copy = tmp_path / "copy.csv"
    copy.write_bytes(a.read_bytes())
    other = tmp_path / "b.csv"
    other.write_text("time_s,reference_um,actual_um\n0,1,1\n0.0001,3,3\n")
    with pytest.raises(PathError, match="the same file is given twice"):
        check_inputs({"--data": [a, a]})
    with pytest.raises(PathError, match="same content"):
        check_inputs({"--data": [a, other, copy]})
    check_inputs({"--data": [a, other], "--validation": a})  # different flags may share a file
    assert cli.main(["train", "--data", str(a), str(a), "--out", str(tmp_path / "m.ptk")]) == 2
    assert "given twice" in _one_error_line(capsys)


def test_the_c_header_defines_the_max_step_it_documents(tiny_model):
    code = generate_c(tiny_model, prefix="pz")
    assert "MAX_STEP" in code.header
    assert "#define PZ_MAX_STEP" in code.header and "#define PZ_MAX_STEP" not in code.source
    assert dataclasses.is_dataclass(code)
