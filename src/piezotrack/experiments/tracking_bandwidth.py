"""Tracking at and above the closed loop's bandwidth: erms (% of the desired rms) against frequency.

The tests (:func:`bandwidth_tests`): sines ``30 + 10 sin(2 pi f t)`` µm at f = 8, 20, 50,
75 Hz and ``30 + 5 sin(2 pi f t)`` µm at 100 and 150 Hz, the same frequencies at 2 µm,
the paper's sines ``30 + 30 sin(w t)`` µm at w = 5, 15, 30, 50 rad/s, and band-limited
random trajectories (flat spectrum to 20, 50 and 100 Hz, 5 µm peak) from seeds that no
training excitation draws. :func:`run_tests` plays each with every method on the plant
and scores the true position: erms as a percentage of the desired motion's rms about its
mean (:func:`erms_percent`), the first ``max(0.5 s, one period)`` not scored
(:data:`SETTLE_S`; the paper's sines skip their first period), each
frequency also in multiples of the loop's measured -3 dB bandwidth
(:func:`piezotrack.analysis.frequency_response.measure`), and whether the test lies outside the
Closed-LSTM's training envelope. :func:`figure` draws it, :func:`table_text` and
:func:`table_markdown` tabulate it.

The plant is the ``reference_fast`` preset (:func:`fast_plant_config`): the reference
twin's physics with the declared speed and acceleration its physics allows. The fast
Closed-LSTM is trained as the command line's fast-tracking flow does::

    piezotrack excite --out fast.npz --bandwidth-hz 200 --amplitude-um 2:10 --plant reference_fast
    piezotrack train --data fast.npz --out fast.ptk --model-rate 2000 --window 6,6 --interpolation cubic

:func:`fast_references`, :func:`fast_recordings` and :func:`fast_estimator` do the same
in-process (same references, same twin noise, same estimator settings) for
``piezotrack reproduce``.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from piezotrack.analysis.frequency_response import FrequencyResponse, measure
from piezotrack.errors import ConfigError
from piezotrack.experiments.figures import display_name, finish_figure, label, method_color, new_figure, plain_log_ticks
from piezotrack.learn.defaults import default_stroke
from piezotrack.trajectories import bandlimited
from piezotrack.trajectories.excitation import (
    BandwidthRequest,
    bandwidth_references,
    default_velocity,
    limit_options,
    record,
    training_range,
)
from piezotrack.trajectory import Trajectory
from piezotrack.twin import PlantConfig, TwinPlant

log = logging.getLogger(__name__)

__all__ = [
    "BANDS_HZ",
    "FAST_AMPLITUDE_UM",
    "FAST_BANDWIDTH_HZ",
    "FAST_INTERPOLATION",
    "FAST_MODEL_RATE_HZ",
    "FAST_PRESET",
    "FAST_WINDOW_MS",
    "FIGURE_PANELS",
    "COMPARED",
    "BandwidthRow",
    "BandwidthTest",
    "TrackingBandwidth",
    "bandwidth_tests",
    "erms_percent",
    "fast_estimator",
    "fast_plant_config",
    "fast_recordings",
    "fast_references",
    "figure",
    "loop_magnitude",
    "run_tests",
    "table_markdown",
    "table_text",
]

#: The preset the tests run on and the fast Closed-LSTM is trained on.
FAST_PRESET = "reference_fast"
#: (frequency Hz, amplitude µm) of the sines: the issue's five, the paper's 8 Hz.
SINES: tuple[tuple[float, float], ...] = (
    (8.0, 10.0),
    (20.0, 10.0),
    (50.0, 10.0),
    (75.0, 10.0),
    (100.0, 5.0),
    (150.0, 5.0),
)
#: The second amplitude of every sine, µm.
SMALL_UM = 2.0
#: Band edges of the band-limited random tests, Hz, and their peak amplitude, µm.
BANDS_HZ: tuple[float, ...] = (20.0, 50.0, 100.0)
BAND_AMPLITUDE_UM = 5.0
#: Seeds of the band-limited tests: far from those the excitation draws (SeedSequence spawns).
TEST_SEED = 9_000
#: The paper's sines 30 + 30 sin(w t) µm, rad/s (first period skipped, three scored).
PAPER_OMEGAS: tuple[float, ...] = (5.0, 15.0, 30.0, 50.0)
#: Centre of every test, µm.
CENTRE_UM = 30.0
#: Start of every fast test not scored, s. The twin's hysteresis starts virgin, and its first
#: excursions from that state follow a curve no model trained on running data knows: on the fast
#: model of seed 0 the 50 Hz band-limited test erred by 0.1 um rms in its first 0.4 s and by
#: 0.01-0.015 um after it, with the sensor noise on or off. A stage in use is not virgin (on the
#: twin, 2 s at rest with its sensor noise fed back removed the start error). It was 0.1 s before that was found.
SETTLE_S = 0.5
#: Scored length of a sine (at least three periods), and of a band-limited test, s.
SCORED_S = 0.5
BAND_SCORED_S = 1.5
#: The methods compared, by the names tables show (registered as pid, pi_pismc, open_lstm, closed_lstm).
COMPARED: tuple[str, ...] = ("PID", "PI-PISMC", "Open-LSTM", "Closed-LSTM")

#: The fast-tracking flow's settings (excite --bandwidth-hz / --amplitude-um; train --model-rate,
#: --window in ms, --interpolation). The bandwidth asked for is a third above the fastest test
#: (150 Hz): asked for 150 Hz, the 5 um sine at 150 Hz was tracked to 1.82 / 2.99 / 2.24 % of
#: its rms (seeds 0, 1, 2); asked for 200 Hz, to 1.31-1.33 %, every other test of the issue's
#: list staying within 2 % (benchmarks/tracking_bandwidth_seeds.py, 2026-12-16).
FAST_BANDWIDTH_HZ = 200.0
FAST_AMPLITUDE_UM = (2.0, 10.0)
FAST_MODEL_RATE_HZ = 2000.0
FAST_WINDOW_MS = (6.0, 6.0)
FAST_INTERPOLATION = "cubic"
#: excite records in batches of this many trajectories (the twin's noise streams follow the batch).
RECORD_BATCH = 8


# --------------------------------------------------------------------------- tests


@dataclasses.dataclass(frozen=True, eq=False)
class BandwidthTest:
    """One desired trajectory of the benchmark.

    Attributes
    ----------
    name : str
        Its kind, e.g. ``"sine 10 µm"`` (one line of the figure per kind).
    frequency_hz : float
        Its frequency (the band edge of a band-limited one), Hz.
    desired : ndarray of shape (n,), µm
        At the plant's loop rate.
    skip_s : float
        Not scored at the start, s.
    """

    name: str
    frequency_hz: float
    desired: np.ndarray
    skip_s: float


def _sine(name: str, f: float, amplitude: float, rate_hz: float) -> BandwidthTest:
    period = 1.0 / f
    skip = max(SETTLE_S, period)
    t = np.arange(int(round((skip + max(SCORED_S, 3 * period)) * rate_hz))) / rate_hz
    return BandwidthTest(name, f, CENTRE_UM + amplitude * np.sin(2 * np.pi * f * t), skip)


def bandwidth_tests(rate_hz: float, *, short: bool = False) -> list[BandwidthTest]:
    """Every test at ``rate_hz`` (the plant's loop rate, Hz), in the order of the table.

    ``short``: two sines (20 and 150 Hz, first amplitude) and the 100 Hz band only, to
    check that a run works (its numbers say little).

    Examples
    --------
    >>> tests = bandwidth_tests(10_000.0)
    >>> len(tests), tests[0].name, tests[0].frequency_hz
    (19, 'sine 10 µm', 8.0)
    >>> [t.name for t in bandwidth_tests(10_000.0, short=True)]
    ['sine 10 µm', 'sine 5 µm', 'band-limited 5 µm']
    """
    if not (np.isfinite(rate_hz) and rate_hz > 0):
        raise ConfigError(f"rate_hz must be a positive number of Hz, got {rate_hz!r}")
    out = []
    sines = (SINES[1], SINES[-1]) if short else SINES
    for small in (False,) if short else (False, True):
        for f, a in sines:
            a = SMALL_UM if small else a
            out.append(_sine(f"sine {a:g} µm", f, a, rate_hz))
    for omega in () if short else PAPER_OMEGAS:
        period = 2 * np.pi / omega
        t = np.arange(int(round(4 * period * rate_hz))) / rate_hz
        out.append(BandwidthTest("paper sine 30 µm", omega / (2 * np.pi), CENTRE_UM + 30.0 * np.sin(omega * t), period))
    for i, band in enumerate(BANDS_HZ[-1:] if short else BANDS_HZ):
        i = len(BANDS_HZ) - 1 if short else i  # the same seed for the same band
        x = bandlimited(
            SETTLE_S + BAND_SCORED_S,
            rate_hz,
            bandwidth_hz=band,
            offset_um=CENTRE_UM,
            amplitude_um=BAND_AMPLITUDE_UM,
            seed=TEST_SEED + i,
        )
        out.append(BandwidthTest(f"band-limited {BAND_AMPLITUDE_UM:g} µm", band, x, SETTLE_S))
    return out


def erms_percent(desired: np.ndarray, true: np.ndarray, skip: int) -> float:
    """Rms of ``true - desired`` after ``skip`` samples, in % of the desired motion's rms about its mean.

    Examples
    --------
    >>> t = np.linspace(0, 1, 1001)
    >>> round(erms_percent(np.sin(2 * np.pi * t), 0.9 * np.sin(2 * np.pi * t), 0), 6)
    10.0
    """
    d = np.asarray(desired, float)[skip:]
    spread = float(np.std(d))
    if not spread > 0:
        raise ConfigError(
            "erms_percent: the desired trajectory does not move after the skipped samples, so "
            "there is no rms to scale by; give a moving desired trajectory or a smaller skip"
        )
    return float(100 * np.sqrt(np.mean((np.asarray(true, float)[skip:] - d) ** 2)) / spread)


# --------------------------------------------------------------------------- results


@dataclasses.dataclass(frozen=True)
class BandwidthRow:
    """One test's figures.

    Attributes
    ----------
    test : str
        The test's :attr:`BandwidthTest.name`.
    frequency_hz : float
        Its :attr:`BandwidthTest.frequency_hz`, Hz.
    per_bandwidth : float
        ``frequency_hz`` over the loop's measured -3 dB bandwidth.
    outside_envelope : bool
        The desired trajectory leaves the Closed-LSTM's training envelope (it extrapolates).
    erms_percent : dict of str to float
        True-position erms per method, % of the desired rms about its mean.
    erms_um : dict of str to float
        The same in µm.
    """

    test: str
    frequency_hz: float
    per_bandwidth: float
    outside_envelope: bool
    erms_percent: dict[str, float]
    erms_um: dict[str, float]


@dataclasses.dataclass(frozen=True)
class TrackingBandwidth:
    """What :func:`run_tests` measured.

    Attributes
    ----------
    bandwidth_hz : float
        The closed loop's (PI alone) measured -3 dB bandwidth, Hz.
    rows : tuple of BandwidthRow
    methods : tuple of str
    model : dict
        The Closed-LSTM's model rate (Hz), window (model steps), interpolation and envelope.
    """

    bandwidth_hz: float
    rows: tuple[BandwidthRow, ...]
    methods: tuple[str, ...]
    model: dict[str, Any]

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return {
            "bandwidth_hz": self.bandwidth_hz,
            "methods": list(self.methods),
            "model": self.model,
            "rows": [dataclasses.asdict(r) for r in self.rows],
        }


# --------------------------------------------------------------------------- the fast model


def fast_plant_config() -> PlantConfig:
    """The ``reference_fast`` preset's configuration."""
    from piezotrack.twin import presets

    return presets.load(FAST_PRESET)


def _plant(config: PlantConfig, seed: int) -> TwinPlant:
    plant = TwinPlant(config)
    plant.reset(seed=seed)
    return plant


def loop_magnitude(response: FrequencyResponse) -> Callable[[np.ndarray], np.ndarray]:
    """|T(f)| of a measured response, interpolated in log frequency (as ``excite --bandwidth-hz`` does)."""
    f = np.asarray(response.frequency_hz, float)
    mag = 10 ** (np.asarray(response.magnitude_db, float) / 20)
    return lambda x: np.interp(np.log(np.maximum(x, 1e-9)), np.log(f), mag)


def measure_loop(config: PlantConfig, seed: int) -> FrequencyResponse:
    """The closed loop's response on a twin of ``config`` whose noise is seeded by ``seed``."""
    response = measure(_plant(config, seed))
    log.info("closed loop measured: -3 dB at %.1f Hz", response.bandwidth_hz)
    return response


def fast_references(
    config: PlantConfig,
    count: int,
    duration_s: float,
    *,
    seed: int,
    response: FrequencyResponse | None = None,
    bandwidth_hz: float = FAST_BANDWIDTH_HZ,
    amplitude_um: tuple[float, float] = FAST_AMPLITUDE_UM,
) -> list[np.ndarray]:
    """The references ``piezotrack excite --bandwidth-hz 200 --amplitude-um 2:10 --seed SEED`` makes, µm.

    ``response``: the loop measured with ``seed`` (:func:`measure_loop`), measured here when not given.

    Raises
    ------
    ConfigError
        If the plant declares less speed or acceleration than the bandwidth asked for needs.
    """
    plant = TwinPlant(config)
    limits = plant.limits
    request = BandwidthRequest.of(bandwidth_hz, amplitude_um)
    for what, need, limit, key in (
        ("velocity", request.velocity_um_s, limits.velocity_um_s, "velocity_um_s"),
        ("acceleration", request.acceleration_um_s2, limits.acceleration_um_s2, "acceleration_um_s2"),
    ):
        if need > limit:
            raise ConfigError(
                f"tracking {amplitude_um[1]:g} µm at {bandwidth_hz:g} Hz needs a |{what}| of "
                f"{need:.4g}, above the plant's declared limits.{key} = {limit:.4g}; use the "
                f"{FAST_PRESET!r} preset or a plant that declares at least that"
            )
    response = response or measure_loop(config, seed)
    refs_seed, _ = np.random.SeedSequence(seed).spawn(2)
    return bandwidth_references(
        count,
        duration_s,
        1.0 / plant.dt,
        bandwidth_hz=bandwidth_hz,
        amplitude_um=amplitude_um,
        stroke_um=training_range(limits.stroke_um),
        velocity_um_s=default_velocity(limits.stroke_um),
        **limit_options(limits),
        seed=refs_seed,
        loop_magnitude=loop_magnitude(response),
    )


def fast_recordings(config: PlantConfig, references: Sequence[np.ndarray], *, seed: int) -> list[Trajectory]:
    """``references`` recorded on the twin with the twin noise ``excite --seed SEED`` uses."""
    _, noise_seed = np.random.SeedSequence(seed).spawn(2)
    plant = _plant(config, int(noise_seed.generate_state(1)[0]))
    runs: list[Trajectory] = []
    for start in range(0, len(references), RECORD_BATCH):
        runs += record(plant, list(references[start : start + RECORD_BATCH]))
    return [dataclasses.replace(r, name=f"excite{i}") for i, r in enumerate(runs)]


def data_stroke(references: Sequence[np.ndarray]) -> tuple[float, float]:
    """The references' range (``piezotrack train`` without ``--stroke`` or ``--plant``), µm."""
    return default_stroke(references)


def fast_estimator(
    stroke_um: tuple[float, float], *, epochs: int, seed: int, threads: int | None = None, hidden: int = 64
) -> Any:
    """The Closed-LSTM ``piezotrack train --model-rate 2000 --window 6,6 --interpolation cubic`` fits.

    Every other setting is the command's default; ``stroke_um`` is what it derives from
    the data (:func:`data_stroke`).
    """
    from piezotrack.learn.closed_lstm import ClosedLSTM
    from piezotrack.learn.features import FeatureSpec, Timing
    from piezotrack.learn.training import TrainConfig

    past, future = FAST_WINDOW_MS
    return ClosedLSTM(
        network="lstm",
        features=FeatureSpec("pos+vel", target="correction", interpolation=FAST_INTERPOLATION),
        hidden=hidden,
        timing=Timing(model_rate_hz=FAST_MODEL_RATE_HZ, past_ms=past, future_ms=future, filter_fraction=0.25),
        train=TrainConfig(epochs=epochs, seed=seed, threads=threads),
        stroke_um=tuple(float(s) for s in stroke_um),
    )


# --------------------------------------------------------------------------- running


def model_description(model: Any) -> dict[str, Any]:
    """A model's rate (Hz), window (steps), interpolation and envelope, for the report."""
    return {
        "model_rate_hz": 1.0 / model.model_dt,
        "past": model.spec.past,
        "future": model.spec.future,
        "interpolation": model.spec.interpolation,
        "envelope_velocity_um_s": model.envelope.velocity_um_s,
        "envelope_acceleration_um_s2": model.envelope.acceleration_um_s2,
    }


def run_tests(
    config: PlantConfig,
    methods: Mapping[str, Any],
    *,
    closed: Any,
    seed: int,
    bandwidth_hz: float | None = None,
    short: bool = False,
) -> TrackingBandwidth:
    """Every test of :func:`bandwidth_tests` with every method on a twin of ``config``.

    Parameters
    ----------
    config : PlantConfig
        The plant (the ``reference_fast`` preset for the benchmark's figures).
    methods : mapping of str to method
        Name to fitted method with ``track(plant, desired)``; ``None`` is the PI loop alone
        (``plant.run``). A ``Closed-LSTM`` entry is needed.
    closed : ClosedLSTM
        Its training envelope decides the rows' ``outside_envelope``.
    seed : int
        Every run starts from a twin reset with this seed (the same noise for every method).
    bandwidth_hz : float, optional
        The loop's -3 dB bandwidth, Hz; measured with ``seed`` when not given.
    short : bool
        The short test list (see :func:`bandwidth_tests`).
    """
    from piezotrack.learn.model import ENVELOPE_TOLERANCE

    if "Closed-LSTM" not in methods:
        raise ConfigError(f"methods must include 'Closed-LSTM', got {sorted(methods)}")
    bw = float(bandwidth_hz if bandwidth_hz is not None else measure_loop(config, seed).bandwidth_hz)
    model = closed.model_
    rate = 1.0 / TwinPlant(config).dt
    rows = []
    for test in bandwidth_tests(rate, short=short):
        yd = test.desired
        desired = Trajectory(1.0 / rate, {"desired": yd}, name=test.name)
        skip = int(round(test.skip_s * rate))
        outside = bool(model.envelope.findings(yd, model.loop_dt, tolerance=ENVELOPE_TOLERANCE))
        pct, um = {}, {}
        for name, method in methods.items():
            plant = _plant(config, seed)
            if method is None:
                run = plant.run(yd)
            elif name in ("Open-LSTM", "Closed-LSTM"):
                run = method.track(plant, desired, allow_extrapolation=True)
            else:
                run = method.track(plant, desired)
            pct[name] = erms_percent(yd, run["true"], skip)
            um[name] = float(np.sqrt(np.mean((run["true"][skip:] - yd[skip:]) ** 2)))
        rows.append(BandwidthRow(test.name, test.frequency_hz, test.frequency_hz / bw, outside, pct, um))
        log.info("%s at %g Hz: %s", test.name, test.frequency_hz, pct)
    return TrackingBandwidth(bw, tuple(rows), tuple(methods), model_description(model))


# --------------------------------------------------------------------------- report


def table_text(result: TrackingBandwidth) -> str:
    """The table for a terminal; ``*`` marks a test outside the Closed-LSTM's envelope."""
    header = f"{'test':<22} {'f Hz':>6} {'f/bw':>5} | " + " | ".join(f"{m:>11}" for m in result.methods)
    lines = ["true-position erms, % of the desired rms about its mean", header, "-" * len(header)]
    for r in result.rows:
        mark = "*" if r.outside_envelope else " "
        lines.append(
            f"{r.test:<22} {r.frequency_hz:6.3g} {r.per_bandwidth:5.2f} | "
            + " | ".join(f"{r.erms_percent[m]:10.2f}{mark if m == 'Closed-LSTM' else ' '}" for m in result.methods)
        )
    return "\n".join(lines)


def table_markdown(result: TrackingBandwidth) -> str:
    """The table as Markdown; ``*`` marks a test outside the Closed-LSTM's envelope."""
    lines = [
        "| test | f (Hz) | f / bandwidth | " + " | ".join(f"{m} erms (%)" for m in result.methods) + " |",
        "|---|---|---|" + "---|" * len(result.methods),
    ]
    for r in result.rows:
        cells = [
            f"{r.erms_percent[m]:.2f}" + ("*" if m == "Closed-LSTM" and r.outside_envelope else "")
            for m in result.methods
        ]
        lines.append(f"| {r.test} | {r.frequency_hz:.3g} | {r.per_bandwidth:.2f} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


#: The figure's panels: a title and the test kinds (:attr:`BandwidthRow.test`) each draws.
FIGURE_PANELS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("sines, 10 µm (5 µm above 75 Hz)", ("sine 10 µm", "sine 5 µm")),
    ("sines, 2 µm", ("sine 2 µm",)),
    ("band-limited, 5 µm peak (f: band edge)", ("band-limited 5 µm",)),
    ("the paper's sines, 30 µm", ("paper sine 30 µm",)),
)


def figure(result: TrackingBandwidth) -> Figure:
    """Erms (% of the desired rms) against frequency: one panel per kind of test, one colour per method.

    The panels (:data:`FIGURE_PANELS`) share their axes; each shows the loop's -3 dB
    bandwidth and the 2 % line; a ring marks a Closed-LSTM point outside its training
    envelope. One legend row under the panels names the methods.
    """
    panels = [(title, kinds) for title, kinds in FIGURE_PANELS if any(r.test in kinds for r in result.rows)]
    known = {k for _, kinds in FIGURE_PANELS for k in kinds}
    panels += [(k, (k,)) for k in sorted({r.test for r in result.rows} - known)]
    ncols = 2 if len(panels) > 1 else 1
    nrows = -(-len(panels) // ncols)
    fig, axes = new_figure(
        nrows, ncols, width_in=7.4, height_in=2.7 * nrows + 0.8, squeeze=False, sharex=True, sharey=True
    )
    bw = result.bandwidth_hz
    for ax in axes.ravel()[len(panels) :]:
        ax.set_visible(False)
    for ax, (title, kinds) in zip(axes.ravel(), panels, strict=False):
        rows = sorted((r for r in result.rows if r.test in kinds), key=lambda r: r.frequency_hz)
        f = [r.frequency_hz for r in rows]
        for method in result.methods:
            ax.plot(
                f,
                [max(r.erms_percent[method], 1e-3) for r in rows],
                "o-",
                ms=3.5,
                color=method_color(method),
                label=display_name(method),
            )
        out = [r for r in rows if r.outside_envelope and "Closed-LSTM" in r.erms_percent]
        if out:
            ax.plot(
                [r.frequency_hz for r in out],
                [max(r.erms_percent["Closed-LSTM"], 1e-3) for r in out],
                "o",
                ms=8,
                mfc="none",
                color=method_color("Closed-LSTM"),
                label="Closed-LSTM outside its training envelope",
            )
        ax.axvline(bw, color="k", lw=0.8, ls="--", label=f"closed loop -3 dB bandwidth ({bw:.0f} Hz)")
        ax.axhline(2.0, color="grey", lw=0.8, label="2 % of the desired rms")
        ax.set_xscale("log")
        ax.set_yscale("log")
        plain_log_ticks(ax.xaxis)
        plain_log_ticks(ax.yaxis)
        label(ax, "frequency (Hz)", "true-position erms (%)", title=title, legend=False)
    return finish_figure(
        fig, axes, "Tracking against frequency on the twin: erms as % of the desired rms about its mean", ncol=3
    )
