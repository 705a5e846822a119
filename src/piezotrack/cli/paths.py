"""Checks of the command line's file and folder arguments, before any work is done.

Every subcommand calls these on its paths so that a wrong path is one clear
line (exit 2), not a traceback after minutes of work:

* :func:`check_input` / :func:`check_inputs` — an input exists, is a file
  (not a folder) and can be read; the files of one flag are not the same
  file twice (by path or by content);
* :func:`check_output` — an output file can be made there: its parent is a
  folder (or can be made), it is not itself a folder, its name (and the names
  of its side files) fit the file system's limit, and neither it nor a side
  file is one of the inputs (which writing would destroy);
* :func:`check_output_dir` — an output folder is not a file and can be made,
  and none of the files written in it is one of the inputs;
* :func:`check_memory` — a request's estimated memory fits the machine.
"""

from __future__ import annotations

import hashlib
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
    "NAME_MAX",
]

#: Longest file name most file systems take (ext4, XFS, APFS, NTFS), bytes.
NAME_MAX = 255
#: Longest path Linux takes, bytes.
PATH_MAX = 4096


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


def _digest(p: Path) -> str:
    h = hashlib.sha256()
    with open(p, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _check_distinct(flag: str, paths: list[Path]) -> None:
    """Refuse the same file given twice to one flag: the same path, or files of the same content."""
    for i, a in enumerate(paths):
        for b in paths[:i]:
            if _same(a, b):
                raise PathError(f"{flag} {b} and {a}: the same file is given twice; give each input once")
    by_size: dict[int, list[Path]] = {}
    for p in paths:
        by_size.setdefault(p.stat().st_size, []).append(p)
    for group in by_size.values():
        if len(group) < 2:
            continue
        seen: dict[str, Path] = {}
        for p in group:
            digest = _digest(p)
            if digest in seen:
                raise PathError(
                    f"{flag} {seen[digest]} and {p}: the two files have the same content "
                    "(a copy given twice); give each input once"
                )
            seen[digest] = p


def check_inputs(flags: Mapping[str, str | os.PathLike | Iterable[str | os.PathLike] | None]) -> None:
    """:func:`check_input` on every path given (values may be a path, a list, or None).

    The files of one flag must differ: the same path twice, or two files of
    the same content (a copy), is a :class:`PathError` naming both.
    """
    for flag, value in flags.items():
        if value is None:
            continue
        values = [value] if isinstance(value, (str, os.PathLike)) else list(value)
        checked = [check_input(v, flag) for v in values]
        if len(checked) > 1:
            _check_distinct(flag, checked)


def check_name(path: str | os.PathLike, flag: str, what: str = "") -> Path:
    """Refuse a path whose file name or whole length the file system cannot take (:class:`PathError`)."""
    p = Path(path)
    name = os.fsencode(p.name)
    label = f"{flag} {what}".rstrip() if what else flag
    if len(name) > NAME_MAX:
        raise PathError(
            f"{label} {p}: the file name is {len(name)} bytes, longer than the {NAME_MAX} a file "
            f"name may have; give a name of at most {NAME_MAX} bytes"
        )
    full = os.fsencode(os.path.abspath(p))
    if len(full) >= PATH_MAX:
        raise PathError(
            f"{label} {p}: the path is {len(full)} bytes, longer than the {PATH_MAX - 1} a path may "
            "have; write it in a folder nearer the root"
        )
    return p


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


def check_output(
    path: str | os.PathLike,
    flag: str = "--out",
    *,
    inputs: Iterable[str | os.PathLike | None] = (),
    suffixes: Iterable[str] | None = None,
    sidecars: Iterable[str] = (),
) -> Path:
    """``path`` as a Path if a file can be written there, else :class:`PathError`.

    Refuses a folder, a parent that is a file (or cannot be made or written),
    an unsupported suffix (when ``suffixes`` is given), a name longer than
    :data:`NAME_MAX` bytes, and a path that is one of ``inputs`` (compared as
    resolved paths / the same file). ``sidecars`` are the endings of the side
    files written next to it (``".coverage.json"`` makes ``OUT.coverage.json``):
    each is held to the same length and inputs checks.
    """
    p = Path(path)
    if suffixes is not None:
        allowed = tuple(suffixes)
        if p.suffix.lower() not in allowed:
            raise PathError(
                f"{flag} {p}: unsupported file type {p.suffix or '(no suffix)'!r}; "
                f"name it with one of {', '.join(allowed)}"
            )
    check_name(p, flag)
    if p.is_dir():
        raise PathError(f"{flag} {p}: is a folder; give a file name inside it")
    parent = _first_existing_parent(p)
    if not parent.is_dir():
        raise PathError(f"{flag} {p}: {parent} is a file, not a folder; the output cannot be made there")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise PathError(f"{flag} {p}: cannot write in {parent} (permission denied)")
    sources = [Path(s) for s in inputs if s is not None]
    for target, what in [
        (p, ""),
        *((p.with_name(p.name + end), f"(its side file {p.name + end})") for end in sidecars),
    ]:
        if what:
            if len(os.fsencode(target.name)) > NAME_MAX:
                raise PathError(
                    f"{flag} {p}: its side file {target.name!r} would be {len(os.fsencode(target.name))} bytes "
                    f"long, more than the {NAME_MAX} a file name may have; give a name at most "
                    f"{NAME_MAX - len(os.fsencode(target.name)) + len(os.fsencode(p.name))} bytes long"
                )
            if target.is_dir():
                raise PathError(f"{flag} {p}: {target} {what} is a folder; give another output name")
        for source in sources:
            if _same(target, source):
                raise PathError(
                    f"{flag} {p}{' ' + what if what else ''}: is also an input ({source}); writing it would "
                    "destroy the input; give another output name"
                )
    return p


def check_output_dir(
    path: str | os.PathLike,
    flag: str = "--out",
    *,
    inputs: Iterable[str | os.PathLike | None] = (),
    writes: Iterable[str] = (),
) -> Path:
    """``path`` as a Path if it is a folder or one can be made there, else :class:`PathError`.

    ``writes`` are the names of the files the command writes in it; one that
    is also one of ``inputs`` is refused (writing it would destroy the input).
    """
    p = Path(path)
    check_name(p, flag)
    if p.exists() and not p.is_dir():
        raise PathError(f"{flag} {p}: is a file; give a folder (made if missing)")
    parent = p if p.exists() else _first_existing_parent(p)
    if not parent.is_dir():
        raise PathError(f"{flag} {p}: {parent} is a file, not a folder; the folder cannot be made there")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise PathError(f"{flag} {p}: cannot write in {parent} (permission denied)")
    for name in writes:
        check_name(p / name, flag, f"(its file {name})")
        for source in inputs:
            if source is not None and _same(p / name, Path(source)):
                raise PathError(
                    f"{flag} {p}: writes {name} there, which is also an input ({source}); writing it would "
                    "destroy the input; copy the input elsewhere or give another --out folder"
                )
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
