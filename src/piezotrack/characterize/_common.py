"""What every characterisation shares: telling a plant from a recording, checked signals, JSON and axes."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from piezotrack.errors import ConfigError, DataError
from piezotrack.plant import Plant, describe_plant
from piezotrack.trajectory import Trajectory, column_name

#: The colours a figure is drawn with when none are given: matplotlib's first six and black. A caller may
#: pass its own seven (``colors=``), in this order of roles: main line, second line, third, marker, fifth,
#: faint line, reference line.
DEFAULT_COLORS: tuple[str, ...] = ("C0", "C1", "C2", "C3", "C4", "C5", "k")


def palette(colors: Sequence[str] | None) -> tuple[str, ...]:
    """``colors`` as seven colours (:data:`DEFAULT_COLORS` where None)."""
    chosen = tuple(DEFAULT_COLORS if colors is None else colors)
    if len(chosen) < len(DEFAULT_COLORS):
        raise ConfigError(f"colors must name {len(DEFAULT_COLORS)} colours (the roles of DEFAULT_COLORS), got {chosen}")
    return chosen


def is_recording(source: object) -> bool:
    """Whether ``source`` is a recording (a :class:`~piezotrack.trajectory.Trajectory`) rather than a plant."""
    return isinstance(source, Trajectory)


def require_plant(source: object, what: str) -> Plant:
    """``source`` if it follows the :class:`~piezotrack.plant.Plant` protocol; a :class:`ConfigError` otherwise."""
    if not isinstance(source, Plant):
        raise ConfigError(
            f"{what} takes a plant (an object with dt, limits, inputs, feedback, reset, run and run_batch: "
            f"piezotrack.plant.Plant) or a recording (a piezotrack.trajectory.Trajectory); got "
            f"{type(source).__name__}: {describe_plant(source)}"
        )
    return source


def label_of(recording: Trajectory) -> str:
    """How messages name a recording: by its name (a file's stem, a trajectory id), else "the recording"."""
    return f"recording {recording.name!r}" if recording.name else "the recording"


def recorded(recording: Trajectory, name: str, what: str) -> np.ndarray:
    """Signal ``name`` of ``recording``, refused (:class:`DataError`) if absent or not finite.

    The messages name the column a file would hold (``actual_um``) and the sample and time of the first
    bad value, so a user can find it in the file.
    """
    label = label_of(recording)
    if name not in recording:
        have = ", ".join(column_name(s) for s in recording.signals) or "none"
        raise DataError(f"{label} has no {column_name(name)} column, which {what} needs; it has: {have}")
    values = np.asarray(recording[name], dtype=float)
    bad = ~np.isfinite(values)
    if bad.any():
        k = int(np.argmax(bad))
        raise DataError(
            f"{label}: {column_name(name)} is {values[k]} at sample {k} (t = {recording.t0 + k * recording.dt:.6g} s) "
            f"and at {int(bad.sum())} samples in all; {what} needs every sample finite: cut the gap out of the "
            "recording or fill it"
        )
    return values


def optional(run: Trajectory, name: str) -> np.ndarray | None:
    """Signal ``name`` of a run as a read-only copy, or None where the plant does not give it (``true`` on a rig)."""
    return frozen(np.array(run[name], dtype=float)) if name in run else None


def frozen(arr: np.ndarray) -> np.ndarray:
    """``arr`` made read-only (the result objects hold data nobody should change behind them)."""
    arr.setflags(write=False)
    return arr


def reset_if(plant: Plant, seed: int | None) -> None:
    """``plant.reset(seed)`` where a seed is given; None leaves the plant's sequence of runs as it is."""
    if seed is not None:
        if int(seed) != seed or seed < 0:
            raise ConfigError(f"seed must be a whole number >= 0 or None, got {seed!r}")
        plant.reset(int(seed))


def jsonable(value: Any) -> Any:
    """``value`` with numpy scalars as Python numbers and NaN and infinities as None (strict JSON)."""
    if isinstance(value, Mapping):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [jsonable(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value


def axes_for(ax: Any, n: int, *, height_in: float | None = None, sharex: bool = False) -> np.ndarray:
    """``n`` axes to draw in: those given (one, or a sequence of ``n``), else a new figure's on the Agg canvas.

    A new figure is a :class:`matplotlib.figure.Figure` with its own Agg canvas (no pyplot, no GUI
    backend, nothing to close); reach it through ``axes[0].figure``.
    """
    if ax is not None:
        axes = np.atleast_1d(np.asarray(ax, dtype=object)).ravel()
        if axes.size < n:
            raise ConfigError(f"this figure draws in {n} axes; ax holds {axes.size}")
        return axes
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, height_in or 2.6 * n + 0.6), layout="constrained")
    FigureCanvasAgg(fig)
    return np.atleast_1d(fig.subplots(n, 1, sharex=sharex)).ravel()


def seconds_text(seconds: float) -> str:
    """A duration in ms for a summary, or what its infinity means."""
    return f"{seconds * 1e3:.1f} ms" if math.isfinite(seconds) else "never (within the run)"
