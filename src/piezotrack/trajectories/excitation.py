"""Training excitation: random NURBS references that cover a velocity range.

The paper's control-point spacing (0.2–0.4 s) only reaches about 100 µm/s
on a 60 µm stroke; test trajectories such as 30 + 30 sin(50 t) µm reach
1500 µm/s. :func:`excitation_specs` therefore spreads a batch over several
speeds, from the paper's spacing up to ``velocity_um_s`` (the 99th
percentile of |v| of the fastest member), so a model trained on it covers
everything in between.

What caps ``velocity_um_s``: the fast specs' acceleration limit, by default
max(4e5, 250 · v) µm/s². The limit step scales a trajectory down by
a_limit / (k² a) once a time scale k makes it accelerate too hard, so speeding
the shape up beyond that lowers its velocity again: at 3000 µm/s the limit is
7.5e5 µm/s² and the spec tops out at about 2850 µm/s. ``max_acceleration_um_s2``
(the plant's declared limit, from ``piezotrack excite``) lifts it: when the
default limit cannot reach the target, the plant's is used (1e6 µm/s² for the
reference twin reaches about 3270 µm/s).

What caps the fastest sample: 2.5 times ``velocity_um_s`` by default, and never
more than ``max_velocity_um_s`` (the plant's declared limit): the trajectories
that would pass it are scaled down, so every reference is one the plant takes
(:func:`limit_options` gives both limits of a plant).

:func:`bandwidth_references` specifies the excitation instead by the bandwidth
and the amplitude range a user wants to track: half of it (``slow_fraction``)
the NURBS excitation above, the rest band-limited random trajectories
(:func:`~piezotrack.trajectories.bandlimited.bandlimited`) up to the bandwidth.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from piezotrack.errors import ConfigError
from piezotrack.motion import MotionRange
from piezotrack.plant import Plant
from piezotrack.trajectories.bandlimited import bandlimited, motion_bound
from piezotrack.trajectories.nurbs import NurbsSpec, TrajectoryLimits, random_nurbs
from piezotrack.trajectories.speed import spec_for_velocity
from piezotrack.trajectory import Trajectory

#: Default position range of the excitation, µm: 2 µm past the nominal 0–60 µm
#: working range on both sides, so trajectories touching 0 or 60 µm stay inside.
DEFAULT_STROKE_UM = (-2.0, 62.0)
#: Default speed of the fastest excitation references (p99 of |v|), µm/s: a third above the
#: 1500 µm/s of the paper's fastest test sine, so its turnarounds lie inside the training data
#: (at 1600 µm/s the 50 rad/s sine was the worst tracked at 2, 5 and 20 kHz loops; see
#: benchmarks/loop_rates.py).
DEFAULT_VELOCITY_UM_S = 2000.0
#: Speed of the slowest of the faster specs, as a fraction of the fastest's (the specs in
#: between are geometric). A quarter (500, 794, 1260, 2000 µm/s by default, beside the
#: paper's slow spacing) rather than an eighth (250 ... 2000) doubles the time the data spend
#: between 500 and 1000 µm/s, where the test sines at 30 and 50 rad/s spend most of theirs; on
#: the CLI default flow it lowered the 50 rad/s sine's true-position erms from 0.0215 and
#: 0.0238 µm to 0.0169 and 0.0161 for seeds 0 and 3 (``benchmarks/seed_spread.py``, 2026-12-16).
SLOWEST_FAST_FRACTION = 1 / 4
#: The reference twin's declared stroke, µm, on which the two defaults above are set.
REFERENCE_STROKE_UM = (-5.0, 65.0)


def training_range(stroke_um: tuple[float, float]) -> tuple[float, float]:
    """The positions the default excitation spans on a plant of declared ``stroke_um``, µm.

    The stroke less the same fraction of its span on each side as
    :data:`DEFAULT_STROKE_UM` leaves of :data:`REFERENCE_STROKE_UM` (3/70), so
    every stage's test trajectories, scaled to its stroke, lie inside.

    >>> training_range((-5.0, 65.0))
    (-2.0, 62.0)
    >>> training_range((0.0, 140.0))
    (6.0, 134.0)
    """
    lo, hi = (float(v) for v in stroke_um)
    if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
        raise ConfigError(f"a stroke must be two finite positions, lowest first, got {stroke_um}")
    ref_lo, ref_hi = REFERENCE_STROKE_UM
    margin = (DEFAULT_STROKE_UM[0] - ref_lo) / (ref_hi - ref_lo) * (hi - lo)
    return round(lo + margin, 9), round(hi - margin, 9)


def default_velocity(stroke_um: tuple[float, float]) -> float:
    """:data:`DEFAULT_VELOCITY_UM_S` scaled by the stroke's span over the reference twin's, µm/s.

    >>> default_velocity((-5.0, 65.0)), default_velocity((0.0, 14.0))
    (2000.0, 400.0)
    """
    ref_lo, ref_hi = REFERENCE_STROKE_UM
    return round(DEFAULT_VELOCITY_UM_S * (float(stroke_um[1]) - float(stroke_um[0])) / (ref_hi - ref_lo), 9)


def excitation_specs(
    duration_s: float,
    rate_hz: float,
    *,
    velocity_um_s: float = DEFAULT_VELOCITY_UM_S,
    stroke_um: tuple[float, float] = DEFAULT_STROKE_UM,
    levels: int = 4,
    mean_um: float | None = None,
    std_um: float | None = None,
    max_acceleration_um_s2: float | None = None,
    max_velocity_um_s: float | None = None,
) -> list[NurbsSpec]:
    """NURBS specs: the paper's slow spacing, then ``levels`` speeds up to ``velocity_um_s`` (p99 of |v|).

    The speeds are geometric from :data:`SLOWEST_FAST_FRACTION` of ``velocity_um_s`` to it.

    Control points follow Normal(mean, std) (default: the middle of the
    position range and 0.3 of its span), clipped into the range. The default
    range reaches 2 µm past the nominal 0–60 µm working range, so desired
    trajectories that touch 0 or 60 µm turn around inside the training data
    (on the twin this, with the wider spread, lowered the 50 rad/s sine's
    Closed-LSTM erms by about a quarter).

    The fast specs accelerate at most max(4e5, 250 · ``velocity_um_s``)
    µm/s², and never more than ``max_acceleration_um_s2``; when that cannot
    reach ``velocity_um_s`` and
    ``max_acceleration_um_s2`` (the plant's limit) is higher, that is used
    instead (see the module notes).

    No sample is faster than 2.5 · ``velocity_um_s`` nor than
    ``max_velocity_um_s`` (the plant's limit), which must then exceed
    ``velocity_um_s``: a 99th percentile at the limit leaves no room for the
    turnarounds' spread.
    """
    top = 2.5 * velocity_um_s
    if max_velocity_um_s is not None:
        if not velocity_um_s < max_velocity_um_s:
            raise ConfigError(
                f"the excitation's speed {velocity_um_s:g} µm/s (99th percentile of |v|) is not below the "
                f"plant's declared limit {max_velocity_um_s:g} µm/s; ask for a lower speed (at most about "
                f"{max_velocity_um_s / 1.5:.4g} µm/s leaves the fastest samples room) or raise the limit"
            )
        top = min(top, float(max_velocity_um_s))
    default_acc = max(4e5, 250.0 * velocity_um_s)
    if max_acceleration_um_s2 is not None:  # never past the plant's limit either
        default_acc = min(default_acc, float(max_acceleration_um_s2))
    try:
        return _specs(duration_s, rate_hz, velocity_um_s, stroke_um, levels, mean_um, std_um, default_acc, top)
    except ConfigError:
        if max_acceleration_um_s2 is None or not max_acceleration_um_s2 > default_acc:
            raise
    return _specs(
        duration_s, rate_hz, velocity_um_s, stroke_um, levels, mean_um, std_um, float(max_acceleration_um_s2), top
    )


def limit_options(limits: MotionRange) -> dict[str, float]:
    """The keyword arguments of :func:`excitation_specs` that keep an excitation inside a plant's
    declared ``limits`` (its :attr:`~piezotrack.plant.Plant.limits`): its velocity and acceleration.

    >>> from piezotrack.motion import MotionRange
    >>> limit_options(MotionRange((-5.0, 65.0), 5000.0, 1e6))
    {'max_velocity_um_s': 5000.0, 'max_acceleration_um_s2': 1000000.0}
    """
    return {
        "max_velocity_um_s": float(limits.velocity_um_s),
        "max_acceleration_um_s2": float(limits.acceleration_um_s2),
    }


def _specs(
    duration_s, rate_hz, velocity_um_s, stroke_um, levels, mean_um, std_um, acceleration_um_s2, top_velocity_um_s
):
    lo, hi = stroke_um
    limits = TrajectoryLimits(
        stroke_um=(lo, hi), velocity_um_s=top_velocity_um_s, acceleration_um_s2=acceleration_um_s2
    )
    base = NurbsSpec(
        duration_s=duration_s,
        rate_hz=rate_hz,
        mean_um=(lo + hi) / 2 if mean_um is None else mean_um,
        std_um=0.3 * (hi - lo) if std_um is None else std_um,
        limits=limits,
        margin_um=0.5,
    )
    targets = (
        np.geomspace(velocity_um_s * SLOWEST_FAST_FRACTION, velocity_um_s, levels) if levels > 1 else [velocity_um_s]
    )
    return [dataclasses.replace(base)] + [spec_for_velocity(float(v), base) for v in targets]


def excitation_references(
    count: int, duration_s: float, rate_hz: float, *, seed: int = 0, **spec_options
) -> list[np.ndarray]:
    """``count`` random references (µm) cycling through :func:`excitation_specs`."""
    specs = excitation_specs(duration_s, rate_hz, **spec_options)
    return random_nurbs(specs, seed=seed, count=count)


def plant_references(
    count: int,
    duration_s: float,
    rate_hz: float,
    limits: MotionRange,
    *,
    seed: int | np.random.SeedSequence = 0,
    velocity_um_s: float | None = None,
) -> list[np.ndarray]:
    """The references ``piezotrack excite --plant`` makes on a plant of declared ``limits``, µm.

    Over :func:`training_range` of its stroke, at :func:`default_velocity` unless
    ``velocity_um_s`` is given, inside its declared speed and acceleration
    (:func:`limit_options`); ``seed`` as :func:`excitation_references`.
    """
    velocity = default_velocity(limits.stroke_um) if velocity_um_s is None else float(velocity_um_s)
    return excitation_references(
        count,
        duration_s,
        rate_hz,
        seed=seed,
        velocity_um_s=velocity,
        stroke_um=training_range(limits.stroke_um),
        **limit_options(limits),
    )


#: Largest emphasis (1 / |T(f)|) of a band-limited reference above the loop's bandwidth.
MAX_EMPHASIS = 5.0
#: Lowest band edge of the band-limited part, as a fraction of the bandwidth asked for.
LOWEST_BAND_FRACTION = 0.25
#: Low edge of a narrow band as a fraction of its high edge: every other band-limited
#: trajectory is sine-like, of slowly varying amplitude, as the test sines are.
NARROW_BAND_FRACTION = 0.7


@dataclasses.dataclass(frozen=True)
class BandwidthRequest:
    """What a bandwidth excitation asks of the plant.

    Attributes
    ----------
    bandwidth_hz : float
        Highest frequency to track, Hz.
    amplitude_um : (float, float)
        Smallest and largest amplitude (largest |x − centre|) to track, µm.
    velocity_um_s, acceleration_um_s2 : float
        What a sine of the largest amplitude at the bandwidth needs
        (:func:`~piezotrack.trajectories.bandlimited.motion_bound`), µm/s and µm/s².
    """

    bandwidth_hz: float
    amplitude_um: tuple[float, float]
    velocity_um_s: float
    acceleration_um_s2: float

    @classmethod
    def of(cls, bandwidth_hz: float, amplitude_um: tuple[float, float]) -> BandwidthRequest:
        lo, hi = (float(a) for a in amplitude_um)
        if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo <= hi):
            raise ConfigError(
                f"amplitude_um must be (smallest, largest) with 0 < smallest <= largest µm, got {amplitude_um!r}"
            )
        if not (np.isfinite(bandwidth_hz) and bandwidth_hz > 0):
            raise ConfigError(f"bandwidth_hz must be a positive number of Hz, got {bandwidth_hz!r}")
        v, a = motion_bound(bandwidth_hz, hi)
        return cls(float(bandwidth_hz), (lo, hi), v, a)


def bandwidth_references(
    count: int,
    duration_s: float,
    rate_hz: float,
    *,
    bandwidth_hz: float,
    amplitude_um: tuple[float, float],
    stroke_um: tuple[float, float] = DEFAULT_STROKE_UM,
    slow_fraction: float = 0.5,
    velocity_um_s: float = DEFAULT_VELOCITY_UM_S,
    max_acceleration_um_s2: float | None = None,
    max_velocity_um_s: float | None = None,
    seed: int | np.random.SeedSequence = 0,
    loop_magnitude: Callable[[np.ndarray], np.ndarray] | None = None,
) -> list[np.ndarray]:
    """Training references (µm) for tracking up to ``bandwidth_hz`` at amplitudes ``amplitude_um``.

    The first ``round(slow_fraction · count)`` come from
    :func:`excitation_references` (slow to ``velocity_um_s``: the large,
    slow motions of the paper's tests); the others are band-limited random
    trajectories, trajectory i with an amplitude geometric from the smallest
    to the largest of ``amplitude_um`` and a high band edge geometric from
    :data:`LOWEST_BAND_FRACTION` of the bandwidth to the bandwidth (one
    sequence ascending, the other shuffled, but the largest amplitude at the
    bandwidth itself), alternately wide (from 1 Hz) and narrow (from
    :data:`NARROW_BAND_FRACTION` of the edge; the last one narrow too),
    centred at random so that the reference stays inside ``stroke_um``.

    ``loop_magnitude`` (the closed loop's |T(f)|, e.g. from
    :func:`piezotrack.analysis.frequency_response.measure`) makes the amplitudes those
    the loop *outputs*: each band-limited reference is emphasised by
    1 / |T(f)| (at most :data:`MAX_EMPHASIS`), so above the bandwidth the
    measured positions, which the inverse model learns from, still cover
    ``amplitude_um``; a reference that would then leave ``stroke_um`` is
    scaled down to fit.

    Raises
    ------
    ConfigError
        If the largest amplitude does not fit the stroke, or a setting is invalid.
    """
    req = BandwidthRequest.of(bandwidth_hz, amplitude_um)
    lo, hi = stroke_um
    a_lo, a_hi = req.amplitude_um
    if 2 * a_hi > hi - lo:
        raise ConfigError(
            f"the largest amplitude {a_hi:g} µm does not fit the position range {lo:g} .. {hi:g} µm twice "
            f"(centre +- amplitude); give at most {(hi - lo) / 2:g} µm"
        )
    if not 0 <= slow_fraction <= 1:
        raise ConfigError(f"slow_fraction must lie in [0, 1], got {slow_fraction!r}")
    slow_seed, fast_seed = np.random.SeedSequence(seed).spawn(2) if isinstance(seed, int) else seed.spawn(2)
    n_slow = int(round(slow_fraction * count))
    n_fast = count - n_slow
    refs = []
    if n_slow:
        refs += excitation_references(
            n_slow,
            duration_s,
            rate_hz,
            seed=slow_seed,
            velocity_um_s=velocity_um_s,
            stroke_um=stroke_um,
            max_acceleration_um_s2=max_acceleration_um_s2,
            max_velocity_um_s=max_velocity_um_s,
        )
    if n_fast:
        rng = np.random.default_rng(fast_seed)
        amps = np.geomspace(a_lo, a_hi, n_fast)
        edges = rng.permutation(np.geomspace(LOWEST_BAND_FRACTION * req.bandwidth_hz, req.bandwidth_hz, n_fast))
        edges[np.argmax(edges)] = edges[-1]  # the largest amplitude gets the bandwidth itself, narrow:
        edges[-1] = req.bandwidth_hz  # the corner of what was asked is in the data
        emphasis = (
            None
            if loop_magnitude is None
            else (lambda f: np.minimum(MAX_EMPHASIS, 1.0 / np.maximum(np.asarray(loop_magnitude(f), float), 1e-12)))
        )
        for i, (amp, edge) in enumerate(zip(amps, edges, strict=True)):
            narrow = i % 2 == 1 or i == n_fast - 1
            x = bandlimited(
                duration_s,
                rate_hz,
                bandwidth_hz=float(edge),
                low_hz=NARROW_BAND_FRACTION * float(edge) if narrow else min(1.0, float(edge)),
                offset_um=0.0,
                amplitude_um=float(amp),
                seed=rng,
                emphasis=emphasis,
            )
            peak = float(np.abs(x).max())
            if 2 * peak > hi - lo:  # the emphasised reference does not fit: scale it down
                x *= 0.5 * (hi - lo) / peak
                peak = 0.5 * (hi - lo)
            refs.append(x + rng.uniform(lo + peak, hi - peak))
    return refs


def record(plant: Plant, references: list[np.ndarray], *, names: str = "excite") -> list[Trajectory]:
    """Play references on a plant (all at once); recordings named ``excite<i>``."""
    runs = plant.run_batch(np.stack(references))
    return [dataclasses.replace(run, name=f"{names}{i}") for i, run in enumerate(runs)]


#: References played at once when an excitation is recorded. It fixes how a plant's noise is drawn
#: (the twin draws a batch's noise together), so every recorder of the project plays batches of 8.
RECORD_BATCH = 8


def record_batches(
    plant: Plant,
    references: Sequence[np.ndarray],
    *,
    names: str | Sequence[str] = "excite",
    batch: int | None = RECORD_BATCH,
    on_batch: Callable[[int], None] | None = None,
    **inputs: Sequence[np.ndarray],
) -> list[Trajectory]:
    """Play ``references`` on ``plant`` ``batch`` at a time (None: all at once), in order.

    ``inputs`` are further inputs, one array per reference (e.g. ``feedforward_V``);
    recording ``i`` is named ``f"{names}{i}"``, or ``names[i]`` when ``names`` is a
    list. ``on_batch(n)`` is called after each batch with its size (a progress bar).
    """
    step = batch or len(references)
    labels = [f"{names}{i}" for i in range(len(references))] if isinstance(names, str) else list(names)
    out: list[Trajectory] = []
    for i in range(0, len(references), step):
        extra = {key: np.stack(values[i : i + step]) for key, values in inputs.items()}
        runs = plant.run_batch(np.stack(references[i : i + step]), **extra)
        out += [dataclasses.replace(r, name=labels[i + j]) for j, r in enumerate(runs)]
        if on_batch is not None:
            on_batch(len(runs))
    return out


def record_excitation(
    plant: Plant,
    count: int,
    duration_s: float,
    *,
    seed: int | np.random.SeedSequence,
    velocity_um_s: float | None = None,
    names: str = "excite",
    batch: int | None = RECORD_BATCH,
    stroke_um: tuple[float, float] | None = None,
    max_acceleration_um_s2: float | None = None,
) -> list[Trajectory]:
    """Closed-loop recordings of ``count`` random NURBS references on ``plant``.

    Parameters
    ----------
    plant : Plant
        Used as the caller left it (reset it first for a reproducible noise stream);
        its noise stream goes on from there.
    count, duration_s : int, float
        Recordings and their length, s.
    seed : int
        Seeds the references.
    velocity_um_s : float, optional
        Fastest speed (99th percentile of |v|), µm/s; default: the excitation's own.
    names : str
        Recording ``i`` is named ``f"{names}{i}"``.
    batch : int or None
        References played at once (None: all), which fixes how the noise is drawn.
    stroke_um : (float, float), optional
        Position range of the references, µm (default: the excitation's own, for 0–60 µm).
    max_acceleration_um_s2 : float, optional
        The plant's acceleration limit, µm/s² (see :func:`excitation_specs`).

    Notes
    -----
    No reference is faster than the plant's declared velocity limit.
    """
    options: dict[str, Any] = {} if velocity_um_s is None else {"velocity_um_s": velocity_um_s}
    if stroke_um is not None:
        options["stroke_um"] = tuple(stroke_um)
    if max_acceleration_um_s2 is not None:
        options["max_acceleration_um_s2"] = float(max_acceleration_um_s2)
    options["max_velocity_um_s"] = float(plant.limits.velocity_um_s)  # every reference one the plant takes
    refs = excitation_references(count, duration_s, 1 / plant.dt, seed=seed, **options)
    return record_batches(plant, refs, names=names, batch=batch)
