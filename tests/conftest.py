"""Fixtures for the tools some tests need (the system C compiler, ONNX and ONNX
Runtime), and ``model_files``, the helpers that edit model files.

A missing tool FAILS the tests that need it (CI installs everything: see
``.ci/run`` and the ``test`` extra), with a message saying what to install.
Users without a compiler (or without ONNX Runtime) who want the rest of the
suite set ``PIEZOTRACK_ALLOW_MISSING_TOOLS=1``: those tests are then skipped,
and the skip reason names the tool.
"""

from __future__ import annotations

import importlib
import io
import json
import os
import types
import zipfile
from collections.abc import Callable
from typing import Any, NoReturn

import numpy as np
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
        f"{message}. CI must run these tests; to skip them on a machine without it, set {ALLOW_MISSING_TOOLS}=1",
        pytrace=False,
    )


@pytest.fixture(scope="session")
def cc() -> str:
    """Path of the system C compiler ($CC, cc, gcc or clang)."""
    compiler = find_c_compiler()
    if compiler is None:
        missing_tool("a C compiler (CC, cc, gcc or clang on PATH)", "install one (e.g. apt-get install gcc) or set CC")
    return compiler


def _module(name: str):
    try:
        return importlib.import_module(name)
    except ImportError as exc:
        missing_tool(f"the Python package {name} ({exc})", 'install the test extra: pip install -e ".[test]"')


@pytest.fixture(scope="session")
def onnxruntime():
    """The onnxruntime module."""
    return _module("onnxruntime")


@pytest.fixture(scope="session")
def onnx(onnxruntime):
    """The onnx module (ONNX Runtime checked too: the ONNX tests need both)."""
    return _module("onnx")


# --------------------------------------------------------------------------- editing model files
# One place for the tests that make corrupt or incompatible model files
# (tests/hardening/test_model_files.py, tests/learn/test_model_file_schema.py):
# a model file is a zip of .npy members, its JSON description in model.json.npy.

DESCRIPTION_MEMBER = "model.json.npy"


def _members_of(path) -> dict[str, bytes]:
    """Every member of the model file at ``path``, by name, as stored bytes."""
    with zipfile.ZipFile(path) as zf:
        return {info.filename: zf.read(info) for info in zf.infolist()}


def _write_members(path, members: dict[str, bytes], compress: dict[str, int] | None = None):
    """Write ``members`` as a zip at ``path`` (stored, or per member the ``compress`` type); ``path``."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_STORED) as zf:
        for name, data in members.items():
            zf.writestr(name, data, compress_type=(compress or {}).get(name, zipfile.ZIP_STORED))
    return path


def _npy(array, *, allow_pickle: bool = False) -> bytes:
    """``array`` as the bytes of a .npy file (a member's content)."""
    buffer = io.BytesIO()
    np.save(buffer, array, allow_pickle=allow_pickle)
    return buffer.getvalue()


def _edited(src, dst, edit: Callable[[Any], Any], *, resign: bool = True):
    """Copy the model file ``src`` to ``dst`` with its description edited; ``dst``.

    ``edit(desc)`` changes the description in place (returning None) or returns
    a new one; with ``resign`` the digest is recomputed, so that only the edit,
    not the digest, can make the file fail to load.
    """
    from piezotrack.learn import model_file  # here: collecting the tests does not load torch

    members = _members_of(src)
    desc = json.loads(np.load(io.BytesIO(members[DESCRIPTION_MEMBER])).tobytes())
    new = edit(desc)
    desc = desc if new is None else new
    if resign and isinstance(desc, dict):
        arrays = {k[:-4]: np.load(io.BytesIO(v)) for k, v in members.items() if k.startswith("w/")}
        desc["sha256"] = model_file._digest(desc, arrays)
    members[DESCRIPTION_MEMBER] = _npy(np.frombuffer(json.dumps(desc).encode(), dtype=np.uint8))
    return _write_members(dst, members)


def _set_field(dotted: str, value) -> Callable[[Any], None]:
    """An ``edit`` for :func:`_edited` that sets the description's ``a.b.c`` to ``value``."""

    def edit(desc) -> None:
        *parents, last = dotted.split(".")
        for key in parents:
            desc = desc[key]
        desc[last] = value

    return edit


@pytest.fixture(scope="session")
def model_files() -> types.SimpleNamespace:
    """Helpers that edit a model file's zip members and JSON description.

    ``members(path)``, ``write(path, members, compress=None)``, ``npy(array)``,
    ``edited(src, dst, edit, resign=True)`` and ``set_field("a.b", value)``.
    """
    return types.SimpleNamespace(
        members=_members_of, write=_write_members, npy=_npy, edited=_edited, set_field=_set_field
    )
