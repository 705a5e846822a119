"""Characterise any loop: step, frequency response with coherence, hysteresis, repeatability, disturbance rejection.

Each function takes a plant (anything that follows :class:`piezotrack.plant.Plant`: the twin, a
:class:`~piezotrack.deploy.rig.RigPlant` subclass for a rig, your own class; only ``dt``, ``limits``,
``inputs``, ``feedback``, ``reset``, ``run`` and ``run_batch`` are used) or a recording (a
:class:`~piezotrack.trajectory.Trajectory` with ``reference`` and ``actual``, optionally ``desired``,
``voltage``, ``true``: what :func:`piezotrack.io.read_trajectory` reads from a CSV, ``.mat``, ``.npz`` or
HDF5 file). Each returns a frozen result in the manner of python-control's ``TimeResponseData`` and
``FrequencyResponseData``: the data, summary properties, ``to_dict()`` (JSON-ready figures),
``summary()`` (one line) and ``plot(ax=None)``, which draws it with matplotlib (a new Agg figure when no
axes are given).

* :func:`step_response` -> :class:`StepResponse`: on a plant, or from a recording with a step;
* :func:`frequency_response` -> :class:`FrequencyResponseData`: on a plant (a multisine, optionally
  through a compensator), or from a recording (the H1 estimate, Welch);
* :func:`hysteresis_loops` -> :class:`HysteresisLoops` (of :class:`HysteresisLoop`): on a plant (open
  loop: its voltage; closed: its reference), or from a recording (its voltage or reference);
* :func:`repeatability_test` -> :class:`RepeatabilityTest`: a plant and a reference, or recordings of
  one reference;
* :func:`disturbance_rejection` -> :class:`DisturbanceRejection`: a plant that declares a disturbance
  input.

:func:`multisine_excitation` gives the multisine to play on a rig and record for
:func:`frequency_response`. ``piezotrack characterize`` is the command line of the frequency response;
``piezotrack feasibility`` (:mod:`piezotrack.experiments.feasibility`) runs the paper's checks through
these functions.

Examples
--------
A first-order loop with a 40 Hz corner, written as a rig in a few lines:

>>> import numpy as np
>>> from scipy.signal import lfilter
>>> from piezotrack.deploy.rig import RigPlant
>>> from piezotrack.plant import PlantLimits
>>> class Lag(RigPlant):
...     def play(self, reference):
...         pole = np.exp(-2 * np.pi * 40.0 * self.dt)
...         return lfilter([1 - pole], [1, -pole], reference, zi=[pole * reference[0]])[0]
>>> rig = Lag(dt=1e-4, limits=PlantLimits(stroke_um=(0.0, 60.0)))
>>> round(frequency_response(rig).bandwidth_hz)
40
>>> step = step_response(rig)  # rising at the declared 5000 µm/s: a 4 ms ramp, then the lag
>>> round(step.settling_time_s, 3), round(step.overshoot_percent, 1)
(0.018, 0.0)
"""

from piezotrack.characterize.disturbance import DisturbanceRejection, disturbance_inputs, disturbance_rejection
from piezotrack.characterize.frequency import FrequencyResponseData, frequency_response, multisine_excitation
from piezotrack.characterize.hysteresis import HysteresisLoop, HysteresisLoops, hysteresis_loops
from piezotrack.characterize.repeatability import RepeatabilityTest, repeatability_test
from piezotrack.characterize.step import StepResponse, step_response

__all__ = [
    "DisturbanceRejection",
    "FrequencyResponseData",
    "HysteresisLoop",
    "HysteresisLoops",
    "RepeatabilityTest",
    "StepResponse",
    "disturbance_inputs",
    "disturbance_rejection",
    "frequency_response",
    "hysteresis_loops",
    "multisine_excitation",
    "repeatability_test",
    "step_response",
]
