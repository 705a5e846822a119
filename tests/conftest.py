"""Fixtures for the tools some tests need: the system C compiler, ONNX and ONNX Runtime.

A missing tool FAILS the tests that need it (CI installs everything: see
``.ci/run`` and the ``test`` extra), with a message saying what to install.
Users without a compiler (or without ONNX Runtime) who want the rest of the
suite set ``PIEZOTRACK_ALLOW_MISSING_TOOLS=1``: those tests are then skipped,
and the skip reason names the tool.
"""

from __future__ import annotations

import importlib
import os
from typing import NoReturn

import pytest

from piezotrack.deploy.c_export import find_c_compiler

#: Set to 1 to skip, instead of fail, the tests whose tool is missing.
ALLOW_MISSING_TOOLS = "PIEZOTRACK_ALLOW_MISSING_TOOLS"


def missing_tool(what: str, install: str) -> NoReturn:
    """Fail (or, with the opt-out set, skip) a test whose tool is missing."""
    message = f"{what} is missing; {install}"
    if os.environ.get(ALLOW_MISSING_TOOLS) == "1":
        pytest.skip(f"{message} (skipped because {ALLOW_MISSING_TOOLS}=1)")
    pytest.fail(
        f"{message}. CI must run these tests; to skip them on a machine without it, set "
        f"{ALLOW_MISSING_TOOLS}=1",
        pytrace=False,
    )


@pytest.fixture(scope="session")
def cc() -> str:
    """Path of the system C compiler ($CC, cc, gcc or clang)."""
    compiler = find_c_compiler()
    if compiler is None:
        missing_tool("a C compiler (CC, cc, gcc or clang on PATH)",
                     "install one (e.g. apt-get install gcc) or set CC")
    return compiler


def _module(name: str):
    try:
        return importlib.import_module(name)
    except ImportError as exc:
        missing_tool(f"the Python package {name} ({exc})",
                     'install the test extra: pip install -e ".[test]"')


@pytest.fixture(scope="session")
def onnxruntime():
    """The onnxruntime module."""
    return _module("onnxruntime")


@pytest.fixture(scope="session")
def onnx(onnxruntime):
    """The onnx module (ONNX Runtime checked too: the ONNX tests need both)."""
    return _module("onnx")
