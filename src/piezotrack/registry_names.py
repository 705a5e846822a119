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
('pi', 'open_lstm', 'linear')
>>> identify_method_name('open-lstm')
'open_lstm'
"""

from __future__ import annotations

__all__ = ["IDENTIFY_METHODS", "NETWORK_NAMES", "identify_method_name"]

#: Networks an inverse model can use, by name (the keys of
#: :data:`piezotrack.learn.networks.NETWORKS`, in its order).
NETWORK_NAMES: tuple[str, ...] = ("lstm", "gru", "narx", "linear")

#: Ways ``piezotrack identify`` fits a feed-forward model on open-loop recordings:
#: a Prandtl-Ishlinskii model (``pi``), an LSTM (``open_lstm``, the tracking method's registry name)
#: or the linear network (``linear``).
IDENTIFY_METHODS: tuple[str, ...] = ("pi", "open_lstm", "linear")


def identify_method_name(name: str) -> str:
    """``name`` in its one spelling: the older ``open-lstm`` (hyphen) reads as ``open_lstm``."""
    return name.replace("-", "_") if isinstance(name, str) else name
