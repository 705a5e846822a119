"""Atomic file writing: a temporary file in the target folder, then a rename.

The temporary file of target ``NAME`` is ``.NAME.XXXXXXXX.tmp`` in the same
folder (``XXXXXXXX``: :func:`tempfile.mkstemp`'s random part); for a name too
long for that to fit in :data:`NAME_MAX` bytes, ``NAME`` is cut and followed by
``~`` and 12 hex digits of its SHA-256, so every legal target name has a legal
temporary name. It is removed
when the body raises; a process killed mid-write (SIGKILL, power loss)
leaves it behind, so each write also removes the stale temporary files of
its own target: those matching that pattern and not modified for
:data:`STALE_AFTER_S` seconds before the write began.
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import os
import re
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import IO

log = logging.getLogger(__name__)

#: A temporary file of the same target untouched this long (s) is from a dead write.
STALE_AFTER_S = 60.0


#: Longest file name the file system takes, bytes (the temporary names stay within it).
NAME_MAX = 255
#: What a temporary name adds to its stem: the leading dot and ``.XXXXXXXX.tmp``.
_TEMP_EXTRA = 1 + 1 + 8 + 4


def _temp_stem(name: str) -> str:
    """``name``, or (when the temporary name would pass :data:`NAME_MAX`) its cut start, ``~`` and a hash.

    Examples
    --------
    >>> _temp_stem("run.csv")
    'run.csv'
    >>> stem = _temp_stem("x" * 250 + ".csv")
    >>> len(stem.encode()) + 14 <= 255, stem.endswith(".csv") is False, "~" in stem
    (True, True, True)
    """
    raw = name.encode("utf-8", "surrogateescape")
    if len(raw) + _TEMP_EXTRA <= NAME_MAX:
        return name
    digest = hashlib.sha256(raw).hexdigest()[:12]
    keep = NAME_MAX - _TEMP_EXTRA - 1 - len(digest)
    head = raw[:keep].decode("utf-8", "ignore")  # never half a character
    return f"{head}~{digest}"


def _temp_pattern(name: str) -> re.Pattern[str]:
    return re.compile(r"\." + re.escape(_temp_stem(name)) + r"\.[A-Za-z0-9_]{8}\.tmp")


def remove_stale_temp_files(path: str | os.PathLike, *, older_than: float | None = None) -> list[Path]:
    """Remove the atomic writer's leftover temporary files of target ``path``.

    Only files named like this module's temporary files for ``path`` and
    last modified before ``older_than`` (a time stamp; default: now minus
    :data:`STALE_AFTER_S`) are removed. Returns the removed paths.
    """
    path = Path(path)
    cutoff = time.time() - STALE_AFTER_S if older_than is None else older_than
    pattern = _temp_pattern(path.name)
    removed = []
    try:
        entries = list(os.scandir(path.parent))
    except OSError:
        return removed
    for entry in entries:
        if not pattern.fullmatch(entry.name):
            continue
        with contextlib.suppress(OSError):
            if entry.is_file(follow_symlinks=False) and entry.stat(follow_symlinks=False).st_mtime < cutoff:
                os.unlink(entry.path)
                removed.append(Path(entry.path))
                log.info("removed %s, left by an interrupted write of %s", entry.path, path)
    return removed


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "w", **kwargs) -> Iterator[IO]:
    """Open a temporary file next to ``path``; rename it over ``path`` on success.

    If the body raises, the temporary file is removed and ``path`` is left
    exactly as it was, so a crash never leaves a half-written file.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "x.txt"
    >>> with atomic_write(p) as f:
    ...     _ = f.write("hello")
    >>> p.read_text()
    'hello'
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temp_files(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{_temp_stem(path.name)}.", suffix=".tmp", dir=path.parent)
    try:
        handle = os.fdopen(fd, mode, **kwargs)
    except BaseException:
        os.close(fd)
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    try:
        with handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the usual mode
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_write(path, "wb") as handle:
        handle.write(data)


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    with atomic_write(path, "w", encoding="utf-8") as handle:
        handle.write(text)
