"""Exceptions raised by piezotrack.

Every error subclasses a builtin so callers can catch it without importing
piezotrack, and every message says what was wrong and what would be right.
"""

from __future__ import annotations

from collections.abc import Mapping

#: Longest echo of a wrong value in an error message, characters.
SHOWN_CHARS = 80


def shown(value: object, limit: int = SHOWN_CHARS) -> str:
    """``repr(value)`` for an error message, cut to ``limit`` characters (a huge value stays one line).

    A long list or string keeps its start and says how long it was.

    Examples
    --------
    >>> shown(3.5)
    '3.5'
    >>> shown(list(range(200000)))[-40:]
    ', 19, 20, 21... (a list of 200000 items)'
    """
    if isinstance(value, (list, tuple, dict, set, frozenset)) and len(value) > 1000:
        head = repr(type(value)(list(value)[:50]) if not isinstance(value, dict) else dict(list(value.items())[:50]))
        text, size = head, f" (a {type(value).__name__} of {len(value)} items)"
    elif isinstance(value, (str, bytes)) and len(value) > limit:
        text, size = repr(value[:limit]), f" (a {type(value).__name__} of {len(value)} characters)"
    else:
        try:
            text, size = repr(value), ""
        except ValueError:  # an int of more digits than str() converts
            return f"<a {type(value).__name__} too large to show>"
        if len(text) > limit:
            size = f" (a {type(value).__name__} of {len(value)} items)" if hasattr(value, "__len__") else ""
    if len(text) > limit:
        text = text[: limit - 3] + "..."
    return text + size


class PiezotrackError(Exception):
    """Base class of all piezotrack errors.

    Parameters
    ----------
    *args
        The message (and any further arguments), as for :class:`Exception`.
    suggest : mapping of str to str, optional
        Settings that would fix the problem, by the keyword a Python caller
        sets (of :class:`~piezotrack.io.ReadOptions` or of the function
        raised from) -> an example value as a command line would give it,
        e.g. ``{"units": "actual=mm"}`` or ``{"allow_extrapolation": ""}``
        (a switch). Stored as the dict ``suggest``; the message itself names
        the keywords, so it reads completely without a command line. The CLI
        turns the keywords into its flags.
    """

    def __init__(self, *args: object, suggest: Mapping[str, str] | tuple = ()) -> None:
        super().__init__(*args)
        self.suggest: dict[str, str] = {str(k): str(v) for k, v in dict(suggest).items()}


class ConfigError(PiezotrackError, ValueError):
    """A configuration key is unknown or a value is impossible."""


class DataError(PiezotrackError, ValueError):
    """Input data (a file, an array, a trajectory) is malformed."""


class ModelFileError(PiezotrackError, ValueError):
    """A saved model file is corrupt, incomplete or incompatible."""


class EnvelopeError(PiezotrackError, ValueError):
    """A desired trajectory leaves the envelope a model was trained on.

    ``problems`` lists the findings, one sentence each (which quantity, at
    which sample, by how much).
    """

    def __init__(
        self, message: str, *, problems: list[str] | tuple[str, ...] = (), suggest: Mapping[str, str] | tuple = ()
    ) -> None:
        super().__init__(message, suggest=suggest)
        self.problems = tuple(problems)


class NotFittedError(PiezotrackError, ValueError):
    """A learned method was used before ``fit``."""


class TrainingError(PiezotrackError, RuntimeError):
    """Training failed (its loss diverged); nothing was learned worth keeping.

    Attributes
    ----------
    epoch : int
        The epoch (counted from 1) at which training stopped.
    loss : float
        The offending loss value (may be NaN or inf).
    """

    def __init__(self, message: str, *, epoch: int, loss: float, suggest: Mapping[str, str] | tuple = ()) -> None:
        super().__init__(message, suggest=suggest)
        self.epoch = epoch
        self.loss = loss


class PathError(PiezotrackError, ValueError):
    """A file or folder argument cannot be used (a folder for a file, an input as output, ...)."""


def _carry_findings(error: Exception, findings: list | tuple) -> None:
    """Set ``findings`` and the first finding's ``quantity``, ``sample``, ``value``,
    ``limit`` and ``unit`` on ``error`` (None when there are no findings)."""
    error.findings = tuple(findings)
    first = error.findings[0] if error.findings else None
    for name in ("quantity", "sample", "value", "limit", "unit"):
        setattr(error, name, getattr(first, name, None))


class RangeError(DataError):
    """A trajectory leaves a declared range of motion (stroke, velocity or acceleration).

    Attributes
    ----------
    findings : tuple of piezotrack.motion.RangeFinding
        Every quantity outside, each with its worst sample.
    quantity, sample, value, limit, unit
        The first finding's: ``"position"``, ``"velocity"`` or
        ``"acceleration"``; the sample index; the value there and the bound it
        passes, in ``unit``. None when the error has no findings.
    """

    def __init__(self, message: str, *, findings: list | tuple = (), suggest: Mapping[str, str] | tuple = ()) -> None:
        super().__init__(message, suggest=suggest)
        _carry_findings(self, findings)


class EnvelopeRangeError(EnvelopeError):
    """A desired trajectory leaves a model's training envelope, with the findings.

    ``problems`` holds one sentence per finding (as :class:`EnvelopeError`);
    ``findings``, ``quantity``, ``sample``, ``value``, ``limit`` and ``unit``
    are as in :class:`RangeError`, so callers never parse the message.
    """

    def __init__(self, message: str, *, findings: list | tuple = (), suggest: Mapping[str, str] | tuple = ()) -> None:
        super().__init__(message, problems=[str(f) for f in findings], suggest=suggest)
        _carry_findings(self, findings)
