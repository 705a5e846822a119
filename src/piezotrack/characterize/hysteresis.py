"""Hysteresis loops, input against output: played on a plant at given amplitudes and frequencies, or from a recording.

On an open-loop plant (``feedback == "open"``) the input is the feed-forward voltage (``feedforward_V``:
the amplifier's input, the actuator's voltage-to-position loop); on a closed loop it is the reference
(the closed loop's own hysteresis, reference to measured position). Each loop is a raised cosine from
rest at ``start``, ``start + amplitude (1 - cos 2 pi f t) / 2``, played for ``cycles`` cycles; the last
is evaluated. Its width is the largest vertical distance between the falling and the rising branch
(:func:`piezotrack.analysis.response_metrics.loop_width`), also as a percentage of the output's span.

From a recording the input is its ``voltage`` column (else its ``reference``) and the output its
``actual`` one, over the whole recording after ``skip_s``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from piezotrack.analysis.response_metrics import loop_width
from piezotrack.characterize._common import (
    axes_for,
    frozen,
    is_recording,
    jsonable,
    palette,
    recorded,
    require_plant,
    reset_if,
)
from piezotrack.errors import ConfigError
from piezotrack.plant import FEEDFORWARD, REFERENCE, Plant, describe_plant
from piezotrack.trajectory import Trajectory

__all__ = ["HysteresisLoop", "HysteresisLoops", "hysteresis_loops"]

#: The unit of each input a loop can be driven or recorded by.
UNITS = {"voltage": "V", "reference": "µm", "desired": "µm"}


@dataclasses.dataclass(frozen=True, eq=False)
class HysteresisLoop:
    """One input-output loop.

    Attributes
    ----------
    input_name, output_name : str
        ``"voltage"`` or ``"reference"``; ``"actual"`` (measured) or ``"true"``.
    frequency_hz, amplitude : float
        The cycle played (Hz; peak to peak, in the input's unit); NaN from a recording.
    input, output_um : ndarray of shape (n,)
        The evaluated cycle.
    width_um : float
        Largest vertical width of the loop, µm.
    width_at : float
        The input where it is largest.
    span_um : float
        The output's span over the cycle, µm.
    """

    input_name: str
    output_name: str
    frequency_hz: float
    amplitude: float
    input: np.ndarray
    output_um: np.ndarray
    width_um: float
    width_at: float
    span_um: float

    @property
    def input_unit(self) -> str:
        return UNITS.get(self.input_name, "")

    @property
    def width_percent(self) -> float:
        """``100 * width_um / span_um``."""
        return 100 * self.width_um / self.span_um

    def to_dict(self) -> dict[str, Any]:
        """The loop's figures, JSON-ready."""
        return jsonable(
            {
                "input": self.input_name,
                "output": self.output_name,
                "frequency_hz": self.frequency_hz,
                "amplitude": self.amplitude,
                "input_unit": self.input_unit,
                "width_um": self.width_um,
                "width_at": self.width_at,
                "span_um": self.span_um,
                "width_percent": self.width_percent,
            }
        )

    def describe(self) -> str:
        """``"150 V at 1 Hz"`` (a loop played) or ``"recorded"``."""
        if math.isnan(self.frequency_hz):
            return "recorded"
        return f"{self.amplitude:g} {self.input_unit} at {self.frequency_hz:g} Hz"

    def plot(self, ax: Any = None, *, colors: Sequence[str] | None = None, color: str | None = None) -> Any:
        """Draw the loop and where it is widest; returns the axes."""
        (ax,) = axes_for(ax, 1)
        c = palette(colors)
        name = f"{self.output_name} position" + ("" if math.isnan(self.frequency_hz) else f", {self.frequency_hz:g} Hz")
        ax.plot(self.input, self.output_um, color=color or c[0], label=name)
        ax.axvline(
            self.width_at,
            color=c[1],
            lw=0.8,
            ls="--",
            label=f"widest: {self.width_um:.2f} µm = {self.width_percent:.1f} % of {self.span_um:.1f} µm",
        )
        _label(ax, self)
        return ax


def _label(ax: Any, loop: HysteresisLoop) -> None:
    ax.set_xlabel(f"{loop.input_name} ({loop.input_unit})")
    ax.set_ylabel("position (µm)")
    ax.set_title(f"Hysteresis, {loop.input_name} to {loop.output_name} position")
    ax.legend(loc="best", fontsize=8)


@dataclasses.dataclass(frozen=True, eq=False)
class HysteresisLoops:
    """Loops at several amplitudes and frequencies (one, from a recording).

    Attributes
    ----------
    loops : tuple of HysteresisLoop
        By frequency, then amplitude, as asked.
    """

    loops: tuple[HysteresisLoop, ...]

    def __len__(self) -> int:
        return len(self.loops)

    def __getitem__(self, index: int) -> HysteresisLoop:
        return self.loops[index]

    @property
    def widest_percent(self) -> float:
        """The largest width over the loops, % of the span."""
        return max(loop.width_percent for loop in self.loops)

    def to_dict(self) -> dict[str, Any]:
        return {"loops": [loop.to_dict() for loop in self.loops], "widest_percent": jsonable(self.widest_percent)}

    def summary(self) -> str:
        return "; ".join(f"{loop.describe()}: width {loop.width_percent:.1f} % of the span" for loop in self.loops)

    def plot(self, ax: Any = None, *, colors: Sequence[str] | None = None) -> Any:
        """Draw every loop (one with where it is widest); returns the axes."""
        if len(self.loops) == 1:
            return self.loops[0].plot(ax, colors=colors)
        (ax,) = axes_for(ax, 1)
        c = palette(colors)
        for k, loop in enumerate(self.loops):
            ax.plot(
                loop.input,
                loop.output_um,
                color=c[k % 6],
                lw=0.9,
                label=f"{loop.describe()}: {loop.width_percent:.1f} %",
            )
        _label(ax, self.loops[0])
        return ax


def _loop(
    input_name: str, output: str, frequency: float, amplitude: float, u: np.ndarray, y: np.ndarray
) -> HysteresisLoop:
    width, at = loop_width(u, y)
    span = float(y.max() - y.min())
    frozen(u)
    frozen(y)
    return HysteresisLoop(input_name, output, float(frequency), float(amplitude), u, y, width, at, span)


def _driven_input(plant: Plant, input: str | None) -> str:
    chosen = input or (FEEDFORWARD if plant.feedback == "open" else REFERENCE)
    if chosen not in (FEEDFORWARD, REFERENCE):
        raise ConfigError(f"a loop is driven by {REFERENCE!r} or {FEEDFORWARD!r}, got {chosen!r}")
    if chosen not in plant.inputs:
        raise ConfigError(
            f"hysteresis loops driven by {chosen!r} need a plant that takes it; {describe_plant(plant)}"
            + (" (an open-loop plant, or a rig with accepts_feedforward = True)" if chosen == FEEDFORWARD else "")
        )
    return chosen


def hysteresis_loops(
    source: Any,
    *,
    amplitudes: Sequence[float] | None = None,
    frequencies_hz: Sequence[float] = (1.0,),
    start: float | None = None,
    cycles: int = 3,
    input: str | None = None,
    output: str = "actual",
    skip_s: float = 0.0,
    seed: int | None = None,
) -> HysteresisLoops:
    """Hysteresis loops of a plant (one per frequency and amplitude) or of a recording (module notes).

    Parameters
    ----------
    source : Plant or Trajectory
    amplitudes : sequence of float, optional
        Peak-to-peak inputs from ``start`` (V for a voltage, µm for a reference); default the whole
        range from ``start``: to the top of ``limits.voltage_V``, or of the stroke.
    frequencies_hz : sequence of float, Hz
    start : float, optional
        The input at rest, where each cycle starts; default the voltage range's bottom (0 V if it
        reaches below) or the stroke's bottom.
    cycles : int
        Cycles played; the last is evaluated.
    input : str, optional
        On a plant: ``"feedforward_V"`` or ``"reference"`` (default by ``plant.feedback``). From a
        recording: the signal the loop is of (default ``"voltage"`` where recorded, else ``"reference"``).
    output : str
        ``"actual"`` (measured) or ``"true"`` where the plant gives it.
    skip_s : float
        From a recording: the start left out, s.
    seed : int, optional
        On a plant: ``plant.reset(seed)`` first.
    """
    if is_recording(source):
        return _from_recording(source, input, output, skip_s)
    plant = require_plant(source, "hysteresis_loops")
    driven = _driven_input(plant, input)
    if int(cycles) != cycles or cycles < 2:
        raise ConfigError(f"cycles must be a whole number >= 2 (the first from rest is not evaluated), got {cycles!r}")
    lo, hi = plant.limits.voltage_V if driven == FEEDFORWARD else plant.limits.stroke_um
    rest = (max(0.0, lo) if driven == FEEDFORWARD else lo) if start is None else float(start)
    spans = (hi - rest,) if amplitudes is None else tuple(float(a) for a in amplitudes)
    if not lo <= rest <= hi or any(not (a > 0 and rest + a <= hi) for a in spans):
        raise ConfigError(
            f"loops from {rest:g} of amplitudes {list(spans)} leave the range [{lo:g}, {hi:g}] the plant declares "
            f"for its {driven}; choose start and amplitudes inside it"
        )
    if not frequencies_hz or any(not (math.isfinite(f) and 0 < f < 0.5 / plant.dt) for f in frequencies_hz):
        raise ConfigError(f"frequencies_hz must be positive and below Nyquist, got {frequencies_hz!r}")
    reset_if(plant, seed)
    held = float(np.clip(0.0, *plant.limits.stroke_um))
    loops = []
    for frequency in frequencies_hz:
        per = int(round(1.0 / frequency / plant.dt))
        t = np.arange(cycles * per) * plant.dt
        for amplitude in spans:
            u = rest + amplitude * 0.5 * (1 - np.cos(2 * math.pi * frequency * t))
            if driven == FEEDFORWARD:
                run = plant.run(np.full(t.size, held), feedforward_V=u)
            else:
                run = plant.run(u)
            last = slice((cycles - 1) * per, None)
            name = "voltage" if driven == FEEDFORWARD else REFERENCE
            loops.append(_loop(name, output, frequency, amplitude, u[last].copy(), np.array(run[output][last])))
    return HysteresisLoops(tuple(loops))


def _from_recording(recording: Trajectory, input: str | None, output: str, skip_s: float) -> HysteresisLoops:
    name = input or ("voltage" if "voltage" in recording else REFERENCE)
    rec = recording.skip(skip_s)
    u = recorded(rec, name, "a hysteresis loop").copy()
    y = recorded(rec, output, "a hysteresis loop").copy()
    return HysteresisLoops((_loop(name, output, math.nan, float(np.ptp(u)), u, y),))
