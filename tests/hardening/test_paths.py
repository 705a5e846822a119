"""Issue 9, paths: wrong files and folders are one clear line, inputs are never overwritten,
requests that cannot fit are refused up front and interrupted writes leave nothing behind."""

import os
import time

import numpy as np
import pytest

from piezotrack import cli
from piezotrack.cli import paths
from piezotrack.errors import DataError, PathError
from piezotrack.io.atomic import STALE_AFTER_S, atomic_write, atomic_write_text, remove_stale_temp_files


def _fails(argv, capsys, *patterns):
    code = cli.main([str(a) for a in argv])
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err and err.count("\n") == 1, err
    for p in patterns:
        assert p in err, err
    return err


@pytest.fixture
def ref_csv(tmp_path):
    t = np.arange(2000) * 1e-4
    path = tmp_path / "ref.csv"
    lines = ["time_s,reference_um,desired_um,note_um"] + [f"{x:.4f},30,30,{i}" for i, x in enumerate(t)]
    path.write_text("\n".join(lines) + "\n")
    return path


# --------------------------------------------------------------------------- outputs


def test_out_whose_parent_is_a_file(tmp_path, capsys):
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    _fails(
        ["excite", "--out", blocker / "x.csv", "--count", "1", "--duration", "1"],
        capsys,
        "--out",
        "is a file, not a folder",
    )
    _fails(["feasibility", "--out", blocker / "report"], capsys, "--out", "is a file, not a folder")
    _fails(["demo", "--out", blocker / "deep" / "report"], capsys, "--out", "is a file, not a folder")


def test_out_that_is_a_folder(tmp_path, capsys, ref_csv):
    folder = tmp_path / "runs.csv"
    folder.mkdir()
    _fails(["simulate", "--reference", ref_csv, "--out", folder], capsys, "--out", "is a folder")


def test_check_output_refuses_an_input_by_any_spelling(tmp_path, ref_csv, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for spelling in ["ref.csv", "./ref.csv", str(ref_csv), "sub/../ref.csv"]:
        (tmp_path / "sub").mkdir(exist_ok=True)
        with pytest.raises(PathError, match="is also an input"):
            paths.check_output(spelling, inputs=[str(ref_csv)])
    link = tmp_path / "link.csv"
    link.symlink_to(ref_csv)
    with pytest.raises(PathError, match="is also an input"):
        paths.check_output(link, inputs=[ref_csv])
    paths.check_output(tmp_path / "other.csv", inputs=[ref_csv])


def test_compensate_refuses_to_overwrite_its_input(tmp_path, capsys, ref_csv):
    model = tmp_path / "model.ptk"
    model.write_bytes(b"not even read")
    before = ref_csv.read_bytes()
    _fails(
        ["compensate", "--model", model, "--desired", ref_csv, "--out", ref_csv], capsys, "--out", "is also an input"
    )
    assert ref_csv.read_bytes() == before  # the other columns are still there


def test_simulate_refuses_to_overwrite_its_input(tmp_path, capsys, ref_csv):
    before = ref_csv.read_bytes()
    _fails(["simulate", "--reference", ref_csv, "--out", ref_csv], capsys, "is also an input")
    assert ref_csv.read_bytes() == before


# --------------------------------------------------------------------------- inputs


def test_plant_that_is_a_folder_says_so(tmp_path, capsys):
    for argv in (
        ["plant", "show"],
        ["excite", "--out", tmp_path / "x.csv"],
        ["feasibility", "--out", tmp_path / "r"],
        ["demo", "--out", tmp_path / "d"],
    ):
        err = _fails([*argv, "--plant", tmp_path], capsys, "--plant", "is a folder")
        assert "no such file" not in err


def test_input_that_is_a_folder(tmp_path, capsys):
    _fails(["simulate", "--reference", tmp_path, "--out", tmp_path / "o.csv"], capsys, "--reference", "is a folder")
    _fails(["train", "--data", tmp_path, "--out", tmp_path / "m.ptk"], capsys, "--data", "is a folder")
    _fails(
        ["compensate", "--model", tmp_path, "--desired", tmp_path / "d.csv", "--out", tmp_path / "o.csv"],
        capsys,
        "--model",
        "is a folder",
    )


def test_missing_input_names_the_flag(tmp_path, capsys):
    _fails(["train", "--data", tmp_path / "none.csv", "--out", tmp_path / "m.ptk"], capsys, "--data", "no such file")


# --------------------------------------------------------------------------- memory


@pytest.mark.parametrize(("flag", "value"), [("--duration", "1e6"), ("--count", "100000000")])
def test_excite_estimates_memory_up_front(flag, value, tmp_path, capsys):
    # --references-only: no twin run, so only the memory estimate stands in the way
    start = time.perf_counter()
    err = _fails(
        ["excite", "--out", tmp_path / "x.csv", flag, value, "--references-only"], capsys, "GiB", "would fit", flag
    )
    assert "half of this machine's RAM" in err
    assert time.perf_counter() - start < 20  # refused before generating anything
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize(("flag", "value"), [("--duration", "1e6"), ("--count", "100000000")])
def test_excite_recording_such_a_request_is_refused_too(flag, value, tmp_path, capsys):
    _fails(["excite", "--out", tmp_path / "x.csv", flag, value], capsys, "would fit")
    assert not list(tmp_path.iterdir())


def test_memory_check_says_what_would_fit():
    with pytest.raises(DataError, match=r"needs about 2 GiB.*1 GiB allowed.*try less"):
        paths.check_memory(2 * 2**30, "the request", "try less", limit_bytes=2**30)
    paths.check_memory(2**29, "the request", "try less", limit_bytes=2**30)
    assert paths.available_memory_bytes() > 0


# --------------------------------------------------------------------------- atomic writes


def _temp_like(target, age_s):
    import tempfile

    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    os.write(fd, b"half a file")
    os.close(fd)
    stamp = time.time() - age_s
    os.utime(tmp, (stamp, stamp))
    return tmp


def test_stale_temp_files_of_the_target_are_removed_on_the_next_write(tmp_path):
    target = tmp_path / "data.csv"
    stale = _temp_like(target, STALE_AFTER_S + 600)
    fresh = _temp_like(target, 0)  # may be a write in progress: kept
    other = _temp_like(tmp_path / "other.csv", STALE_AFTER_S + 600)  # another target's: kept
    lookalike = tmp_path / ".data.csv.notmine.tmp"
    lookalike.write_text("x")
    os.utime(lookalike, (0, 0))
    atomic_write_text(target, "done")
    assert target.read_text() == "done"
    assert not os.path.exists(stale)
    assert os.path.exists(fresh) and os.path.exists(other) and lookalike.exists()


def test_remove_stale_temp_files_reports_what_it_removed(tmp_path):
    target = tmp_path / "m.ptk"
    stale = _temp_like(target, 10_000)
    assert remove_stale_temp_files(target) == [type(target)(stale)]
    assert remove_stale_temp_files(target) == []


@pytest.mark.parametrize("exc", [RuntimeError("boom"), KeyboardInterrupt()])
def test_a_failing_write_removes_its_temp_file_and_keeps_the_target(tmp_path, exc):
    target = tmp_path / "data.csv"
    target.write_text("old")
    with pytest.raises(type(exc)):
        with atomic_write(target) as f:
            f.write("partial")
            raise exc
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["data.csv"]


# --------------------------------------------------------------------------- NaN where it comes from


def test_nan_from_a_model_is_reported_as_the_models():
    """A model whose network gives NaN is refused as the model's fault, never written as a reference."""
    import torch

    from piezotrack.errors import DataError
    from piezotrack.learn.features import FeatureSpec
    from piezotrack.learn.model import Envelope, InverseModel
    from piezotrack.learn.networks import build_network

    spec = FeatureSpec().validate()
    net = build_network("lstm", spec.n_inputs, hidden=4, layers=1, dropout=0.0, skip=True, seed=0).eval()
    with torch.no_grad():
        net.out_std.fill_(float("nan"))
    model = InverseModel(net, spec, 1e-4, (0.0, 60.0), 5000.0, Envelope((0.0, 60.0), 5000.0, 1e6))
    desired = 30.0 + 5.0 * np.sin(np.linspace(0, 6, 2000))
    with pytest.raises(DataError, match=r"correction is nan at sample 0.*retrain"):
        model.compensate(desired, dt=1e-4)


def test_a_diverging_twin_is_reported_as_divergence_not_as_a_file_error(tmp_path, capsys, ref_csv, monkeypatch):
    import piezotrack.twin.plant as twin_plant

    # make every run of the reference twin count as diverged after sample 3
    monkeypatch.setattr(twin_plant, "divergence_bounds", lambda c: (29.0, 29.5))
    monkeypatch.setattr(twin_plant, "pack_params", _packer_with(twin_plant.pack_params, (29.0, 29.5)))
    err = _fails(["simulate", "--reference", ref_csv, "--out", tmp_path / "o.csv"], capsys, "diverged", "t = 0 s")
    assert "NaN" not in err


def _packer_with(pack, bounds):
    from piezotrack.twin import loop

    def packed(c):
        p = pack(c)
        p[loop.P_XLO], p[loop.P_XHI] = bounds
        return p

    return packed
