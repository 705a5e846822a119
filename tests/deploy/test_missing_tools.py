"""A missing C compiler fails the C tests (CI), unless PIEZOTRACK_ALLOW_MISSING_TOOLS=1 skips them."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
#: A cheap test that needs the compiler fixture only (it compiles nothing when the flags are refused).
TARGET = "tests/deploy/test_c_export.py::test_fast_math_builds_are_refused"


def _run(tmp_path: Path, **env: str) -> subprocess.CompletedProcess:
    empty = tmp_path / "bin"  # a PATH without cc, gcc or clang
    empty.mkdir(exist_ok=True)
    clean = {k: v for k, v in os.environ.items() if k not in ("CC", "PIEZOTRACK_ALLOW_MISSING_TOOLS")}
    clean.update(PATH=str(empty), PYTHONPATH=str(ROOT / "src"), **env)
    return subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-rs", TARGET],
        cwd=ROOT,
        env=clean,
        capture_output=True,
        text=True,
        timeout=300,
    )


@pytest.mark.slow
def test_no_compiler_fails_with_what_to_install_and_the_opt_out_skips(tmp_path):
    failed = _run(tmp_path)
    assert failed.returncode == 1, failed.stdout[-2000:]
    assert "a C compiler (CC, cc, gcc or clang on PATH) is missing" in failed.stdout
    assert "PIEZOTRACK_ALLOW_MISSING_TOOLS=1" in failed.stdout
    skipped = _run(tmp_path, PIEZOTRACK_ALLOW_MISSING_TOOLS="1")
    assert skipped.returncode == 0, skipped.stdout[-2000:]
    assert "1 skipped" in skipped.stdout
    assert "skipped because PIEZOTRACK_ALLOW_MISSING_TOOLS=1" in skipped.stdout
