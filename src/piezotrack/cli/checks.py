"""Argparse ``type=`` checks, so a bad number is a usage error at parse time.

* :func:`finite_number`, :func:`positive_float`, :func:`non_negative_float`,
  :data:`positive_int` — numbers, finite and in range;
* :func:`whole_number_at_least` — a factory: ``type=whole_number_at_least(0)``;
* :func:`fraction` — a finite number in (0, 1);
* :func:`filter_fraction` — 0 (off) or a fraction of the model rate in (0, 0.45];
* :func:`stroke_pair` — ``LO,HI`` with finite LO < HI;
* :func:`ms_pair` — ``PAST,FUTURE`` durations >= 0, ms.

:mod:`piezotrack.cli.options` re-exports the number checks beside the shared options.

Examples
--------
>>> stroke_pair("0,60")
(0.0, 60.0)
>>> stroke_pair("60,0")
Traceback (most recent call last):
...
argparse.ArgumentTypeError: expected LO,HI with LO < HI (µm), got '60,0'
>>> whole_number_at_least(0)("0")
0
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable

__all__ = [
    "filter_fraction",
    "finite_number",
    "fraction",
    "ms_pair",
    "non_negative_float",
    "positive_float",
    "positive_int",
    "stroke_pair",
    "whole_number_at_least",
]


def _whole(text: str) -> int | None:
    try:
        return int(text)
    except ValueError:
        return None


def whole_number_at_least(low: int) -> Callable[[str], int]:
    """A ``type=`` accepting whole numbers >= ``low``."""

    def check(text: str) -> int:
        value = _whole(text)
        if value is None or value < low:
            raise argparse.ArgumentTypeError(f"expected a whole number >= {low}, got {text!r}")
        return value

    check.__name__ = f"whole_number_at_least_{low}"
    return check


def finite_number(text: str) -> float:
    """``type=`` for any finite number (not NaN or inf)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


#: ``type=`` for a whole number >= 1.
positive_int = whole_number_at_least(1)


def _number_where(text: str, ok: Callable[[float], bool], expected: str) -> float:
    """The finite number ``text``, if ``ok`` accepts it; else an argparse error saying ``expected``."""
    value = finite_number(text)
    if not ok(value):
        raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}")
    return value


def positive_float(text: str) -> float:
    """``type=`` for a finite number > 0.

    >>> positive_float("1.5e3")
    1500.0
    """
    return _number_where(text, lambda v: v > 0, "a number > 0")


def non_negative_float(text: str) -> float:
    """``type=`` for a finite number >= 0.

    >>> non_negative_float("0")
    0.0
    """
    return _number_where(text, lambda v: v >= 0, "a number >= 0")


def fraction(text: str) -> float:
    """``type=`` for a finite number strictly between 0 and 1.

    >>> fraction("0.2")
    0.2
    """
    return _number_where(text, lambda v: 0 < v < 1, "a number between 0 and 1 (exclusive)")


def filter_fraction(text: str) -> float:
    """``type=`` for an input-filter corner as a fraction of the model rate: 0 (off) or in (0, 0.45].

    >>> filter_fraction("0.25")
    0.25
    """
    return _number_where(
        text,
        lambda v: v == 0 or 0 < v <= 0.45,
        "0 (no filter) or a fraction of the model rate in (0, 0.45], below its Nyquist frequency at 0.5",
    )


def stroke_pair(text: str) -> tuple[float, float]:
    """``type=`` for ``LO,HI`` in µm: two finite numbers with LO < HI."""
    parts = text.split(",")
    if len(parts) != 2:
        raise argparse.ArgumentTypeError(f"expected two comma-separated numbers LO,HI (µm), e.g. 0,60; got {text!r}")
    try:
        lo, hi = (float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected two comma-separated numbers LO,HI (µm), e.g. 0,60; got {text!r}"
        ) from None
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise argparse.ArgumentTypeError(f"expected finite LO,HI (µm), got {text!r}")
    if not lo < hi:
        raise argparse.ArgumentTypeError(f"expected LO,HI with LO < HI (µm), got {text!r}")
    return lo, hi


def ms_pair(text: str) -> tuple[float, float]:
    """``type=`` for ``PAST,FUTURE``: two finite durations >= 0, ms.

    >>> ms_pair("8,4.5")
    (8.0, 4.5)
    """
    parts = text.split(",")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(parts) != 2 or len(values) != 2 or not all(math.isfinite(v) and v >= 0 for v in values):
        raise argparse.ArgumentTypeError(f"expected two comma-separated durations >= 0 in ms, e.g. 8,8; got {text!r}")
    return values[0], values[1]
