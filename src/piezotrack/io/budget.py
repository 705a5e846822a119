"""How much memory reading one data file may take: :data:`MAX_READ_BYTES` and :class:`Budget`.

A ``.npz``, ``.mat`` or HDF5 file declares the shape and type of each array
before its data, and a compressed array can declare far more than the file
holds (a 7 MB archive of 8 GB of zeros, a 5 KB HDF5 file whose gzip dataset
declares 1e12 samples). The readers look at the declarations first, read
only the arrays they need, and charge each to a :class:`Budget` before
reading it: a file whose needed arrays would not fit is refused in one line,
never read into a ``MemoryError``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from piezotrack.errors import DataError

__all__ = ["MAX_READ_BYTES", "Budget", "gib"]

#: The most memory the arrays read from one data file may take, bytes: 2 GiB, about
#: 268 million float64 values (four signals of 1.9 h at 10 kHz). Each array is charged
#: its declared size plus its float64 copy.
MAX_READ_BYTES = 2 << 30


def gib(n: float) -> str:
    """``n`` bytes in GiB, for messages: ``gib(3 << 30) == '3 GiB'``."""
    return f"{n / 2**30:.3g} GiB"


def declared_bytes(shape: tuple[int, ...], dtype: np.dtype) -> int:
    """Bytes to hold an array of ``shape`` and ``dtype`` and its float64 copy (Python ints, no overflow)."""
    count = 1
    for size in shape:
        count *= int(size)
    itemsize = int(dtype.itemsize) if dtype.kind not in "OV" else 8
    return count * (itemsize + 8)


class Budget:
    """The memory left for the arrays of one file; :meth:`charge` refuses what would not fit."""

    def __init__(self, path: Path, limit: int = MAX_READ_BYTES) -> None:
        self.path = path
        self.limit = int(limit)
        self.used = 0

    def charge(self, what: str, shape: tuple[int, ...], dtype: np.dtype) -> None:
        """Charge an array about to be read; DataError if the file's arrays would pass the limit.

        Parameters
        ----------
        what : str
            The array, as the message names it (``"variable actual_um"``, ``"dataset /run1/y"``).
        shape, dtype
            As the file declares them.
        """
        need = declared_bytes(tuple(shape), np.dtype(dtype))
        if self.used + need > self.limit:
            count = 1
            for size in shape:
                count *= int(size)
            raise DataError(
                f"{self.path}: {what} declares shape {tuple(int(s) for s in shape)} ({count} values of "
                f"{np.dtype(dtype)}); reading it needs about {gib(need)}, and with the arrays read before "
                f"it more than the {gib(self.limit)} one file may take; is the file corrupt? If not, "
                "split the recording into shorter files"
            )
        self.used += need
