"""Checks of the command line's file and folder arguments, before any work is done.

Every subcommand calls these on its paths so that a wrong path is one clear
line (exit 2), not a traceback after minutes of work:

* :func:`check_input` / :func:`check_inputs` — an input exists, is a file
  (not a folder) and can be read;
* :func:`check_output` — an output file can be made there: its parent is a
  folder (or can be made), it is not itself a folder, and it is not one of the
  inputs (which writing would destroy);
* :func:`check_output_dir` — an output folder is not a file and can be made;
* :func:`check_memory` — a request's estimated memory fits the machine.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping
from pathlib import Path

from piezotrack.errors import DataError, PathError

__all__ = [
    "available_memory_bytes",
    "check_input",
    "check_inputs",
    "check_memory",
    "check_output",
    "check_output_dir",
]


def check_input(path: str | os.PathLike, flag: str) -> Path:
    """``path`` as a Path if it is a readable file; else :class:`PathError` naming ``flag``."""
    p = Path(path)
    if p.is_dir():
        raise PathError(f"{flag} {p}: is a folder, not a file; give the file inside it")
    if not p.exists():
        raise PathError(f"{flag} {p}: no such file")
    if not p.is_file():
        raise PathError(f"{flag} {p}: is not a regular file")
    if not os.access(p, os.R_OK):
        raise PathError(f"{flag} {p}: cannot be read (permission denied)")
    return p


def check_inputs(flags: Mapping[str, str | os.PathLike | Iterable[str | os.PathLike] | None]) -> None:
    """:func:`check_input` on every path given (values may be a path, a list, or None)."""
    for flag, value in flags.items():
        if value is None:
            continue
        values = [value] if isinstance(value, (str, os.PathLike)) else list(value)
        for v in values:
            check_input(v, flag)


def _first_existing_parent(p: Path) -> Path:
    parent = p.parent if str(p.parent) else Path(".")
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    return parent


def _same(a: Path, b: Path) -> bool:
    try:
        if a.exists() and b.exists():
            return os.path.samefile(a, b)
    except OSError:
        pass
    return a.resolve() == b.resolve()


def check_output(path: str | os.PathLike, flag: str = "--out", *,
                 inputs: Iterable[str | os.PathLike | None] = (),
                 suffixes: Iterable[str] | None = None) -> Path:
    """``path`` as a Path if a file can be written there, else :class:`PathError`.

    Refuses a folder, a parent that is a file (or cannot be made or written),
    an unsupported suffix (when ``suffixes`` is given) and a path that is one
    of ``inputs`` (compared as resolved paths / the same file).
    """
    p = Path(path)
    if suffixes is not None:
        allowed = tuple(suffixes)
        if p.suffix.lower() not in allowed:
            raise PathError(
                f"{flag} {p}: unsupported file type {p.suffix or '(no suffix)'!r}; "
                f"name it with one of {', '.join(allowed)}"
            )
    if p.is_dir():
        raise PathError(f"{flag} {p}: is a folder; give a file name inside it")
    parent = _first_existing_parent(p)
    if not parent.is_dir():
        raise PathError(f"{flag} {p}: {parent} is a file, not a folder; the output cannot be made there")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise PathError(f"{flag} {p}: cannot write in {parent} (permission denied)")
    for source in inputs:
        if source is not None and _same(p, Path(source)):
            raise PathError(
                f"{flag} {p}: is also an input ({source}); writing it would destroy the input; "
                "give another output name"
            )
    return p


def check_output_dir(path: str | os.PathLike, flag: str = "--out") -> Path:
    """``path`` as a Path if it is a folder or one can be made there, else :class:`PathError`."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise PathError(f"{flag} {p}: is a file; give a folder (made if missing)")
    parent = p if p.exists() else _first_existing_parent(p)
    if not parent.is_dir():
        raise PathError(f"{flag} {p}: {parent} is a file, not a folder; the folder cannot be made there")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise PathError(f"{flag} {p}: cannot write in {parent} (permission denied)")
    return p


def available_memory_bytes() -> int:
    """Half of the machine's physical memory, the most one request may plan to use."""
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not POSIX
        total = 8 * 2**30
    return int(total) // 2


def _gib(n: float) -> str:
    return f"{n / 2**30:.3g} GiB"


def check_memory(estimate_bytes: float, what: str, advice: str, *, limit_bytes: int | None = None) -> None:
    """Refuse a request whose estimated memory exceeds ``limit_bytes`` (default: half the RAM).

    ``what`` describes the request, ``advice`` what would fit; raises
    :class:`DataError`.
    """
    limit = available_memory_bytes() if limit_bytes is None else limit_bytes
    if estimate_bytes > limit:
        raise DataError(
            f"{what} needs about {_gib(estimate_bytes)} of memory, more than the {_gib(limit)} "
            f"allowed (half of this machine's RAM); {advice}"
        )
