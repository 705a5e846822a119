"""The examples run and print what they promise."""

from __future__ import annotations

import ast
import math
import os
import re
import subprocess
import sys
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _code_lines(node: ast.ClassDef, source: str) -> int:
    """Lines of a class that hold code: no blank lines, comments or docstrings."""
    docstrings = set()
    for sub in ast.walk(node):
        body = getattr(sub, "body", None)
        if (
            isinstance(body, list)
            and body
            and isinstance(body[0], ast.Expr)
            and isinstance(body[0].value, ast.Constant)
            and isinstance(body[0].value.value, str)
        ):
            docstrings.update(range(body[0].lineno, body[0].end_lineno + 1))
    first = min([node.lineno] + [d.lineno for d in node.decorator_list])
    lines = source.splitlines()[first - 1 : node.end_lineno]
    return sum(
        1
        for i, text in enumerate(lines, start=first)
        if text.strip() and not text.strip().startswith("#") and i not in docstrings
    )


def test_the_toy_method_is_under_30_lines():
    source = (EXAMPLES / "toy_feedforward.py").read_text()
    (cls,) = [n for n in ast.parse(source).body if isinstance(n, ast.ClassDef)]
    assert 10 < _code_lines(cls, source) < 30


def test_the_toy_feedforward_beats_pid_on_the_same_scoring():
    env = {**os.environ, "PYTHONPATH": str(EXAMPLES.parent / "src")}
    out = subprocess.run(
        [sys.executable, str(EXAMPLES / "toy_feedforward.py")],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
        check=True,
    ).stdout
    erms = {m["name"]: float(m["erms"]) for m in re.finditer(r"(?P<name>\w+) erms (?P<erms>\S+) µm", out)}
    assert set(erms) == {"pid", "constant_gain"}, out
    assert all(math.isfinite(v) and v > 0 for v in erms.values())
    # the feed-forward supplies the motion the PI loop alone follows with its lag
    assert erms["constant_gain"] < 0.5 * erms["pid"], out


def test_the_toy_method_passes_the_conformance_checks():
    """What adding_a_method.md promises: the toy declares its tags and passes check_method."""
    env = {**os.environ, "PYTHONPATH": str(EXAMPLES.parent / "src")}
    code = (
        "import runpy; from piezotrack.checks import check_method; "
        f"ns = runpy.run_path({str(EXAMPLES / 'toy_feedforward.py')!r}); "
        "print(check_method(ns['ConstantGain']))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=600, check=True
    ).stdout
    assert " 0 failed" in out, out
