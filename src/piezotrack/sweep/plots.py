"""The sweep's figures: erms of each method on each trajectory, per plant (PNG)."""

from __future__ import annotations

import math
import os
from collections import defaultdict
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["plot_erms"]


def plot_erms(out: str | os.PathLike, results: Sequence[Mapping[str, Any]]) -> list[Path]:
    """One bar chart per plant, ``DIR/erms_<plant>.png``: mean measured erms (µm, log scale)
    of each method label and plain PID on each trajectory, over seeds and settings, with the
    min-max range as error bars and the sensor-noise floor as a line."""
    from piezotrack.experiments.figures import label, new_figure, save_figure

    by_plant: dict[str, dict[str, dict[str, list[float]]]] = defaultdict(lambda: defaultdict(lambda: defaultdict(list)))
    noise: dict[str, float] = {}
    order: dict[str, list[str]] = defaultdict(list)
    has_pid = any(result["params"]["method"] == "pid" for result in results)
    for result in results:
        for row in result["rows"]:
            if row.get("status") != "ok":
                continue
            plant, traj = row["plant"], row["trajectory"]
            if traj not in order[plant]:
                order[plant].append(traj)
            by_plant[plant][row["label"]][traj].append(row["erms_um"])
            if not has_pid:  # plain PID on the same trajectory, unless the SPEC runs it as a method
                by_plant[plant]["PID"][traj].append(row["pid_erms_um"])
            noise[plant] = row["noise_rms_um"]
    paths = []
    for plant, methods in by_plant.items():
        trajs = order[plant]
        fig, ax = new_figure(width_in=max(6.4, 1.2 * len(trajs) + 2))
        width = 0.8 / len(methods)
        x = np.arange(len(trajs))
        for i, (name, values) in enumerate(methods.items()):
            mean = np.array([np.mean(values[t]) if values[t] else np.nan for t in trajs])
            lo = np.array([np.min(values[t]) if values[t] else np.nan for t in trajs])
            hi = np.array([np.max(values[t]) if values[t] else np.nan for t in trajs])
            ax.bar(
                x + (i - (len(methods) - 1) / 2) * width,
                mean,
                width,
                label=name,
                yerr=np.vstack([mean - lo, hi - mean]),
                capsize=2,
            )
        if noise.get(plant) and math.isfinite(noise[plant]):
            ax.axhline(noise[plant], color="k", ls="--", lw=0.8, label="sensor noise rms")
        ax.set_xticks(x, trajs, rotation=20)
        ax.set_yscale("log")
        label(ax, "trajectory", "erms, measured (µm)", title=f"plant {plant}", legend=True)
        safe = "".join(c if c.isalnum() or c in "-_" else "_" for c in Path(plant).stem)
        paths.append(save_figure(fig, Path(out) / f"erms_{safe}.png"))
    return paths
