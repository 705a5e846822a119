"""Small matplotlib helpers shared by the experiment reports, and the sine-test figures.

Figures are made with :func:`new_figure`, which builds a
:class:`matplotlib.figure.Figure` on the Agg canvas directly (no ``pyplot``,
so no global figure registry, no GUI backend and nothing to close), in the
project's one style (:data:`STYLE`). :func:`save_figure` writes a PNG
atomically: to a temporary file in the target folder, then renamed over the
target, so a report folder never holds a half-written image.

The figures of the paper's sine tests (the demo's and the reproduction's):
:func:`tracking_errors_figure` (error over time, the settle window that scoring
skips shaded, the compensated method's true-position error and a zoom of it),
:func:`error_loops_figure` (hysteresis as the error against the desired
position), :func:`erms_figure` (erms against frequency beside the paper's, with
the sensor's noise floor) and :func:`training_figure` (training curves in µm).
Each returns a :class:`~matplotlib.figure.Figure` whose legend lies outside
its axes (:func:`legend_below`, :func:`legend_right`), so no legend covers data;
frequencies are in Hz with rad/s beside (:func:`hz_title`). The baseline
``"PID"`` (plain PI feedback, the twin's own loop) is labelled
``"PI loop"`` (:data:`DISPLAY_NAMES`).

Examples
--------
>>> import tempfile, pathlib
>>> fig, ax = new_figure()
>>> _ = ax.plot([0, 1], [0, 1], label="a line")
>>> label(ax, "time (s)", "position (µm)", title="example")
>>> path = save_figure(fig, pathlib.Path(tempfile.mkdtemp()) / "line.png")
>>> path.read_bytes()[:8] == b"\\x89PNG\\r\\n\\x1a\\n"
True
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib
import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from piezotrack.errors import DataError
from piezotrack.io.atomic import atomic_write

if TYPE_CHECKING:  # the figures read what the sine stage measured; no import at run time
    from piezotrack.experiments.stages import SineTest

__all__ = [
    "COLORS",
    "DISPLAY_NAMES",
    "METHOD_COLORS",
    "NOISE_FLOOR_GID",
    "SETTLE_GID",
    "STYLE",
    "display_name",
    "error_loops_figure",
    "erms_figure",
    "finish_figure",
    "hz_title",
    "label",
    "legend_below",
    "legend_right",
    "method_color",
    "new_figure",
    "plain_log_ticks",
    "save_figure",
    "tracking_errors_figure",
    "training_figure",
]

#: Line colours in the order reports use them (colour-blind safe, Okabe-Ito).
COLORS: tuple[str, ...] = (
    "#0072B2",  # blue
    "#D55E00",  # vermillion
    "#009E73",  # green
    "#CC79A7",  # purple
    "#E69F00",  # orange
    "#56B4E9",  # sky blue
    "#000000",  # black
)

#: The matplotlib settings every report figure is drawn with.
STYLE: Mapping[str, Any] = {
    "figure.dpi": 100,
    "savefig.dpi": 150,
    "font.size": 9,
    "axes.titlesize": 9,
    "axes.labelsize": 9,
    "legend.fontsize": 8,
    "xtick.labelsize": 8,
    "ytick.labelsize": 8,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "grid.linewidth": 0.6,
    "lines.linewidth": 1.2,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "axes.prop_cycle": matplotlib.cycler(color=list(COLORS)),
    "legend.frameon": False,
}

#: Width of a one-column figure, inches; taller layouts scale the height.
WIDTH_IN = 6.4


def new_figure(
    nrows: int = 1, ncols: int = 1, *, width_in: float = WIDTH_IN, height_in: float | None = None, **subplot_kw: Any
) -> tuple[Figure, Any]:
    """A figure in the report style with a grid of axes, on the Agg canvas.

    Parameters
    ----------
    nrows, ncols : int
        Grid of axes.
    width_in : float
        Figure width, inches.
    height_in : float, optional
        Figure height, inches; by default 2.6 in per row (plus a margin).
    **subplot_kw
        Passed to :meth:`matplotlib.figure.Figure.subplots` (``sharex``...).

    Returns
    -------
    fig : matplotlib.figure.Figure
    axes : Axes or ndarray of Axes
        As :meth:`~matplotlib.figure.Figure.subplots` returns them (squeezed).
    """
    if height_in is None:
        height_in = 2.6 * nrows + 0.6
    with matplotlib.rc_context(dict(STYLE)):
        fig = Figure(figsize=(width_in, height_in), layout="constrained")
        FigureCanvasAgg(fig)
        axes = fig.subplots(nrows, ncols, **subplot_kw)
    # rc_context only applies while artists are created; keep the style for later ones.
    for ax in np.atleast_1d(axes).ravel():
        ax.set_prop_cycle(STYLE["axes.prop_cycle"])
    return fig, axes


def label(ax: Axes, xlabel: str, ylabel: str, *, title: str | None = None, legend: bool | None = None) -> None:
    """Label an axes; ``legend=None`` adds a legend when any line has a label."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    if legend is None:
        legend = any(not h.get_label().startswith("_") for h in ax.get_lines())
    if legend:
        ax.legend(loc="best")


def save_figure(fig: Figure, path: str | os.PathLike, *, dpi: float | None = None) -> Path:
    """Write ``fig`` as a PNG to ``path`` atomically (temporary file, then rename).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : str or path-like
        Must end in ``.png``; missing folders are made.
    dpi : float, optional
        Resolution; :data:`STYLE`'s ``savefig.dpi`` by default.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    DataError
        If ``path`` does not end in ``.png``.
    """
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise DataError(f"cannot save a figure to {path}: give a file name ending in .png")
    with matplotlib.rc_context(dict(STYLE)), atomic_write(path, "wb") as handle:
        fig.savefig(handle, format="png", dpi=dpi or STYLE["savefig.dpi"])
    return path


# --------------------------------------------------------------------------- legends and names

#: How figures and tables name a method whose code name says less ("PID" is plain PI feedback).
DISPLAY_NAMES: Mapping[str, str] = {"PID": "PI loop"}

#: ``gid`` of the sensor noise-floor line of :func:`erms_figure`.
NOISE_FLOOR_GID = "noise-floor"

#: ``gid`` of the shaded settle window and its end line in :func:`tracking_errors_figure`.
SETTLE_GID = "settle-window"


def display_name(method: str) -> str:
    """The name figures show for ``method`` (:data:`DISPLAY_NAMES`, else itself)."""
    return DISPLAY_NAMES.get(method, method)


def hz_title(omega_rad_s: float) -> str:
    """A sine's frequency in Hz with rad/s beside: ``"0.80 Hz (5 rad/s)"``.

    >>> hz_title(50)
    '7.96 Hz (50 rad/s)'
    """
    return f"{omega_rad_s / (2 * math.pi):.2f} Hz ({omega_rad_s:g} rad/s)"


def _unique_handles(axes: Sequence[Axes]) -> tuple[list[Any], list[str]]:
    handles, labels = [], []
    for ax in axes:
        for h, name in zip(*ax.get_legend_handles_labels(), strict=True):
            if name not in labels:
                handles.append(h)
                labels.append(name)
    return handles, labels


def legend_below(fig: Figure, axes: Any, *, ncol: int | None = None) -> Any:
    """One legend for every labelled artist of ``axes``, in a row under the axes (outside them)."""
    handles, labels = _unique_handles(list(np.atleast_1d(axes).ravel()))
    ncol = ncol or min(len(labels), 3) or 1
    with matplotlib.rc_context(dict(STYLE)):
        return fig.legend(handles, labels, loc="outside lower center", ncol=ncol)


def finish_figure(fig: Figure, axes: Any, title: str, *, ncol: int | None = None) -> Figure:
    """``fig`` with one legend under ``axes`` (:func:`legend_below`) and ``title`` over it all; returns ``fig``."""
    legend_below(fig, axes, ncol=ncol)
    fig.suptitle(title)
    return fig


def legend_right(ax: Axes) -> Any:
    """The axes' legend to the right of it, outside the data area."""
    with matplotlib.rc_context(dict(STYLE)):
        return ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)


# --------------------------------------------------------------------------- sine-test figures


#: One colour per method in every sine-test figure (the reproduction's report uses the same).
METHOD_COLORS: Mapping[str, str] = {
    "Closed-LSTM": COLORS[0],
    "Open-LSTM": COLORS[1],
    "PI-PISMC": COLORS[2],
    "PID": COLORS[3],
}


def method_color(method: str) -> str:
    """The colour of ``method`` (:data:`METHOD_COLORS`; ILC variants and others get their own)."""
    if method in METHOD_COLORS:
        return METHOD_COLORS[method]
    if method.startswith("RBF-ILC"):
        return COLORS[4]
    if method.startswith("ILC"):
        return COLORS[5]
    return COLORS[6]


def _color(method: str, methods: Sequence[str] = ()) -> str:
    return method_color(method)


def plain_log_ticks(axis: Any) -> None:
    """Tick labels of a log axis as plain numbers (0.05, 0.1, 1), not powers of ten."""
    from matplotlib.ticker import FuncFormatter

    def minor(v: float, _: Any) -> str:
        lo, hi = sorted(axis.get_view_interval())
        narrow = lo > 0 and hi / lo < 10  # under a decade: few majors, so label every minor tick
        return f"{v:.2g}" if narrow or f"{v:.1g}"[0] in "25" else ""

    axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    axis.set_minor_formatter(FuncFormatter(minor))


def _error(run: Any, signal: str, end: int) -> np.ndarray:
    return np.asarray(run[signal][:end] - run["desired"][:end])


def tracking_errors_figure(
    sines: Mapping[float, SineTest], *, compensated: str = "Closed-LSTM", methods: Sequence[str] | None = None
) -> Figure:
    """Tracking error over time at each frequency, and a zoom of the compensated method's.

    Left, every method's measured error ``y - yd`` (µm) over the whole run, the
    compensated method's true-position error beside it, and the settle window
    that scoring skips (the first period: the twin starts from virgin hysteresis
    at rest, so its start transient is no part of the figures) shaded. Right,
    the compensated method alone over the scored window: measured (with the
    sensor's noise) and true position, so its residual structure can be seen.

    Parameters
    ----------
    sines : mapping of float to SineTest
        By w, rad/s (:func:`piezotrack.experiments.stages.sine_tests`).
    compensated : str
        The method zoomed into; it must have run with a true position.
    methods : sequence of str, optional
        The methods drawn left, and their colour order (default: each test's, PID first).
    """
    n = len(sines)
    fig, axes = new_figure(n, 2, width_in=7.6, height_in=1.9 * n + 0.9, squeeze=False)
    for row, (w, test) in zip(axes, sines.items(), strict=True):
        names = list(methods or test.runs)
        left, right = row
        end = test.end
        for name in reversed(names):  # the baseline first, behind the others
            run = test.runs[name]
            left.plot(
                run.time[:end],
                _error(run, "actual", end),
                lw=0.6,
                color=_color(name, names),
                label=f"{display_name(name)}, measured",
            )
        run = test.runs[compensated]
        left.plot(
            run.time[:end],
            _error(run, "true", end),
            lw=0.6,
            color="k",
            label=f"{display_name(compensated)}, true position",
        )
        left.axvspan(
            0.0,
            test.skip_s,
            color="0.5",
            alpha=0.15,
            lw=0,
            gid=SETTLE_GID,
            label="settle window, not scored: the first period (the twin starts at rest, virgin hysteresis)",
        )
        left.axvline(
            test.skip_s, color="k", lw=0.7, ls=":", gid=SETTLE_GID, label="scoring starts (after the first period)"
        )
        label(left, "time (s)", "y - yd (µm)", title=hz_title(w), legend=False)
        k = int(round(test.skip_s / run.dt))
        t = run.time[k:end]
        measured, true = _error(run, "actual", end)[k:], _error(run, "true", end)[k:]
        right.plot(
            t,
            measured,
            lw=0.5,
            color=_color(compensated, names),
            alpha=0.55,
            label=f"{display_name(compensated)}, measured",
        )
        right.plot(t, true, lw=0.8, color="k", label=f"{display_name(compensated)}, true position")
        label(right, "time (s)", "y - yd (µm)", title=f"{hz_title(w)}: {display_name(compensated)} zoom", legend=False)
    return finish_figure(fig, axes, "Tracking error of the sines 30 + 30 sin(w t) µm (cf. paper Fig. 15)", ncol=2)


def error_loops_figure(
    sines: Mapping[float, SineTest],
    *,
    columns: Sequence[Sequence[str]] = (("PID",), ("Closed-LSTM",)),
    compensated: str = "Closed-LSTM",
) -> Figure:
    """Hysteresis as the tracking error against the desired position, after the first period.

    One row per frequency, one column per group of ``columns`` (each its own
    error scale: the PI loop's loop is tens of times the compensated one's). The
    compensated method shows its measured error (light) and its true-position
    error (dark).
    """
    n = len(sines)
    ncols = len(columns)
    order = [m for group in columns for m in group]
    fig, axes = new_figure(n, ncols, width_in=3.6 * ncols + 0.4, height_in=1.9 * n + 0.9, squeeze=False)
    for row, (w, test) in zip(axes, sines.items(), strict=True):
        for ax, group in zip(row, columns, strict=True):
            for name in group:
                run = test.runs[name]
                k = int(round(test.skip_s / run.dt))
                yd = np.asarray(run["desired"][k : test.end])
                alpha = 0.45 if name == compensated else 1.0
                ax.plot(
                    yd,
                    np.asarray(run["actual"][k : test.end]) - yd,
                    lw=0.5,
                    color=_color(name, order),
                    alpha=alpha,
                    label=f"{display_name(name)}, measured",
                )
                if name == compensated and "true" in run:
                    ax.plot(
                        yd,
                        np.asarray(run["true"][k : test.end]) - yd,
                        lw=0.7,
                        color="k",
                        label=f"{display_name(name)}, true position",
                    )
            names = " and ".join(display_name(m) for m in group)
            label(ax, "desired yd (µm)", "y - yd (µm)", title=f"{hz_title(w)}: {names}", legend=False)
    return finish_figure(
        fig,
        axes,
        "Hysteresis as tracking error against desired position (cf. paper Fig. 14, y = yd subtracted)",
        ncol=3,
    )


def erms_figure(
    sines: Mapping[float, SineTest],
    paper_rows: Mapping[float, Mapping[str, Sequence[float]]],
    *,
    noise_rms_um: float,
    methods: Sequence[str],
    compensated: str = "Closed-LSTM",
    paper_label: str = "paper",
) -> Figure:
    """erms against frequency, each measured point beside the paper's, with the sensor's noise floor.

    Parameters
    ----------
    sines : mapping of float to SineTest
    paper_rows : mapping
        :data:`piezotrack.experiments.paper.TABLE3`: by w, per method, ``(emax, erms, eaver)``.
    noise_rms_um : float
        The twin's sensor noise, µm rms (the plant configuration's
        ``sensor.noise_rms_um``): the measured erms cannot go below it.
    methods : sequence of str
        The methods drawn (each in ``paper_rows``).
    compensated : str
        The method whose true-position erms is drawn too.
    paper_label : str
        How the paper's points are labelled.
    """
    fig, ax = new_figure(width_in=7.2, height_in=3.8)
    ws = list(sines)
    f = np.array(ws) / (2 * math.pi)
    for name in methods:
        c = _color(name, methods)
        ax.plot(f, [sines[w].errors[name].erms_um for w in ws], "o-", color=c, label=f"{display_name(name)}")
        ax.plot(
            f * 1.06,
            [paper_rows[w][name][1] for w in ws],
            "x:",
            color=c,
            ms=6,
            label=f"{display_name(name)}, {paper_label}",
        )
        if name == compensated:
            ax.plot(
                f,
                [sines[w].true_errors[name].erms_um for w in ws],
                "s--",
                color=c,
                mfc="none",
                label=f"{display_name(name)}, true position",
            )
    ax.axhline(
        noise_rms_um,
        color="0.4",
        lw=0.9,
        ls="-.",
        gid=NOISE_FLOOR_GID,
        label=f"sensor noise floor ({noise_rms_um:g} µm rms)",
    )
    ax.set_xscale("log")
    ax.set_yscale("log")
    from matplotlib.ticker import FixedFormatter, FixedLocator, NullLocator

    ax.xaxis.set_major_locator(FixedLocator(f))
    ax.xaxis.set_major_formatter(FixedFormatter([f"{x:.2f}" for x in f]))
    ax.xaxis.set_minor_locator(NullLocator())
    plain_log_ticks(ax.yaxis)
    top = ax.secondary_xaxis("top", functions=(lambda x: x * 2 * math.pi, lambda x: x / (2 * math.pi)))
    top.xaxis.set_major_locator(FixedLocator(ws))
    top.xaxis.set_major_formatter(FixedFormatter([f"{w:g}" for w in ws]))
    top.xaxis.set_minor_locator(NullLocator())
    top.set_xlabel("w (rad/s)")
    label(
        ax,
        "frequency (Hz)",
        "erms (µm)",
        legend=False,
        title=f"erms against frequency, {f[0]:.2f}-{f[-1]:.2f} Hz (cf. paper Fig. 16)",
    )
    legend_right(ax)
    return fig


def training_figure(histories: Mapping[str, Mapping[str, Any]]) -> Figure:
    """Training and validation error per epoch in µm, one colour per model.

    A history's losses are mean squared errors of the normalised target
    (:func:`piezotrack.learn.training.train_network`), so
    ``sqrt(loss) * output_std_um`` is the rms error of the network's output in
    µm exactly. A history without ``output_std_um`` is drawn as its normalised
    loss (and its label says so).
    """
    fig, ax = new_figure(width_in=7.2, height_in=3.4)
    scaled = all("output_std_um" in h for h in histories.values())
    for i, (name, h) in enumerate(histories.items()):
        if not h.get("val_loss"):
            continue
        scale = float(h["output_std_um"]) if scaled else 1.0

        def to_um(losses: Sequence[float], scale: float = scale) -> np.ndarray:
            return np.sqrt(np.asarray(losses, dtype=float)) * scale if scaled else np.asarray(losses, dtype=float)

        x = np.arange(1, len(h["val_loss"]) + 1)
        c = COLORS[i % len(COLORS)]
        ax.plot(x, to_um(h["train_loss"]), color=c, lw=0.9, label=f"{name}, training")
        ax.plot(x, to_um(h["val_loss"]), color=c, ls="--", label=f"{name}, validation")
        best = int(h.get("best_epoch", int(np.argmin(h["val_loss"])) + 1))
        ax.plot(
            [best],
            to_um([h["val_loss"][best - 1]]),
            "o",
            color=c,
            mfc="none",
            label=f"{name}, best epoch ({best}), kept",
        )
    ax.set_yscale("log")
    plain_log_ticks(ax.yaxis)
    ylabel = "rms error (µm) = √loss × output std" if scaled else "loss (normalised squared error, Eq. 12)"
    title = "Training curves: rms error of the network's output per epoch" if scaled else "Training curves"
    label(ax, "epoch", ylabel, title=title, legend=False)
    legend_right(ax)
    return fig
