"""piezotrack: learned trajectory tracking control for closed-loop piezo actuators.

The core types are :class:`~piezotrack.trajectory.Trajectory` and the plant
contract in :mod:`piezotrack.plant`; the default plant is the digital twin
in :mod:`piezotrack.twin`.
"""

import os
from importlib.metadata import PackageNotFoundError, version

# The twin (numba) and the networks (torch) both run OpenMP thread pools and
# alternate many times in a run; spinning idle threads of one pool then starve
# the other (measured: a compensation took 3 s instead of 3 ms on 2 cores).
# Idle threads should sleep. A value the user set wins.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

try:
    __version__ = version("piezotrack")
except PackageNotFoundError:  # running from a source tree without install
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
