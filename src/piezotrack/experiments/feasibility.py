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
    (:func:`piezotrack.analysis.frequency_response.measure`) gives the closed loop's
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

from piezotrack.analysis import frequency_response
from piezotrack.analysis.frequency_response import FrequencyResponse
from piezotrack.analysis.metrics import Repeatability, TrackingErrors, repeatability, tracking_errors
from piezotrack.analysis.response_metrics import loop_width, recovery_time, settling_time
from piezotrack.baselines.pid import PID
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


def _moving_average(x: np.ndarray, n: int) -> np.ndarray:
    """Centred moving average over ``n`` samples (shorter windows at the ends)."""
    kernel = np.ones(n)
    total = np.convolve(x, kernel, mode="same")
    count = np.convolve(np.ones_like(x), kernel, mode="same")
    return total / count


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
class OpenLoopHysteresis:
    """The open-loop voltage-to-position loop (check b).

    Attributes
    ----------
    frequency_hz : float
    voltage_V, position_um : ndarray of shape (n,)
        The evaluated (last) cycle; the true position.
    width_um : float
        Largest vertical width of the loop, µm.
    width_at_V : float
        Voltage where it is largest, V.
    span_um : float
        Position span over the cycle, µm.
    width_percent : float
        ``100 * width_um / span_um``.
    """

    frequency_hz: float
    voltage_V: np.ndarray
    position_um: np.ndarray
    width_um: float
    width_at_V: float
    span_um: float
    width_percent: float


@dataclasses.dataclass(frozen=True, eq=False)
class StepResponse:
    """A closed-loop reference step (check c).

    Attributes
    ----------
    time_s, reference_um, actual_um, true_um : ndarray of shape (n,)
    start_um, end_um, t_step_s : float
        The step.
    band_fraction : float
        Settling band as a fraction of the step height (0.02).
    settling_time_s : float
        On the true position, s (inf if it never settles).
    settling_time_measured_s : float
        The same on the measured (noisy) output, s.
    """

    time_s: np.ndarray
    reference_um: np.ndarray
    actual_um: np.ndarray
    true_um: np.ndarray
    start_um: float
    end_um: float
    t_step_s: float
    band_fraction: float
    settling_time_s: float
    settling_time_measured_s: float


@dataclasses.dataclass(frozen=True, eq=False)
class DisturbanceRejection:
    """A voltage disturbance step while holding a position (check d).

    Attributes
    ----------
    time_s, actual_um, true_um : ndarray of shape (n,)
    hold_um, disturbance_V, t_onset_s : float
        The set point, the disturbance step and when it starts.
    deviation_um, filtered_um : ndarray of shape (n,)
        Measured deviation from the set point and its centred moving average.
    filter_s : float
        Length of that moving average, s.
    noise_rms_um : float
        RMS of the filtered deviation over the second before the onset, µm.
    band_um : float
        ``band_factor * noise_rms_um``.
    band_factor, hold_s : float
        The recovery criterion (see :func:`recovery_time`).
    peak_deviation_um : float
        Largest ``|filtered deviation|`` after the onset, µm.
    peak_deviation_true_um : float
        Largest ``|true position - set point|`` after the onset, µm.
    recovery_time_s : float
        s (inf if it does not recover).
    """

    time_s: np.ndarray
    actual_um: np.ndarray
    true_um: np.ndarray
    hold_um: float
    disturbance_V: float
    t_onset_s: float
    deviation_um: np.ndarray
    filtered_um: np.ndarray
    filter_s: float
    noise_rms_um: float
    band_um: float
    band_factor: float
    hold_s: float
    peak_deviation_um: float
    peak_deviation_true_um: float
    recovery_time_s: float


@dataclasses.dataclass(frozen=True, eq=False)
class RepeatabilityTest:
    """Repeated runs of one random NURBS reference (check e).

    Attributes
    ----------
    time_s, reference_um : ndarray of shape (n,)
    actual_um : ndarray of shape (n_repeats, n)
        The measured output of each run.
    stats : Repeatability
        Eqs. 13–14 over time and their summaries.
    """

    time_s: np.ndarray
    reference_um: np.ndarray
    actual_um: np.ndarray
    stats: Repeatability

    @property
    def p99_repetition_error_um(self) -> float:
        """99th percentile over time of the repetition error, µm."""
        return float(np.percentile(self.stats.repetition_error_um, 99))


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
    frequency : FrequencyResponse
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
    frequency: FrequencyResponse

    def in_bandwidths(self, frequency_hz: float) -> float:
        """``frequency_hz`` as a multiple of the measured closed-loop bandwidth (NaN if not reached)."""
        return float(frequency_hz) / self.frequency.bandwidth_hz


# --------------------------------------------------------------------------- checks


def _plant(config: PlantConfig, seed: int, **sections: object) -> TwinPlant:
    plant = TwinPlant(config.replace(**sections) if sections else config)
    plant.reset(seed=seed)
    return plant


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


def open_loop_hysteresis(
    config: PlantConfig,
    *,
    seed: int = 0,
    frequency_hz: float = 1.0,
    cycles: int = 3,
    v_low: float = 0.0,
    v_high: float = 150.0,
) -> OpenLoopHysteresis:
    """Check (b): the open-loop loop of a ``v_low``–``v_high`` raised cosine voltage.

    The plant starts at rest at ``v_low`` (virgin); the last of ``cycles``
    cycles is evaluated on the true position.
    """
    plant = _plant(config, seed, controller={"kind": "open"})
    per = int(round(1.0 / frequency_hz / plant.dt))
    t = np.arange(cycles * per) * plant.dt
    u = v_low + (v_high - v_low) * 0.5 * (1 - np.cos(2 * math.pi * frequency_hz * t))
    run = plant.run(np.zeros(t.size), feedforward_V=u)
    sl = slice((cycles - 1) * per, None)
    volt, pos = u[sl].copy(), run["true"][sl].copy()
    width, at = loop_width(volt, pos)
    span = float(pos.max() - pos.min())
    _frozen(volt, pos)
    return OpenLoopHysteresis(float(frequency_hz), volt, pos, width, at, span, 100 * width / span)


def step_response(
    config: PlantConfig,
    *,
    seed: int = 0,
    start_um: float = 20.0,
    end_um: float = 40.0,
    t_step_s: float = 0.05,
    duration_s: float = 0.25,
    band_fraction: float = 0.02,
) -> StepResponse:
    """Check (c): a reference step and its settling time (see the module notes)."""
    plant = _plant(config, seed)
    t = np.arange(int(round(duration_s / plant.dt))) * plant.dt
    ref = np.where(t < t_step_s, start_um, end_um)
    run = plant.run(ref, check_speed=False)  # a deliberate step, faster than the speed limit
    band = band_fraction * abs(end_um - start_um)
    true, actual = run["true"], run["actual"]
    settle = settling_time(t, true, t_step=t_step_s, target=end_um, band=band)
    settle_meas = settling_time(t, actual, t_step=t_step_s, target=end_um, band=band)
    arrays = (t, ref, actual.copy(), true.copy())
    _frozen(*arrays)
    return StepResponse(
        *arrays, float(start_um), float(end_um), float(t_step_s), float(band_fraction), settle, settle_meas
    )


def disturbance_rejection(
    config: PlantConfig,
    *,
    seed: int = 0,
    hold_um: float = 30.0,
    disturbance_V: float = 1.5,
    t_onset_s: float = 2.0,
    duration_s: float = 2.5,
    filter_s: float = 1e-3,
    band_factor: float = 3.0,
    hold_s: float = 5e-3,
) -> DisturbanceRejection:
    """Check (d): a voltage disturbance step while holding ``hold_um`` (module notes)."""
    if not 1.0 <= t_onset_s < duration_s:
        raise ConfigError(
            f"t_onset_s must leave at least 1 s before it (noise level) and some time after it "
            f"within duration_s={duration_s}, got {t_onset_s}"
        )
    plant = _plant(config, seed)
    t = np.arange(int(round(duration_s / plant.dt))) * plant.dt
    dist = np.where(t >= t_onset_s, disturbance_V, 0.0)
    run = plant.run(np.full(t.size, hold_um), disturbance_V=dist)
    actual, true = run["actual"].copy(), run["true"].copy()
    deviation = actual - hold_um
    filtered = _moving_average(deviation, max(1, int(round(filter_s / plant.dt))))
    before = (t >= t_onset_s - 1.0) & (t < t_onset_s - filter_s)
    noise = float(np.sqrt(np.mean(filtered[before] ** 2)))
    band = band_factor * noise
    after = t >= t_onset_s
    recovery = recovery_time(t, filtered, t_onset=t_onset_s, band=band, hold_s=hold_s)
    arrays = (t, actual, true, deviation, filtered)
    _frozen(*arrays)
    return DisturbanceRejection(
        time_s=t,
        actual_um=actual,
        true_um=true,
        hold_um=float(hold_um),
        disturbance_V=float(disturbance_V),
        t_onset_s=float(t_onset_s),
        deviation_um=deviation,
        filtered_um=filtered,
        filter_s=float(filter_s),
        noise_rms_um=noise,
        band_um=band,
        band_factor=float(band_factor),
        hold_s=float(hold_s),
        peak_deviation_um=float(np.abs(filtered[after]).max()),
        peak_deviation_true_um=float(np.abs(true[after] - hold_um).max()),
        recovery_time_s=recovery,
    )


def repeatability_test(
    config: PlantConfig, *, seed: int = 0, reference_seed: int = 0, n_repeats: int = 20, duration_s: float = 2.0
) -> RepeatabilityTest:
    """Check (e): ``n_repeats`` runs of one random NURBS reference (paper Eq. 11).

    The reference stays in the nominal 0–60 µm range (or the plant's stroke,
    if narrower); the runs differ only in their sensor noise.
    """
    if int(n_repeats) != n_repeats or n_repeats < 2:
        raise ConfigError(f"n_repeats must be a whole number >= 2, got {n_repeats!r}")
    lim = config.limits
    stroke = (max(0.0, lim.stroke_min_um), min(DATASHEET["stroke_um"], lim.stroke_max_um))
    spec = NurbsSpec(duration_s=duration_s, rate_hz=config.sampling.rate_hz, limits=TrajectoryLimits(stroke_um=stroke))
    reference = random_nurbs(spec, seed=reference_seed)[0]
    plant = _plant(config, seed)
    runs = plant.run_batch(np.tile(reference, (int(n_repeats), 1)))
    actual = np.stack([r["actual"] for r in runs])
    t = np.arange(reference.size) * plant.dt
    _frozen(t, reference, actual)
    return RepeatabilityTest(t, reference, actual, repeatability(actual))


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
    frequency = frequency_response.measure(_plant(config, seeds[0] + 1))
    done(STAGES[5])
    log.info("feasibility checks done (seed %d)", seed)
    return FeasibilityResult(config, int(seed), sines, open_loop, step, disturbance, repeat, frequency)
