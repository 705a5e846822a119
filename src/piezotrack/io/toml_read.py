"""Reading a TOML file (a plant, a sweep spec) with one-line refusals: :func:`read_toml`.

``tomllib`` wants UTF-8 bytes and answers other text with a decode traceback, a
UTF-8 byte-order mark with "Invalid statement", and an array nested thousands
deep with ``RecursionError``. :func:`read_toml` strips a UTF-8 BOM (as the CSV
reader does), names the encoding of a UTF-16/UTF-32 file and says to save it
as UTF-8, and turns every failure into a :class:`~piezotrack.errors.ConfigError`
that names the file (and the line and column where ``tomllib`` gives them).

Examples
--------
>>> import tempfile, pathlib
>>> p = pathlib.Path(tempfile.mkdtemp()) / "plant.toml"
>>> _ = p.write_bytes(b"\\xef\\xbb\\xbf[sampling]\\nrate_hz = 5000\\n")
>>> read_toml(p, "plant file")
{'sampling': {'rate_hz': 5000}}
>>> _ = p.write_text("[sampling]\\nrate_hz = 5000\\n", encoding="utf-16")
>>> read_toml(p, "plant file")
Traceback (most recent call last):
...
piezotrack.errors.ConfigError: plant file ... is not UTF-8 (looks like UTF-16); save it as UTF-8
"""

from __future__ import annotations

import codecs
import os
import sys
from pathlib import Path
from typing import Any

from piezotrack.errors import ConfigError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["MAX_TOML_BYTES", "read_toml"]

#: The largest TOML file read, bytes: a plant or a sweep spec is a few kB.
MAX_TOML_BYTES = 16 << 20

_BOMS = (
    (codecs.BOM_UTF32_LE, "UTF-32"),
    (codecs.BOM_UTF32_BE, "UTF-32"),
    (codecs.BOM_UTF16_LE, "UTF-16"),
    (codecs.BOM_UTF16_BE, "UTF-16"),
)


def _encoding_guess(raw: bytes) -> str | None:
    """``"UTF-16"``/``"UTF-32"`` for text with such a BOM or NUL-interleaved ASCII, else None."""
    for bom, name in _BOMS:  # UTF-32 LE starts with the UTF-16 LE BOM: test it first
        if raw.startswith(bom):
            return name
    head = raw[:400]
    if len(head) >= 4 and head.count(0) >= len(head) // 4:
        return "UTF-32" if head.count(0) >= len(head) // 2 + len(head) // 4 else "UTF-16"
    return None


def read_toml(path: str | os.PathLike, what: str = "TOML file") -> dict[str, Any]:
    """The table of the TOML file at ``path``.

    Parameters
    ----------
    path : str or path-like
        The file.
    what : str
        What the file is, for the messages (``"plant file"``, ``"sweep spec"``).

    Returns
    -------
    dict
        As :func:`tomllib.load` gives it.

    Raises
    ------
    ConfigError
        The file cannot be read, is too large, is not UTF-8 (naming the encoding
        it looks like), is not valid TOML (with tomllib's line and column), or
        nests too deep; one line each, naming the file.
    """
    path = Path(path)
    try:
        size = path.stat().st_size
        if size > MAX_TOML_BYTES:
            raise ConfigError(
                f"{what} {path} is {size} bytes; a TOML file of settings is at most "
                f"{MAX_TOML_BYTES} bytes: is it the right file?"
            )
        raw = path.read_bytes()
    except ConfigError:
        raise
    except IsADirectoryError:
        raise ConfigError(f"{what} {path} is a folder; give a TOML file") from None
    except OSError as exc:
        raise ConfigError(f"{what} {path} cannot be read ({exc.strerror or exc})") from None
    guess = _encoding_guess(raw)
    if guess is not None:
        raise ConfigError(f"{what} {path} is not UTF-8 (looks like {guess}); save it as UTF-8")
    if raw.startswith(codecs.BOM_UTF8):
        raw = raw[len(codecs.BOM_UTF8) :]
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise ConfigError(
            f"{what} {path} is not UTF-8 (byte 0x{raw[exc.start]:02x} at line {line} cannot be "
            "decoded; looks like Latin-1 or Windows-1252); save it as UTF-8"
        ) from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        reason = str(exc).splitlines()[0] if str(exc) else "invalid TOML"
        raise ConfigError(f"{what} {path} is not valid TOML: {reason}") from None
    except RecursionError:
        raise ConfigError(
            f"{what} {path} nests arrays or tables too deeply to read; a TOML file of settings "
            "nests a few levels at most"
        ) from None
