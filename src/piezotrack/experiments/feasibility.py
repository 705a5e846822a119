"""The paper's closed-loop feasibility checks (its Sec. 4.2), run on the twin.

Before a learned reference modifier can work offline, the closed loop it sits
in must be worth modifying: hysteretic but stable, quick, disturbance
rejecting and repeatable. :func:`run_feasibility` measures five things on a
:class:`~piezotrack.twin.TwinPlant` and returns them as one frozen
:class:`FeasibilityResult`;
:func:`~piezotrack.experiments.feasibility_report.feasibility_figures` draws
them and :func:`~piezotrack.experiments.feasibility_report.summary_markdown`
writes them beside the paper's and the datasheet's figures. Nothing here
writes files; ``piezotrack feasibility`` does.

This is a preset over :mod:`piezotrack.characterize`, which runs the same
characterisations on any plant or recording: checks (b) to (f) are its
functions, played on the twin with the paper's settings and seeds.

The checks
----------
(a) **Closed-loop hysteresis** (paper Fig. 5): plain PI tracking of
    ``30 + 30 sin(w t)`` µm at 5, 15, 30 and 50 rad/s. The first period is
    skipped and the next three are evaluated; the figure is the RMS tracking
    error of the measured output (Eq. 19), compared with the paper's PID row of
    Table 3.
(b) **Open-loop hysteresis width**: the controller off, a 0–150 V raised
    cosine voltage at 1 Hz (three cycles from rest, the last one evaluated).
    The width is the largest vertical distance between the descending and the
    ascending branch of the true (noise-free) position against the voltage,
    as a percentage of the position span over that cycle (:func:`~piezotrack.analysis.response_metrics.loop_width`).
(c) **Step settling**: a reference step 20 -> 40 µm; the 2 % settling time is
    the time from the step after which the true position stays within 2 % of
    the step height of the target (:func:`~piezotrack.analysis.response_metrics.settling_time`). The datasheet
    quotes a 15 ms step response time.
(d) **Disturbance rejection** (Fig. 9): holding 30 µm, a 1.5 V voltage step
    is added to the controller output at t = 2 s. The measured deviation from
    30 µm is smoothed by a centred 1 ms moving average; its noise level is the
    RMS of that filtered deviation over the second before the step, and the
    recovery time is the time from the step until the filtered deviation
    re-enters a band of 3 times that noise level after its peak and then
    stays inside for 5 ms (:func:`~piezotrack.analysis.response_metrics.recovery_time`). The paper reports about
    30 ms.
(e) **Repeatability** (Fig. 10): one random NURBS reference (paper Eq. 11)
    played 20 times with different sensor noise; the variance (Eq. 14) and
    repetition error (Eq. 13) of the measured output over time
    (:func:`piezotrack.analysis.metrics.repeatability`). The paper reports a variance
    around 3e-3 µm² and repetition errors mostly below 0.3 µm.
(f) **Frequency response** (beyond the paper): a multisine around mid-stroke
    (:func:`piezotrack.characterize.frequency_response`) gives the closed loop's
    magnitude and phase from reference to measured position and its -3 dB
    bandwidth; the report states each test frequency as a multiple of it.

Seeding: one ``seed`` fixes everything; each check draws its own plant seed
from it (``SeedSequence(seed).generate_state``), and the NURBS reference its
own, so no two checks share a noise stream.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from piezotrack import characterize
from piezotrack.analysis.metrics import TrackingErrors, tracking_errors
from piezotrack.analysis.response_metrics import loop_width, recovery_time, settling_time
from piezotrack.baselines.pid import PID
from piezotrack.characterize import (
    DisturbanceRejection,
    FrequencyResponseData,
    HysteresisLoop,
    RepeatabilityTest,
    StepResponse,
)
from piezotrack.errors import ConfigError
from piezotrack.experiments import paper
from piezotrack.experiments.plant_scale import scale_position
from piezotrack.trajectories import NurbsSpec, TrajectoryLimits, random_nurbs
from piezotrack.trajectory import Trajectory
from piezotrack.twin import PlantConfig, TwinPlant

__all__ = [
    "DATASHEET",
    "PAPER",
    "TWIN_REFERENCE",
    "DisturbanceRejection",
    "FeasibilityResult",
    "OpenLoopHysteresis",
    "RepeatabilityTest",
    "SineTracking",
    "StepResponse",
    "closed_loop_hysteresis",
    "disturbance_rejection",
    "loop_width",
    "open_loop_hysteresis",
    "recovery_time",
    "repeatability_test",
    "run_feasibility",
    "settling_time",
    "step_response",
]

log = logging.getLogger(__name__)

#: The seed paper's figures: PID erms of Table 3 (µm, by w in rad/s), the disturbance
#: recovery time of Fig. 9 (s), the variance (µm²) and repetition error (µm) of Fig. 10.
PAPER: Mapping[str, object] = {"pid_erms_um": paper.pid_erms_um(), **paper.FEASIBILITY}
#: The actuator's datasheet (paper Table 1): step response time, s.
DATASHEET: Mapping[str, float] = paper.DATASHEET
#: What the reference twin was checked to give (TWIN.md), for the summary.
TWIN_REFERENCE: Mapping[str, object] = {
    "pi_erms_um": {5.0: 0.379, 15.0: 1.139, 30.0: 2.284, 50.0: 3.792},
    "open_loop_width_percent": 13.0,
    "settling_s": 0.013,
    "recovery_s": 0.010,
    "variance_um2": 2.3e-3,
    "repetition_error_um": 0.20,
}

OMEGAS_RAD_S: tuple[float, ...] = paper.SINE_OMEGAS_RAD_S


def _frozen(*arrays: np.ndarray) -> None:
    for arr in arrays:
        arr.setflags(write=False)


# --------------------------------------------------------------------------- results


@dataclasses.dataclass(frozen=True, eq=False)
class SineTracking:
    """PI tracking of ``30 + 30 sin(w t)`` µm over the evaluation window (check a).

    Attributes
    ----------
    omega_rad_s : float
    time_s, desired_um, actual_um : ndarray of shape (n,)
        The evaluated three periods (the first period skipped); ``actual`` is
        the measured output.
    errors : TrackingErrors
        Eqs. 18–20 of ``actual`` against ``desired``.
    """

    omega_rad_s: float
    time_s: np.ndarray
    desired_um: np.ndarray
    actual_um: np.ndarray
    errors: TrackingErrors


@dataclasses.dataclass(frozen=True, eq=False)
class OpenLoopHysteresis(HysteresisLoop):
    """The open-loop voltage-to-position loop (check b): a :class:`~piezotrack.characterize.HysteresisLoop`
    of the voltage and the true position, under the names of a voltage loop.

    Attributes
    ----------
    voltage_V, position_um : ndarray of shape (n,)
        The evaluated (last) cycle (``input``, ``output_um``).
    width_at_V : float
        Voltage where the loop is widest, V (``width_at``).
    """

    @property
    def voltage_V(self) -> np.ndarray:
        return self.input

    @property
    def position_um(self) -> np.ndarray:
        return self.output_um

    @property
    def width_at_V(self) -> float:
        return self.width_at


@dataclasses.dataclass(frozen=True, eq=False)
class FeasibilityResult:
    """Everything :func:`run_feasibility` measured.

    Attributes
    ----------
    config : PlantConfig
        The plant the checks ran on.
    seed : int
    sines : tuple of SineTracking
        Check (a), one per frequency.
    open_loop : OpenLoopHysteresis
        Check (b).
    step : StepResponse
        Check (c).
    disturbance : DisturbanceRejection
        Check (d).
    repeat : RepeatabilityTest
        Check (e).
    frequency : FrequencyResponseData
        Check (f): the closed loop's frequency response (reference to
        measured position, a multisine) and its -3 dB bandwidth.
    """

    config: PlantConfig
    seed: int
    sines: tuple[SineTracking, ...]
    open_loop: OpenLoopHysteresis
    step: StepResponse
    disturbance: DisturbanceRejection
    repeat: RepeatabilityTest
    frequency: FrequencyResponseData

    def in_bandwidths(self, frequency_hz: float) -> float:
        """``frequency_hz`` as a multiple of the measured closed-loop bandwidth (NaN if not reached)."""
        return float(frequency_hz) / self.frequency.bandwidth_hz


# --------------------------------------------------------------------------- checks


class _SteppingTwin(TwinPlant):
    """The twin with its speed check off: the step test plays a jump, faster than any declared speed."""

    def run(self, reference: np.ndarray | Trajectory, **inputs: np.ndarray) -> Trajectory:
        return super().run(reference, check_speed=False, **inputs)


def _plant(config: PlantConfig, seed: int, plant: type[TwinPlant] = TwinPlant, **sections: object) -> TwinPlant:
    twin = plant(config.replace(**sections) if sections else config)
    twin.reset(seed=seed)
    return twin


def closed_loop_hysteresis(
    config: PlantConfig, *, seed: int = 0, omegas_rad_s: Sequence[float] = OMEGAS_RAD_S, periods: int = 3
) -> tuple[SineTracking, ...]:
    """Check (a): PI tracking of ``30 + 30 sin(w t)`` µm, one run per ``w``.

    Each run lasts ``periods + 1`` periods from rest at 30 µm; the first is
    skipped and the tracking errors are of the measured output over the rest.
    Every run starts from ``reset(seed)``, so a frequency's figure does not
    depend on which others are run.
    """
    if not omegas_rad_s or any(not (math.isfinite(w) and w > 0) for w in omegas_rad_s):
        raise ConfigError(f"omegas_rad_s must be positive angular frequencies, rad/s, got {omegas_rad_s!r}")
    plant = _plant(config, seed)
    out = []
    for w in omegas_rad_s:
        plant.reset(seed=seed)
        period = int(round(2 * math.pi / w / plant.dt))
        t = np.arange((periods + 1) * period) * plant.dt
        yd = scale_position(30.0 + 30.0 * np.sin(w * t), config)  # the paper's sine on the plant's stroke
        run = PID().fit(plant).track(plant, Trajectory(plant.dt, {"desired": yd}))
        sl = slice(period, None)
        errors = tracking_errors(yd[sl], run["actual"][sl])
        arrays = (t[sl].copy(), yd[sl].copy(), run["actual"][sl].copy())
        _frozen(*arrays)
        out.append(SineTracking(float(w), *arrays, errors))
    return tuple(out)


def open_loop_hysteresis(config: PlantConfig, *, seed: int = 0) -> OpenLoopHysteresis:
    """Check (b): the open-loop loop of a 0–150 V raised cosine voltage at 1 Hz.

    The plant starts at rest at 0 V (virgin); the last of three cycles is evaluated on
    the true position (:func:`piezotrack.characterize.hysteresis_loops` on the twin with
    its controller off).
    """
    plant = _plant(config, seed, controller={"kind": "open"})
    (loop,) = characterize.hysteresis_loops(
        plant, amplitudes=(150.0,), frequencies_hz=(1.0,), start=0.0, cycles=3, output="true"
    ).loops
    return OpenLoopHysteresis(**{f.name: getattr(loop, f.name) for f in dataclasses.fields(loop)})


def step_response(config: PlantConfig, *, seed: int = 0, start_um: float = 20.0, end_um: float = 40.0) -> StepResponse:
    """Check (c): a reference step (a jump in one sample) and its 2 % settling time
    (:func:`piezotrack.characterize.step_response` with its other defaults; see the module notes)."""
    return characterize.step_response(
        _plant(config, seed, _SteppingTwin), start_um=start_um, end_um=end_um, slew_limited=False
    )


def disturbance_rejection(config: PlantConfig, *, seed: int = 0, hold_um: float = 30.0) -> DisturbanceRejection:
    """Check (d): a 1.5 V disturbance step on ``disturbance_V`` while holding ``hold_um``
    (:func:`piezotrack.characterize.disturbance_rejection` with its other defaults; module notes)."""
    return characterize.disturbance_rejection(_plant(config, seed), hold_um=hold_um, input="disturbance_V")


def repeatability_test(
    config: PlantConfig, *, seed: int = 0, reference_seed: int = 0, n_repeats: int = 20, duration_s: float = 2.0
) -> RepeatabilityTest:
    """Check (e): ``n_repeats`` runs of one random NURBS reference (paper Eq. 11;
    :func:`piezotrack.characterize.repeatability_test`).

    The reference stays in the nominal 0–60 µm range (or the plant's stroke,
    if narrower); the runs differ only in their sensor noise.
    """
    lim = config.limits
    stroke = (max(0.0, lim.stroke_min_um), min(DATASHEET["stroke_um"], lim.stroke_max_um))
    spec = NurbsSpec(duration_s=duration_s, rate_hz=config.sampling.rate_hz, limits=TrajectoryLimits(stroke_um=stroke))
    reference = random_nurbs(spec, seed=reference_seed)[0]
    return characterize.repeatability_test(_plant(config, seed), reference, n_repeats=n_repeats)


STAGES: tuple[str, ...] = (
    "closed-loop hysteresis",
    "open-loop hysteresis",
    "step settling",
    "disturbance rejection",
    "repeatability",
    "frequency response",
)


def run_feasibility(
    config: PlantConfig | None = None,
    *,
    seed: int = 0,
    n_repeats: int = 20,
    omegas_rad_s: Sequence[float] = OMEGAS_RAD_S,
    repeat_duration_s: float = 2.0,
    on_stage: Callable[[str], None] | None = None,
) -> FeasibilityResult:
    """Run the six checks of the module notes on the twin of ``config``.

    Parameters
    ----------
    config : PlantConfig, optional
        The twin (default: the reference twin). Its controller must be a
        feedback law (``pi`` or ``pismc``); check (b) switches it off itself.
    seed : int
        Fixes every noise stream and the NURBS reference.
    n_repeats : int
        Runs in the repeatability check (the paper: 20).
    omegas_rad_s : sequence of float
        Frequencies of check (a), rad/s.
    repeat_duration_s : float
        Length of the repeatability reference, s.
    on_stage : callable, optional
        Called with each name of :data:`STAGES` when that check is done
        (a progress bar's hook).

    Returns
    -------
    FeasibilityResult
    """
    config = config or PlantConfig()
    if config.controller.kind == "open":
        raise ConfigError(
            "controller.kind: the feasibility checks are of the closed loop; set it to 'pi' (or 'pismc'), not 'open'"
        )
    if int(seed) != seed or seed < 0:
        raise ConfigError(f"seed must be a whole number >= 0, got {seed!r}")
    seeds = [int(s) for s in np.random.SeedSequence(int(seed)).generate_state(6, dtype=np.uint64)]
    done = on_stage or (lambda name: None)

    sines = closed_loop_hysteresis(config, seed=seeds[0], omegas_rad_s=omegas_rad_s)
    done(STAGES[0])
    open_loop = open_loop_hysteresis(config, seed=seeds[1])
    done(STAGES[1])
    on_stroke = [float(scale_position(x, config)) for x in (20.0, 40.0, 30.0)]  # the paper's positions, scaled
    step = step_response(config, seed=seeds[2], start_um=on_stroke[0], end_um=on_stroke[1])
    done(STAGES[2])
    disturbance = disturbance_rejection(config, seed=seeds[3], hold_um=on_stroke[2])
    done(STAGES[3])
    repeat = repeatability_test(
        config, seed=seeds[4], reference_seed=seeds[5], n_repeats=n_repeats, duration_s=repeat_duration_s
    )
    done(STAGES[4])
    frequency = characterize.frequency_response(_plant(config, seeds[0] + 1))
    done(STAGES[5])
    log.info("feasibility checks done (seed %d)", seed)
    return FeasibilityResult(config, int(seed), sines, open_loop, step, disturbance, repeat, frequency)
