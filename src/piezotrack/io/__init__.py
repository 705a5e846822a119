"""piezotrack.io: trajectory data files (delimited text, ``.mat``, ``.npz``, HDF5) and atomic writes."""

from piezotrack.io.atomic import atomic_write, atomic_write_bytes, atomic_write_text
from piezotrack.io.files import (
    KNOWN_COLUMNS,
    parse_mapping,
    read_trajectories,
    read_trajectory,
    write_trajectories,
    write_trajectory,
)
from piezotrack.io.layout import ReadOptions

__all__ = [
    "KNOWN_COLUMNS",
    "ReadOptions",
    "atomic_write",
    "atomic_write_bytes",
    "atomic_write_text",
    "parse_mapping",
    "read_trajectories",
    "read_trajectory",
    "write_trajectories",
    "write_trajectory",
]
