"""Names of the registries whose members are heavy, importable without them.

Command-line parsers list these names in ``choices`` and help texts; importing
the registries themselves would load torch (the networks) or numba (the
Prandtl-Ishlinskii baseline) before ``--help`` is printed. This module imports
nothing, and the heavy modules take their names from it:

* :data:`NETWORK_NAMES` are the keys of :data:`piezotrack.learn.networks.NETWORKS`;
* :data:`IDENTIFY_METHODS` is :data:`piezotrack.baselines.identify.METHODS`.

>>> NETWORK_NAMES
('lstm', 'gru', 'narx', 'linear')
>>> IDENTIFY_METHODS
('pi', 'open-lstm', 'linear')
"""

from __future__ import annotations

__all__ = ["IDENTIFY_METHODS", "NETWORK_NAMES"]

#: Networks an inverse model can use, by name (the keys of
#: :data:`piezotrack.learn.networks.NETWORKS`, in its order).
NETWORK_NAMES: tuple[str, ...] = ("lstm", "gru", "narx", "linear")

#: Ways ``piezotrack identify`` fits a feed-forward model on open-loop recordings:
#: a Prandtl-Ishlinskii model (``pi``), an LSTM (``open-lstm``) or the linear network (``linear``).
IDENTIFY_METHODS: tuple[str, ...] = ("pi", "open-lstm", "linear")
