"""The simple inverses a careful engineer tries first, and the table that scores a model against them.

A learned inverse is worth using only where it beats these on data it did
not train on:

* the **trivial** inverse: in closed loop, reference = actual (the loop is
  taken to follow perfectly); in open loop, a least-squares gain and offset
  from displacement to voltage (:func:`fit_gain_offset`);
* a **linear FIR inverse with preview** (:func:`fit_fir_inverse`): the target
  at sample k as a least-squares combination of the input at k − past … k +
  future and a constant.

:func:`score_inverses` scores any set of predictions against the recorded
target in its physical unit (µm or V) and returns a :class:`ValidationTable`,
which says whether the learned inverse beat the simple ones
(:meth:`ValidationTable.learned_beats_simple`). Pure NumPy: no torch.

Examples
--------
>>> rng = np.random.default_rng(0)
>>> u = np.cumsum(rng.normal(size=2000))
>>> y = 0.5 * u + np.r_[u[1:], u[-1]] * 0.2 + 1.0        # the target leads the input by one sample
>>> fir = fit_fir_inverse([u], [y], past=2, future=2)
>>> float(np.max(np.abs(fir.predict(u)[2:-2] - y[2:-2]))) < 1e-9
True
>>> table = score_inverses({"model": [y + 0.1], "FIR": [fir.predict(u)], "trivial": [u]}, [y], unit="µm")
>>> table.best_simple().name, table.learned_beats_simple()
('FIR', False)
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from piezotrack.errors import DataError
from piezotrack.trajectory import unit_shown

__all__ = [
    "FIRInverse",
    "GainOffset",
    "ValidationRow",
    "ValidationTable",
    "TRIVIAL",
    "FIR",
    "LINEAR",
    "SIMPLE",
    "LEARNED_MARGIN",
    "fit_fir_inverse",
    "fit_gain_offset",
    "score_inverses",
]

#: Row names of the simple inverses (any other row is a learned or chosen model).
TRIVIAL = "trivial"
FIR = "FIR"
#: The linear inverse as a model (``train --method linear``): simple, though it is a model.
LINEAR = "linear"
#: Rows whose name starts with one of these are simple inverses.
SIMPLE = (TRIVIAL, FIR, LINEAR)

#: A learned inverse "beats" a simple one when its rms error is lower by more than this share of the
#: simple one's error (1 %), so a tie within rounding is not claimed as a win.
LEARNED_MARGIN = 0.01

#: Rows per block of the normal equations (see :func:`piezotrack.learn.networks.least_squares`).
_BLOCK_ROWS = 4096


def _as_list(arrays: Sequence[np.ndarray] | np.ndarray, what: str) -> list[np.ndarray]:
    if isinstance(arrays, np.ndarray):
        arrays = [arrays]
    out = [np.asarray(a, dtype=float).reshape(-1) for a in arrays]
    if not out:
        raise DataError(f"no {what} given")
    return out


def _masks(masks: Sequence[np.ndarray] | None, inputs: list[np.ndarray]) -> list[np.ndarray]:
    if masks is None:
        return [np.ones(x.shape[0], bool) for x in inputs]
    masks = [np.asarray(m, bool).reshape(-1) for m in masks]
    if len(masks) != len(inputs) or any(m.shape[0] != x.shape[0] for m, x in zip(masks, inputs, strict=True)):
        raise DataError("each mask must have one entry per sample of its input")
    return masks


def _check_pairs(inputs: list[np.ndarray], targets: list[np.ndarray]) -> None:
    if len(inputs) != len(targets):
        raise DataError(f"{len(inputs)} inputs but {len(targets)} targets; give one target per input")
    for i, (x, t) in enumerate(zip(inputs, targets, strict=True)):
        if x.shape[0] != t.shape[0]:
            raise DataError(f"recording {i}: input has {x.shape[0]} samples, target {t.shape[0]}")
        if not (np.isfinite(x).all() and np.isfinite(t).all()):
            raise DataError(f"recording {i}: input or target holds NaN or inf")


def _taps(x: np.ndarray, past: int, future: int) -> np.ndarray:
    """(n, past + future + 1) matrix of x(k − past … k + future), the ends padded with the edge samples."""
    padded = np.pad(x, (past, future), mode="edge")
    width = past + future + 1
    return np.lib.stride_tricks.sliding_window_view(padded, width)


@dataclasses.dataclass(frozen=True)
class FIRInverse:
    """target(k) ≈ Σ_i coef[i] · x(k − past + i) + offset; the ends see the edge sample repeated.

    Attributes
    ----------
    past, future : int
        Samples of the input before and after k that the inverse weighs (future = preview).
    coef : ndarray of shape (past + future + 1,)
    offset : float
    """

    past: int
    future: int
    coef: np.ndarray
    offset: float

    def predict(self, x: np.ndarray) -> np.ndarray:
        """The inverse's output for input ``x`` (n,), same unit as the target it was fitted to."""
        x = np.asarray(x, dtype=float).reshape(-1)
        return _taps(x, self.past, self.future) @ self.coef + self.offset


def fit_fir_inverse(
    inputs: Sequence[np.ndarray] | np.ndarray,
    targets: Sequence[np.ndarray] | np.ndarray,
    *,
    past: int,
    future: int,
    masks: Sequence[np.ndarray] | None = None,
) -> FIRInverse:
    """Least-squares FIR inverse with ``past`` samples of history and ``future`` samples of preview.

    Parameters
    ----------
    inputs, targets : list of ndarray of shape (n_i,)
        What the inverse sees (closed loop: the measured position, µm; open
        loop: the displacement) and what it must give back (the reference,
        µm; the voltage, V), one pair per recording.
    past, future : int
        Taps before and after the present sample (>= 0).
    masks : list of bool ndarray, optional
        Samples to fit on (True); e.g. False where a loop was saturated.

    Notes
    -----
    The normal equations are summed in float64 over fixed blocks of rows in a
    fixed order, so the same data give the same coefficients on any machine.
    """
    if past < 0 or future < 0:
        raise DataError(f"FIR taps must be >= 0, got past={past}, future={future}")
    inputs, targets = _as_list(inputs, "inputs"), _as_list(targets, "targets")
    _check_pairs(inputs, targets)
    masks = _masks(masks, inputs)
    width = past + future + 1
    # Scale the input so the normal equations stay well conditioned whatever the unit.
    all_x = np.concatenate(inputs)
    centre, scale = float(np.mean(all_x)), float(np.std(all_x)) or 1.0
    gram = np.zeros((width + 1, width + 1))
    rhs = np.zeros(width + 1)
    rows = 0
    for x, t, m in zip(inputs, targets, masks, strict=True):
        a_all = _taps((x - centre) / scale, past, future)
        for start in range(0, x.shape[0], _BLOCK_ROWS):
            keep = m[start : start + _BLOCK_ROWS]
            a = a_all[start : start + _BLOCK_ROWS][keep]
            a = np.concatenate([a, np.ones((a.shape[0], 1))], axis=1)
            gram += np.einsum("ni,nj->ij", a, a, optimize=False)
            rhs += np.einsum("ni,n->i", a, t[start : start + _BLOCK_ROWS][keep], optimize=False)
            rows += a.shape[0]
    if rows < 2 * (width + 1):
        raise DataError(f"{rows} samples to fit a {width}-tap FIR inverse; give at least {2 * (width + 1)}")
    sol = np.linalg.lstsq(gram, rhs, rcond=None)[0]
    coef = sol[:-1] / scale
    return FIRInverse(past=past, future=future, coef=coef, offset=float(sol[-1] - coef.sum() * centre))


@dataclasses.dataclass(frozen=True)
class GainOffset:
    """target ≈ gain · x + offset (the trivial open-loop inverse)."""

    gain: float
    offset: float

    def predict(self, x: np.ndarray) -> np.ndarray:
        return self.gain * np.asarray(x, dtype=float) + self.offset


def fit_gain_offset(
    inputs: Sequence[np.ndarray] | np.ndarray,
    targets: Sequence[np.ndarray] | np.ndarray,
    masks: Sequence[np.ndarray] | None = None,
) -> GainOffset:
    """Least-squares gain and offset from ``inputs`` to ``targets`` (an FIR inverse with one tap).

    >>> fit_gain_offset([np.array([0.0, 1.0, 2.0, 3.0])], [np.array([1.0, 3.0, 5.0, 7.0])])
    GainOffset(gain=2.0, offset=1.0)
    """
    fir = fit_fir_inverse(inputs, targets, past=0, future=0, masks=masks)
    return GainOffset(gain=round(float(fir.coef[0]), 12), offset=round(float(fir.offset), 12))


@dataclasses.dataclass(frozen=True)
class ValidationRow:
    """One inverse's score: rms error in the target's unit and as a share of the target's rms."""

    name: str
    rms_error: float
    percent_of_rms: float
    note: str = ""


@dataclasses.dataclass(frozen=True)
class ValidationTable:
    """Scores of inverses on held-out data, in physical units.

    Attributes
    ----------
    rows : tuple of ValidationRow
        The first row is the model being judged (the learned inverse); the
        rows named :data:`TRIVIAL` and :data:`FIR` (or starting with them) are
        the simple inverses.
    unit : str
        The target's unit ("µm" or "V").
    target_rms : float
        The rms of the target about its mean, in ``unit`` (the percentages' base).
    held_out : str
        Which recordings or time blocks were scored.
    samples : int
        Samples scored.
    """

    rows: tuple[ValidationRow, ...]
    unit: str
    target_rms: float
    held_out: str = ""
    samples: int = 0

    def row(self, name: str) -> ValidationRow:
        for r in self.rows:
            if r.name == name:
                return r
        raise KeyError(f"no row {name!r} in the validation table; rows: {', '.join(r.name for r in self.rows)}")

    @property
    def learned(self) -> ValidationRow:
        return self.rows[0]

    def simple_rows(self) -> list[ValidationRow]:
        return [r for r in self.rows[1:] if r.name.startswith(SIMPLE)]

    def best_simple(self) -> ValidationRow:
        """The simple inverse with the lowest rms error."""
        simple = self.simple_rows()
        if not simple:
            raise KeyError("the validation table has no simple inverse to compare with")
        return min(simple, key=lambda r: r.rms_error)

    def learned_beats_simple(self, margin: float = LEARNED_MARGIN) -> bool:
        """Whether the first row's error is below every simple inverse's by more than ``margin`` of it."""
        best = self.best_simple()
        return self.learned.rms_error < (1.0 - margin) * best.rms_error

    def verdict(self) -> str:
        """One line: did the learned inverse beat the simple ones, by how much."""
        best, learned = self.best_simple(), self.learned
        ratio = learned.rms_error / best.rms_error if best.rms_error > 0 else math.inf
        unit = unit_shown(self.unit)
        if self.learned_beats_simple():
            return (
                f"{learned.name} beats the best simple inverse ({best.name}) on validation: "
                f"{_num(learned.rms_error)} against {_num(best.rms_error)} {unit} rms ({ratio:.2f}x)"
            )
        return (
            f"{learned.name} does NOT beat the simple inverse {best.name} on validation: "
            f"{_num(learned.rms_error)} against {_num(best.rms_error)} {unit} rms ({ratio:.2f}x)"
        )

    def format(self) -> str:
        """A text table, one row per inverse."""
        unit = unit_shown(self.unit)
        name_w = max(len("inverse"), *(len(r.name) for r in self.rows))
        lines = [
            f"validation on {self.held_out or 'held-out data'} ({self.samples} samples, target rms "
            f"{_num(self.target_rms)} {unit}):",
            f"  {'inverse':<{name_w}}  {'rms error':>12}  {'% of rms':>9}",
        ]
        for r in self.rows:
            note = f"  {r.note}" if r.note else ""
            lines.append(f"  {r.name:<{name_w}}  {_num(r.rms_error) + ' ' + unit:>12}  {r.percent_of_rms:>8.2f}%{note}")
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        return {
            "unit": self.unit,
            "target_rms": self.target_rms,
            "held_out": self.held_out,
            "samples": self.samples,
            "rows": [dataclasses.asdict(r) for r in self.rows],
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ValidationTable:
        """The table :meth:`to_dict` wrote (e.g. read back from a model file's description)."""
        try:
            rows = tuple(
                ValidationRow(
                    name=str(r["name"]),
                    rms_error=float(r["rms_error"]),
                    percent_of_rms=float(r["percent_of_rms"]),
                    note=str(r.get("note", "")),
                )
                for r in data["rows"]
            )
            return cls(
                rows=rows,
                unit=str(data["unit"]),
                target_rms=float(data["target_rms"]),
                held_out=str(data.get("held_out", "")),
                samples=int(data.get("samples", 0)),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise DataError(
                f"the stored validation table is malformed ({exc}); retrain or re-validate the model"
            ) from None


def _num(x: float) -> str:
    return f"{x:.4g}"


def score_inverses(
    predictions: Mapping[str, Sequence[np.ndarray]],
    targets: Sequence[np.ndarray] | np.ndarray,
    unit: str,
    masks: Sequence[np.ndarray] | None = None,
    *,
    held_out: str = "",
    notes: Mapping[str, str] | None = None,
) -> ValidationTable:
    """Score each inverse's predictions against the recorded targets, in ``unit``.

    Parameters
    ----------
    predictions : mapping of name to list of ndarray
        Each inverse's output, one array per target recording; the first
        entry is the model being judged.
    targets : list of ndarray
        The recorded target (reference µm, or voltage V).
    masks : list of bool ndarray, optional
        Samples that count (e.g. where the loop was not saturated).
    """
    targets = _as_list(targets, "targets")
    masks = _masks(masks, targets)
    if not predictions:
        raise DataError("no predictions to score")
    t_all = np.concatenate([t[m] for t, m in zip(targets, masks, strict=True)])
    if t_all.size == 0:
        raise DataError("no samples left to score (every sample masked out)")
    target_rms = float(np.sqrt(np.mean((t_all - t_all.mean()) ** 2)))
    rows = []
    for name, preds in predictions.items():
        preds = _as_list(preds, f"predictions of {name}")
        if len(preds) != len(targets) or any(p.shape != t.shape for p, t in zip(preds, targets, strict=True)):
            raise DataError(f"the predictions of {name} do not match the targets in number or length")
        err = np.concatenate([(p - t)[m] for p, t, m in zip(preds, targets, masks, strict=True)])
        rms = float(np.sqrt(np.mean(err**2))) if np.isfinite(err).all() else math.inf
        pct = 100.0 * rms / target_rms if target_rms > 0 else math.inf
        rows.append(ValidationRow(name=name, rms_error=rms, percent_of_rms=pct, note=(notes or {}).get(name, "")))
    return ValidationTable(
        rows=tuple(rows), unit=unit, target_rms=target_rms, held_out=held_out, samples=int(t_all.size)
    )
