"""A cache of trained models for experiment runs.

Each model is stored as ``<label>-<key>.ptk`` (the model file) plus a JSON
sidecar; the key is a hash of the estimator's constructor arguments, the
data it was trained on, the twin configuration and the package version, so
a rerun with the same settings reuses the model and anything else retrains.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import math
import os
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from piezotrack import __version__
from piezotrack.estimator import json_params, jsonable
from piezotrack.io.atomic import atomic_write_text
from piezotrack.learn.model_file import FORMAT_VERSION, load_model, save_model
from piezotrack.methods import fit_method
from piezotrack.twin import PlantConfig

log = logging.getLogger(__name__)

#: The estimator's constructor arguments as JSON values (kept under its old name).
estimator_params = json_params
_jsonable = jsonable


@dataclasses.dataclass(frozen=True)
class CacheEntry:
    """What the cache did for one model of the run."""

    label: str
    key: str
    status: str  # "trained", "reused" (loaded from the cache) or "shared" (same model earlier in the run)
    train_s: float  # training time, s (for a reused model: when it was trained)
    epochs: int
    best_epoch: int
    best_val_loss: float
    shared_with: str = ""  # the label it shares, or the cache file it was loaded from


class ModelCache:
    """Trained networks in a folder, named by a hash of what determines them.

    Parameters
    ----------
    folder : path-like
        Made if missing. Each model is ``<label>-<key>.ptk`` (a
        :func:`~piezotrack.learn.model_file.save_model` file) with a
        ``.json`` beside it describing what went into the key.
    plant_config : PlantConfig
        Part of every key.
    """

    def __init__(self, folder: str | os.PathLike, plant_config: PlantConfig) -> None:
        self.folder = Path(folder)
        self.plant_config = plant_config
        self.entries: list[CacheEntry] = []
        self._memo: dict[str, tuple[object, str]] = {}

    def key(self, estimator: object, data: Mapping[str, Any]) -> str:
        """16 hex digits of the SHA-256 of the estimator's settings, the data, the plant and the version."""
        description = {
            "estimator": type(estimator).__name__,
            "params": estimator_params(estimator),
            "data": _jsonable(data),
            "plant": _jsonable(self.plant_config.to_dict()),
            "package_version": __version__,
            "model_format": FORMAT_VERSION,  # files of another format are not reused
        }
        text = json.dumps(description, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def fit(
        self,
        label: str,
        estimator: Any,
        data: Mapping[str, Any],
        sources: Callable[[], Mapping[str, Any]],
        *,
        progress: bool = True,
    ) -> Any:
        """``estimator`` fitted: shared from earlier in the run, loaded from the cache, or trained.

        ``sources()`` gives what :func:`~piezotrack.methods.fit_method` takes
        (``{"recordings": ...}`` or ``{"plant": ...}``); it is only called when the
        model has to be trained.
        """
        key = self.key(estimator, data)
        if key in self._memo:
            fitted, first = self._memo[key]
            self._record(label, key, "shared", fitted, 0.0, shared_with=first)
            return fitted
        stored = sorted(self.folder.glob(f"*-{key}.ptk")) if self.folder.is_dir() else []
        path = stored[0] if stored else self.folder / f"{label}-{key}.ptk"
        if path.is_file():
            model = load_model(path)
            estimator.model_ = model
            estimator.history_ = model.meta.get("history", {})
            log.info("reused %s from %s", label, path)
            self._record(label, key, "reused", estimator, float(model.meta.get("train_s", 0.0)), shared_with=path.name)
        else:
            start = time.perf_counter()
            fit_method(estimator, **sources(), progress=progress)
            seconds = time.perf_counter() - start
            model = dataclasses.replace(estimator.model_, meta={**estimator.model_.meta, "train_s": seconds})
            estimator.model_ = model
            self.folder.mkdir(parents=True, exist_ok=True)
            save_model(path, model)
            atomic_write_text(
                path.with_suffix(".json"),
                json.dumps(
                    {
                        "label": label,
                        "key": key,
                        "estimator": type(estimator).__name__,
                        "params": estimator_params(estimator),
                        "data": _jsonable(data),
                        "package_version": __version__,
                        "train_s": seconds,
                    },
                    indent=1,
                    default=str,
                ),
            )
            self._record(label, key, "trained", estimator, seconds)
        self._memo[key] = (estimator, label)
        return estimator

    def _record(self, label: str, key: str, status: str, estimator: Any, seconds: float, shared_with: str = "") -> None:
        h = getattr(estimator, "history_", {}) or {}
        self.entries.append(
            CacheEntry(
                label,
                key,
                status,
                seconds,
                len(h.get("val_loss", [])),
                int(h.get("best_epoch", 0)),
                float(h.get("best_val_loss", math.nan)),
                shared_with,
            )
        )
