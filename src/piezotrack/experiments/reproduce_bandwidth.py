"""The reproduction's section beyond the paper: tracking against frequency.

:func:`bandwidth_stage` trains the fast Closed-LSTM of the command line's fast-tracking
flow in-process (a 200 Hz, 2–10 µm bandwidth excitation on the ``reference_fast``
preset; 2000 Hz model rate, a 6 ms + 6 ms window, cubic interpolation; see
:mod:`piezotrack.experiments.tracking_bandwidth`), sized by the reproduction's
``closed`` training size and through its model cache, once per learned seed, and runs
:func:`~piezotrack.experiments.tracking_bandwidth.run_tests` with PID, the
reproduction's PI-PISMC and Open-LSTM, and that model. :func:`bandwidth_markdown`
is its part of the report.

It runs when the plant is the reference twin or ``reference_fast`` itself (the same
physics: the fast preset only adds a current-limited amplifier that clips above the
reference's speeds, and declares the limits that physics allows). On any other plant it
is skipped with a note: there is no fast preset of that plant's physics to run it on.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Mapping
from typing import Any

from piezotrack.experiments import tracking_bandwidth as tb
from piezotrack.experiments.model_cache import ModelCache, jsonable
from piezotrack.experiments.seed_stats import Spread
from piezotrack.twin import PlantConfig

log = logging.getLogger(__name__)

#: The section's heading in the report.
HEADING = "## Beyond the paper: tracking against frequency"
#: Its figure's file name.
FIGURE = "tracking_bandwidth.png"


@dataclasses.dataclass(frozen=True)
class BandwidthSection:
    """What the section measured, or why it was skipped.

    Attributes
    ----------
    by_seed : dict of int to TrackingBandwidth
        The tests with each learned seed's fast Closed-LSTM and Open-LSTM (empty when skipped).
    skipped : str
        Why it was skipped ("" when it ran).
    plant : str
        The preset it ran on.
    size : dict
        The fast Closed-LSTM's excitation and training (recordings, duration s, epochs, ...).
    """

    by_seed: dict[int, tb.TrackingBandwidth]
    skipped: str = ""
    plant: str = tb.FAST_PRESET
    size: dict[str, Any] = dataclasses.field(default_factory=dict)

    @property
    def first(self) -> tb.TrackingBandwidth | None:
        """The first seed's result (None when skipped)."""
        return next(iter(self.by_seed.values()), None)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return {
            "skipped": self.skipped,
            "plant": self.plant,
            "size": self.size,
            "by_seed": {str(k): r.as_dict() for k, r in self.by_seed.items()},
        }


def section_plant(config: PlantConfig) -> tuple[PlantConfig | None, str]:
    """The plant the section runs on for a reproduction on ``config``, or None and why not."""
    from piezotrack.twin import presets

    fast = tb.fast_plant_config()
    if config == presets.load("reference") or config == fast:
        return fast, ""
    return None, (
        f"the tracking-against-frequency section was skipped: it runs on the {tb.FAST_PRESET!r} "
        "preset, the reference twin's physics, and this plant is neither the reference twin nor "
        f"{tb.FAST_PRESET!r} (run `piezotrack reproduce` without --plant, or with --plant "
        f"{tb.FAST_PRESET}, for it)"
    )


def bandwidth_stage(
    config: PlantConfig,
    settings: Any,
    cache: ModelCache,
    *,
    learned: tuple[int, ...],
    label: Any,
    pismc: Any,
    open_models: Mapping[int, Any],
    progress: bool = True,
) -> BandwidthSection:
    """Train the fast Closed-LSTM per seed (through ``cache``) and run the tests.

    Parameters
    ----------
    config : PlantConfig
        The reproduction's plant (see :func:`section_plant`).
    settings : ReproduceSettings
        Its ``bandwidth`` switch, ``closed`` size, ``hidden``, ``threads`` and seeds.
    cache : ModelCache
    learned : tuple of int
        The learned seeds; ``label(name, seed)`` the cache label of each.
    pismc, open_models :
        The reproduction's fitted PI-PISMC and Open-LSTM (per seed), tested beside it.
    """
    s = settings
    if not s.bandwidth:
        return BandwidthSection({}, skipped="skipped by --no-bandwidth (settings.bandwidth = False)")
    fast, why = section_plant(config)
    if fast is None:
        log.warning("%s", why)
        return BandwidthSection({}, skipped=why)
    size = {
        "count": s.closed.count,
        "duration_s": s.closed.duration_s,
        "epochs": s.closed.epochs,
        "bandwidth_hz": tb.FAST_BANDWIDTH_HZ,
        "amplitude_um": list(tb.FAST_AMPLITUDE_UM),
        "model_rate_hz": tb.FAST_MODEL_RATE_HZ,
        "window_ms": list(tb.FAST_WINDOW_MS),
        "interpolation": tb.FAST_INTERPOLATION,
        "hidden": s.hidden,
    }
    noise = s.seeds()["tracking tests' twin noise"]
    bw = tb.measure_loop(fast, noise).bandwidth_hz
    by_seed = {}
    for k in learned:
        response = tb.measure_loop(fast, k)  # as excite --seed k measures it
        refs = tb.fast_references(fast, s.closed.count, s.closed.duration_s, seed=k, response=response)
        estimator = tb.fast_estimator(
            tb.data_stroke(refs), epochs=s.closed.epochs, seed=k, threads=s.threads, hidden=s.hidden
        )
        data = {
            "kind": "bandwidth excitation (excite --bandwidth-hz)",
            "count": s.closed.count,
            "duration_s": s.closed.duration_s,
            "seed": k,
            "bandwidth_hz": tb.FAST_BANDWIDTH_HZ,
            "amplitude_um": list(tb.FAST_AMPLITUDE_UM),
            "plant": jsonable(fast.to_dict()),
        }
        closed = cache.fit(
            label("fast-closed-lstm", k),
            estimator,
            data,
            lambda refs=refs, k=k: {"recordings": tb.fast_recordings(fast, refs, seed=k)},
            progress=progress,
        )
        methods = {"PID": None, "PI-PISMC": pismc, "Open-LSTM": open_models[k], "Closed-LSTM": closed}
        by_seed[k] = tb.run_tests(fast, methods, closed=closed, seed=noise, bandwidth_hz=bw)
    return BandwidthSection(by_seed, size=size)


def _spread_table(section: BandwidthSection) -> list[str]:
    """Closed-LSTM's erms over the seeds (nothing for one seed)."""
    seeds = tuple(section.by_seed)
    if len(seeds) < 2:
        return []
    first = section.first
    assert first is not None
    rows = [
        f"Closed-LSTM over the {len(seeds)} seeds ({', '.join(map(str, seeds))}), mean (min–max):",
        "",
        "| test | f (Hz) | Closed-LSTM erms (%) |",
        "|---|---|---|",
    ]
    for j, r in enumerate(first.rows):
        values = tuple(section.by_seed[k].rows[j].erms_percent["Closed-LSTM"] for k in seeds)
        rows.append(f"| {r.test} | {r.frequency_hz:.3g} | {Spread(seeds, values).cell(2)} |")
    return [*rows, ""]


def bandwidth_markdown(section: BandwidthSection, settings: Any) -> list[str]:
    """The report's section: heading, what was run, the table and the figure (or why it was skipped)."""
    lines = [HEADING, ""]
    result = section.first
    if result is None:
        return [*lines, f"Skipped: {section.skipped}.", ""]
    m = result.model
    size = section.size
    lines += [
        "Not in the paper, whose fastest test is 50 rad/s (8 Hz). PID, PI-PISMC, Open-LSTM and a fast "
        f"Closed-LSTM on the `{section.plant}` preset (the reference twin's physics with the declared speed and "
        "acceleration that physics allows), on sines 30 + 10 sin(2 pi f t) µm at 8, 20, 50 and 75 Hz and "
        "30 + 5 sin(2 pi f t) µm at 100 and 150 Hz, the same frequencies at 2 µm, the paper's sines, and "
        f"band-limited random trajectories ({tb.BAND_AMPLITUDE_UM:g} µm peak, flat to 20, 50 and 100 Hz) from "
        "seeds no training excitation used. Errors: true position, erms in % of the desired motion's rms about "
        "its mean, the first max(0.5 s, one period) left out (the twin starts with virgin hysteresis); "
        "f / bandwidth is the frequency over the PI loop's "
        f"measured -3 dB bandwidth, {result.bandwidth_hz:.1f} Hz.",
        "",
        f"The fast Closed-LSTM is trained as `piezotrack excite --bandwidth-hz {tb.FAST_BANDWIDTH_HZ:g} "
        f"--amplitude-um {tb.FAST_AMPLITUDE_UM[0]:g}:{tb.FAST_AMPLITUDE_UM[1]:g} --plant {section.plant}` and "
        f"`piezotrack train --model-rate {tb.FAST_MODEL_RATE_HZ:g} --window "
        f"{tb.FAST_WINDOW_MS[0]:g},{tb.FAST_WINDOW_MS[1]:g} --interpolation {tb.FAST_INTERPOLATION}` do, "
        f"in-process, on {size['count']} recordings of {size['duration_s']:g} s for up to {size['epochs']} epochs "
        f"(the reproduction's `closed` size; {size['hidden']} hidden units): model rate {m['model_rate_hz']:g} Hz, "
        f"window ({m['past']}, {m['future']}) model steps, {m['interpolation']} interpolation, envelope |v| <= "
        f"{m['envelope_velocity_um_s']:.0f} µm/s, |a| <= {m['envelope_acceleration_um_s2']:.3g} µm/s². "
        "PI-PISMC and Open-LSTM are the ones of Table 3 (fitted on the reproduction's twin, the same physics). "
        "A `*` marks a test outside the fast model's training envelope (tracked anyway, extrapolating)."
        + (" The table shows the first seed's models." if len(section.by_seed) > 1 else ""),
        "",
        tb.table_markdown(result),
        "",
        *_spread_table(section),
        f"![tracking bandwidth]({FIGURE})",
        "",
        "True-position erms (% of the desired rms) against frequency, every method; the dashed line is the PI "
        "loop's -3 dB bandwidth, the grey one 2 %.",
        "",
    ]
    if settings.quick:
        lines += ["> Quick variant: the fast model was trained on less data; expect larger errors.", ""]
    return lines
