"""``piezotrack export`` and ``piezotrack bench`` from the command line."""

from __future__ import annotations

import subprocess

import pytest

from piezotrack.cli import main
from piezotrack.learn.model_file import save_model


@pytest.fixture
def model_file(tmp_path, make_model):
    path = tmp_path / "model.ptk"
    save_model(path, make_model("lstm", "pos+vel+acc", "reference"))
    return path


def test_export_c_writes_header_and_source(model_file, tmp_path, capsys):
    out = tmp_path / "gen"
    assert (
        main(
            [
                "export",
                "--model",
                str(model_file),
                "--format",
                "c",
                "--out",
                str(out),
                "--dtype",
                "float64",
                "--prefix",
                "piezo",
            ]
        )
        == 0
    )
    assert sorted(p.name for p in out.iterdir()) == ["piezo.c", "piezo.h"]
    assert "typedef double piezo_real;" in (out / "piezo.h").read_text()
    assert "preview 100 loop samples" in capsys.readouterr().out


def test_export_onnx_writes_one_file(model_file, tmp_path, onnxruntime):
    out = tmp_path / "m.onnx"
    assert main(["export", "--model", str(model_file), "--format", "onnx", "--out", str(out)]) == 0
    assert out.stat().st_size > 10_000


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--format", "onnx", "--out", "model.bin"], "ending in .onnx"),
        (["--format", "onnx", "--out", "m.onnx", "--dtype", "float64"], "float32 only"),
        (["--format", "c", "--out", "gen", "--prefix", "bad-name"], "C identifier"),
    ],
)
def test_export_errors_are_one_line_and_exit_2(model_file, tmp_path, capsys, monkeypatch, extra, message):
    monkeypatch.chdir(tmp_path)
    assert main(["export", "--model", str(model_file), *extra]) == 2
    assert message in capsys.readouterr().err


def test_bench_prints_the_table(capsys):
    assert main(["bench", "--random-network", "narx", "--steps", "20", "--no-onnx", "--no-c"]) == 0
    out = capsys.readouterr().out
    assert "| PyTorch StreamingCompensator.step |" in out and "Machine:" in out


@pytest.mark.cc
def test_the_c_loop_example_builds_and_runs(cc, model_file, tmp_path):
    from pathlib import Path

    example = Path(__file__).parents[2] / "examples" / "c_loop" / "main.c"
    gen = tmp_path / "build"
    assert main(["export", "--model", str(model_file), "--format", "c", "--out", str(gen)]) == 0
    exe = tmp_path / "loop"
    subprocess.run(
        [
            cc,
            "-O2",
            "-std=c99",
            "-Wall",
            "-Wextra",
            "-Werror",
            f"-I{gen}",
            str(example),
            str(gen / "pzcomp.c"),
            "-lm",
            "-o",
            str(exe),
        ],
        check=True,
    )
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout
    assert out.count("reference") == 10 and "preview 100 cycles (10.0 ms)" in out
