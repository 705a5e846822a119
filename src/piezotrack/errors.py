"""Exceptions raised by piezotrack.

Every error subclasses a builtin so callers can catch it without importing
piezotrack, and every message says what was wrong and what would be right.
"""

from __future__ import annotations


class PiezotrackError(Exception):
    """Base class of all piezotrack errors."""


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

    def __init__(self, message: str, *, problems: list[str] | tuple[str, ...] = ()) -> None:
        super().__init__(message)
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

    def __init__(self, message: str, *, epoch: int, loss: float) -> None:
        super().__init__(message)
        self.epoch = epoch
        self.loss = loss


class PathError(PiezotrackError, ValueError):
    """A file or folder argument cannot be used (a folder for a file, an input as output, ...)."""
