"""piezotrack: learned trajectory tracking control for closed-loop piezo actuators.

The core types are :class:`~piezotrack.trajectory.Trajectory` and the plant
contract in :mod:`piezotrack.plant`; the default plant is the digital twin
in :mod:`piezotrack.twin`.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("piezotrack")
except PackageNotFoundError:  # running from a source tree without install
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
