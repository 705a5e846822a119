"""A sweep SPEC: plants x seeds x methods x settings x trajectories, read from TOML.

A SPEC file looks like this (every key is checked; unknown ones are errors)::

    plants = ["reference", "stages/my_stage.toml"]   # preset names or plant TOML paths
    seeds = [0, 1, 2]

    [excitation]              # the training data each trial records (piezotrack excite's flags)
    count = 40
    duration_s = 4.0
    velocity_um_s = 2000.0

    [[methods]]
    name = "closed_lstm"      # a key of piezotrack.methods.METHODS
    label = "Closed-LSTM"     # the name in the table (default: name)
    params = { "train.epochs" = 60 }          # fixed constructor arguments
    grid = { "timing.past_ms" = [4.0, 8.0] }  # each combination is its own trial

    [trajectories]
    sines = [5.0, 15.0, 30.0, 50.0]  # the paper's sines by w (rad/s), scaled to each plant's stroke
    periods = 3                      # periods of each sine; the first is not scored
    [[trajectories.families]]        # any family of piezotrack.trajectories.FAMILIES
    family = "triangle"
    duration_s = 1.0
    skip_s = 0.1                     # start left out of the errors, s
    scale = true                     # map 0..60 µm onto the plant's working range
    settings = { period_s = 0.5 }

Method parameters with a dot set a field of a nested settings object:
``timing.*`` (:class:`~piezotrack.learn.features.Timing`: ``past_ms``,
``future_ms``, ``model_rate_hz``), ``train.*``
(:class:`~piezotrack.learn.training.TrainConfig`) and ``features.*``
(:class:`~piezotrack.learn.features.FeatureSpec`).

Each grid point (plant, seed, method, settings) is a :class:`Trial`, keyed by
a hash of all its parameters (:func:`trial_key`): its results are cached
under that key.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from piezotrack.errors import ConfigError

__all__ = ["MethodEntry", "SweepSpec", "Trial", "load_spec", "parse_spec", "trial_key"]

TOP_KEYS = {"plants", "seeds", "excitation", "methods", "trajectories"}
EXCITATION_KEYS = {"count": 40, "duration_s": 4.0, "velocity_um_s": None}  # None: excite's default for the stroke
METHOD_KEYS = {"name", "label", "params", "grid"}
TRAJECTORY_KEYS = {"sines", "periods", "families"}
FAMILY_KEYS = {"family", "name", "duration_s", "skip_s", "scale", "settings"}


def _unknown(data: Mapping, known: set, where: str) -> None:
    extra = sorted(set(data) - set(known))
    if extra:
        raise ConfigError(f"{where}: unknown key {', '.join(map(repr, extra))}; known keys: {', '.join(sorted(known))}")


def trial_key(params: Mapping[str, Any]) -> str:
    """A 16-hex-digit hash of a trial's parameters (canonical JSON), its cache key.

    >>> trial_key({"a": 1, "b": [2.0]}) == trial_key({"b": [2.0], "a": 1})
    True
    """
    text = json.dumps(params, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclasses.dataclass(frozen=True)
class MethodEntry:
    """One ``[[methods]]`` entry: a method name, its label, fixed params and a settings grid."""

    name: str
    label: str
    params: Mapping[str, Any]
    grid: Mapping[str, tuple[Any, ...]]

    def settings(self) -> list[dict[str, Any]]:
        """Every combination of the grid (one empty dict when there is no grid)."""
        keys = list(self.grid)
        return [dict(zip(keys, values, strict=True)) for values in itertools.product(*self.grid.values())]


@dataclasses.dataclass(frozen=True)
class Trial:
    """One grid point: its cache ``key`` and its full, JSON-ready parameters."""

    key: str
    params: Mapping[str, Any]


@dataclasses.dataclass(frozen=True)
class SweepSpec:
    """A parsed SPEC (see the module docstring); ``source`` is the file it came from."""

    plants: tuple[str, ...]
    seeds: tuple[int, ...]
    excitation: Mapping[str, Any]
    methods: tuple[MethodEntry, ...]
    trajectories: tuple[Mapping[str, Any], ...]
    base: str = "."
    source: str = "<spec>"

    def trials(self) -> list[Trial]:
        """Every trial of the grid, in order (plant, seed, method, settings)."""
        from piezotrack.sweep.plants import plant_config

        out = []
        configs = {p: plant_config(p, base=self.base).to_dict() for p in self.plants}
        for plant, seed, method in itertools.product(self.plants, self.seeds, self.methods):
            for settings in method.settings():
                params = {
                    "plant": plant,
                    "plant_config": configs[plant],
                    "seed": seed,
                    "method": method.name,
                    "label": method.label,
                    "params": {**method.params, **settings},
                    "settings": settings,
                    "excitation": dict(self.excitation),
                    "trajectories": [dict(t) for t in self.trajectories],
                }
                out.append(Trial(trial_key(params), params))
        return out


def _list(data: Mapping, key: str, where: str, kind: type | tuple) -> list:
    value = data.get(key)
    if not isinstance(value, list) or not value:
        raise ConfigError(f"{where}: {key!r} must be a non-empty list, got {value!r} (the grid would be empty)")
    bad = [v for v in value if not isinstance(v, kind) or isinstance(v, bool)]
    if bad:
        raise ConfigError(f"{where}: {key!r} holds {bad[0]!r}, not a {getattr(kind, '__name__', kind)}")
    return value


#: Most trials one SPEC may describe (plants x seeds x every method's grid combinations). Each trial trains
#: and scores a method (minutes); checking a grid alone takes about 0.1 ms per combination.
MAX_TRIALS = 10_000


def _grid_size(grid: Mapping[str, Any]) -> int:
    """Combinations of a grid, counted from its axis lengths (never expanded)."""
    return math.prod(len(v) for v in grid.values())


def _too_many(at: str, size: int, what: str) -> ConfigError:
    return ConfigError(
        f"{at}: {what} makes {size:,} trials, more than the {MAX_TRIALS:,} one sweep may run; "
        "shorten the grid's lists, or split it into several SPECs"
    )


def _method(entry: Any, i: int, where: str) -> MethodEntry:
    at = f"{where}: methods[{i}]"
    if not isinstance(entry, Mapping):
        raise ConfigError(f"{at} must be a table with name, label, params, grid")
    _unknown(entry, METHOD_KEYS, at)
    from piezotrack.methods import load_methods, make

    name = entry.get("name")
    known = load_methods()
    if name not in known:
        raise ConfigError(f"{at}: unknown method {name!r}; choose one of {', '.join(sorted(known))}")
    params = entry.get("params", {})
    grid = entry.get("grid", {})
    if not isinstance(params, Mapping) or not isinstance(grid, Mapping):
        raise ConfigError(f"{at}: params and grid must be tables")
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise ConfigError(f"{at}: grid {key!r} must be a non-empty list of values, got {values!r}")
        if key in params:
            raise ConfigError(f"{at}: {key!r} is both in params and in grid; keep it in one")
    combinations = _grid_size(grid)
    if combinations > MAX_TRIALS:
        sizes = " x ".join(f"{len(v)} ({k})" for k, v in grid.items())
        raise _too_many(at, combinations, f"the grid {sizes}")
    label = entry.get("label", name)
    method = MethodEntry(str(name), str(label), dict(params), {k: tuple(v) for k, v in grid.items()})
    for settings in method.settings():  # every combination must build (unknown parameters fail here)
        try:
            make(method.name, **method.params, **settings)
        except ConfigError as exc:
            raise ConfigError(f"{at}: {exc}") from None
    return method


def _trajectories(data: Any, where: str) -> tuple[dict[str, Any], ...]:
    at = f"{where}: [trajectories]"
    if not isinstance(data, Mapping):
        raise ConfigError(f"{at} is missing: give sines = [...] and/or [[trajectories.families]]")
    _unknown(data, TRAJECTORY_KEYS, at)
    out: list[dict[str, Any]] = []
    periods = data.get("periods", 2)
    if isinstance(periods, bool) or not isinstance(periods, int) or periods < 2:
        raise ConfigError(f"{at}: periods must be a whole number >= 2 (the first is not scored), got {periods!r}")
    if "sines" in data:
        for w in _list(data, "sines", at, (int, float)):
            if not w > 0:
                raise ConfigError(f"{at}: sines must be angular frequencies > 0 rad/s, got {w!r}")
            out.append(
                {"kind": "sine", "name": f"sine {float(w):g} rad/s", "omega_rad_s": float(w), "periods": periods}
            )
    from piezotrack.trajectories import FAMILIES

    for i, fam in enumerate(data.get("families", [])):
        here = f"{at} families[{i}]"
        if not isinstance(fam, Mapping):
            raise ConfigError(f"{here} must be a table")
        _unknown(fam, FAMILY_KEYS, here)
        family = fam.get("family")
        if family not in FAMILIES:
            raise ConfigError(f"{here}: unknown family {family!r}; known: {', '.join(sorted(FAMILIES))}")
        duration = fam.get("duration_s")
        if isinstance(duration, bool) or not isinstance(duration, (int, float)) or not duration > 0:
            raise ConfigError(f"{here}: duration_s must be a number > 0 s, got {duration!r}")
        settings = fam.get("settings", {})
        if not isinstance(settings, Mapping):
            raise ConfigError(f"{here}: settings must be a table")
        import inspect

        try:
            inspect.signature(FAMILIES[family]).bind(duration_s=1.0, rate_hz=1000.0, **settings)
        except TypeError as exc:
            takes = [p for p in inspect.signature(FAMILIES[family]).parameters if p not in ("duration_s", "rate_hz")]
            raise ConfigError(f"{here}: settings of {family!r}: {exc}; it takes {', '.join(takes)}") from None
        out.append(
            {
                "kind": "family",
                "name": str(fam.get("name", family)),
                "family": family,
                "duration_s": float(duration),
                "skip_s": float(fam.get("skip_s", 0.0)),
                "scale": bool(fam.get("scale", True)),
                "settings": dict(settings),
            }
        )
    if not out:
        raise ConfigError(f"{at} lists no trajectory: give sines = [...] and/or [[trajectories.families]]")
    names = [t["name"] for t in out]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ConfigError(f"{at}: trajectory names repeat ({', '.join(dup)}); give each family a name")
    return tuple(out)


def parse_spec(data: Mapping[str, Any], *, base: str | os.PathLike = ".", source: str = "<spec>") -> SweepSpec:
    """Check a SPEC's mapping (as TOML gives it) and build the :class:`SweepSpec`."""
    _unknown(data, TOP_KEYS, source)
    plants = _list(data, "plants", source, str)
    seeds = _list(data, "seeds", source, int)
    if any(s < 0 for s in seeds):
        raise ConfigError(f"{source}: seeds must be whole numbers >= 0, got {seeds}")
    exc = data.get("excitation", {})
    if not isinstance(exc, Mapping):
        raise ConfigError(f"{source}: [excitation] must be a table")
    _unknown(exc, set(EXCITATION_KEYS), f"{source}: [excitation]")
    excitation = {**EXCITATION_KEYS, **exc}
    if isinstance(excitation["count"], bool) or not isinstance(excitation["count"], int) or excitation["count"] < 2:
        raise ConfigError(f"{source}: [excitation] count must be a whole number >= 2, got {excitation['count']!r}")
    for key in ("duration_s", "velocity_um_s"):
        value = excitation[key]
        if value is None:
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
            raise ConfigError(f"{source}: [excitation] {key} must be a number > 0, got {value!r}")
        excitation[key] = float(value)
    raw_methods = data.get("methods")
    if not isinstance(raw_methods, list) or not raw_methods:
        raise ConfigError(f"{source}: no [[methods]] given (the grid would be empty); add at least one")
    # the size first, from the lists' lengths: a huge grid is refused before any combination is built
    grids = [m.get("grid", {}) if isinstance(m, Mapping) else {} for m in raw_methods]
    if all(isinstance(g, Mapping) and all(isinstance(v, list) for v in g.values()) for g in grids):
        total = len(plants) * len(seeds) * sum(_grid_size(g) for g in grids)
        if total > MAX_TRIALS:
            raise _too_many(
                source,
                total,
                f"{len(plants)} plant(s) x {len(seeds)} seed(s) x "
                f"{sum(_grid_size(g) for g in grids):,} method settings",
            )
    methods = tuple(_method(m, i, source) for i, m in enumerate(raw_methods))
    labels = [(m.label) for m in methods]
    if len(set(labels)) != len(labels):
        raise ConfigError(f"{source}: method labels repeat ({labels}); give each [[methods]] its own label")
    spec = SweepSpec(
        tuple(plants),
        tuple(seeds),
        excitation,
        methods,
        _trajectories(data.get("trajectories"), source),
        str(base),
        source,
    )
    from piezotrack.sweep.plants import plant_config

    for p in spec.plants:  # every plant must resolve now, not in a worker
        plant_config(p, base=spec.base)
    return spec


def load_spec(path: str | os.PathLike) -> SweepSpec:
    """Read and check a SPEC TOML file; relative plant paths are taken from its folder."""
    from piezotrack.io.toml_read import read_toml

    path = Path(path)
    data = read_toml(path, "sweep spec")
    return parse_spec(data, base=path.parent, source=str(path))
