"""piezotrack.io: trajectory data files (CSV, ``.mat``, ``.npz``) and atomic writes."""

from piezotrack.io.atomic import atomic_write, atomic_write_bytes, atomic_write_text
from piezotrack.io.files import (
    KNOWN_COLUMNS,
    parse_mapping,
    read_trajectories,
    read_trajectory,
    write_trajectories,
    write_trajectory,
)

__all__ = [
    "KNOWN_COLUMNS",
    "atomic_write",
    "atomic_write_bytes",
    "atomic_write_text",
    "parse_mapping",
    "read_trajectories",
    "read_trajectory",
    "write_trajectories",
    "write_trajectory",
]
