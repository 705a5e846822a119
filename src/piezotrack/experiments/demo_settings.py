"""The demo's sizes (:class:`DemoSettings`), light to import: the CLI reads them before torch loads.

:func:`rough_duration_s` says roughly how long a demo of these sizes takes, from the
one measured full run it scales (see :data:`MEASURED_RUN`), so ``piezotrack demo``
can say so in its first line.

Examples
--------
>>> QUICK.count, QUICK.epochs
(32, 40)
>>> 30 < rough_duration_s(QUICK) < 90
True
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from types import MappingProxyType

from piezotrack.experiments.seed_stats import learned_seeds
from piezotrack.learn.defaults import DEFAULT_EPOCHS
from piezotrack.learn.features import FeatureSpec
from piezotrack.trajectories.excitation import DEFAULT_VELOCITY_UM_S

__all__ = ["FULL", "MEASURED_RUN", "QUICK", "DemoSettings", "rough_duration_s"]


@dataclasses.dataclass(frozen=True)
class DemoSettings:
    """Sizes of the demo: excitation, training and tests."""

    count: int = 48
    duration_s: float = 4.0
    velocity_um_s: float = DEFAULT_VELOCITY_UM_S
    epochs: int = DEFAULT_EPOCHS
    seed: int = 0
    network: str = "lstm"
    hidden: int = 64
    features: FeatureSpec | None = None  # None: piezotrack train's defaults (500 Hz, 8 ms windows, cubic)
    input_filter_hz: float | None | str = "auto"
    skip: bool = True
    periods: int = 4
    quick: bool = False
    allow_extrapolation: bool = False
    n_seeds: int = 1

    def learned_seeds(self) -> tuple[int, ...]:
        """The seeds Closed-LSTM is trained from, ``seed .. seed + n_seeds - 1`` (excitation and training)."""
        return learned_seeds(self.seed, self.n_seeds)


#: The full demo's sizes (``piezotrack demo``).
FULL = DemoSettings()

#: ``piezotrack demo --quick``: a smaller data set and fewer epochs.
QUICK = DemoSettings(count=32, duration_s=3.0, epochs=40, quick=True)

#: The full demo as measured on 2026-12-16 (idle 2-core Xeon VM, one thread, code of that day): 48 references
#: of 4 s, 80 epochs; training took 140 s of the 152 s in all. Only used to scale a rough estimate.
MEASURED_RUN: Mapping[str, float] = MappingProxyType(
    {"count": 48, "duration_s": 4.0, "epochs": 80, "train_s": 140.0, "other_s": 12.0}
)


def rough_duration_s(settings: DemoSettings) -> float:
    """Roughly how long :func:`~piezotrack.experiments.demo.run_demo` takes on an idle 2-core CPU, s.

    Training time scales with the data (count x duration) and the most epochs
    (early stopping can end sooner); the rest (recording, tests, report) is
    taken as fixed. Once per seed. A loaded machine takes longer.
    """
    m = MEASURED_RUN
    share = settings.count * settings.duration_s * settings.epochs / (m["count"] * m["duration_s"] * m["epochs"])
    return settings.n_seeds * (m["other_s"] + m["train_s"] * share)
