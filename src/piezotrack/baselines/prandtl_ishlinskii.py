"""The Prandtl-Ishlinskii (PI) hysteresis model and its analytic inverse.

The model is a weighted sum of play (backlash) operators plus an offset,

    y(k) = sum_i w_i * H_{r_i}[u](k) + c,
    H_r[u](k) = max(u(k) - r, min(u(k) + r, H_r[u](k-1))),

with thresholds ``0 = r_0 < r_1 < ... < r_m`` (V) and weights ``w_i >= 0``
(µm/V) identified by non-negative least squares. Every operator starts from
the demagnetised state ``H_r[u](-1) = 0``, which is the state of a piezo
loaded monotonically from 0 V (the twin's rest state).

The inverse is again a PI model (Kuhnen's closed form): with partial sums
``W_i = w_0 + ... + w_i``,

    r'_i = sum_{j<=i} w_j * (r_i - r_j),
    w'_0 = 1 / w_0,   w'_i = -w_i / (W_i * W_{i-1}),
    u(k) = sum_i w'_i * H_{r'_i}[y - c](k),

which is exact (``inverse(predict(u)) == u``) whenever ``w_0 > 0``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numba import njit
from scipy.optimize import nnls

from piezotrack.errors import DataError, EnvelopeError
from piezotrack.methods import check_fitted

__all__ = ["DEFAULT_THRESHOLDS_V", "PrandtlIshlinskii", "inverse_parameters", "play"]

#: Thresholds for a 0-150 V input: 0, 15, ..., 135 V.
DEFAULT_THRESHOLDS_V: tuple[float, ...] = tuple(15.0 * i for i in range(10))


@njit(cache=True)
def _play(u: np.ndarray, r: np.ndarray, out: np.ndarray) -> None:
    state = np.zeros(r.shape[0])
    for k in range(u.shape[0]):
        for i in range(r.shape[0]):
            state[i] = max(u[k] - r[i], min(u[k] + r[i], state[i]))
            out[k, i] = state[i]


def play(u: np.ndarray, thresholds: Sequence[float] | np.ndarray) -> np.ndarray:
    """Outputs of play operators driven by ``u``, each from the state 0.

    Parameters
    ----------
    u : ndarray of shape (n,)
        Input (V for the forward model, µm for the inverse).
    thresholds : sequence of m floats, >= 0
        Half-widths of the backlash of each operator, in the unit of ``u``.

    Returns
    -------
    ndarray of shape (n, m)

    Examples
    --------
    >>> play(np.array([0.0, 2.0, 4.0, 1.0, -3.0]), [0.0, 1.0])
    array([[ 0.,  0.],
           [ 2.,  1.],
           [ 4.,  3.],
           [ 1.,  2.],
           [-3., -2.]])
    """
    u = np.ascontiguousarray(u, dtype=float)
    r = np.ascontiguousarray(thresholds, dtype=float)
    if u.ndim != 1 or r.ndim != 1:
        raise DataError(f"play needs a 1-D input and 1-D thresholds, got {u.shape} and {r.shape}")
    if (r < 0).any():
        raise DataError(f"play thresholds must be >= 0, got {r}")
    out = np.empty((u.shape[0], r.shape[0]))
    _play(u, r, out)
    return out


def inverse_parameters(
    weights: np.ndarray, thresholds: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Kuhnen's inverse of a PI model: ``(inverse_weights, inverse_thresholds)``.

    Parameters
    ----------
    weights : ndarray of shape (m,), µm/V, >= 0 with ``weights[0] > 0``
    thresholds : ndarray of shape (m,), V, increasing with ``thresholds[0] == 0``

    Returns
    -------
    inverse_weights : ndarray of shape (m,), V/µm
    inverse_thresholds : ndarray of shape (m,), µm

    Examples
    --------
    >>> w, r = inverse_parameters(np.array([0.5, 0.5]), np.array([0.0, 2.0]))
    >>> w.tolist(), r.tolist()
    ([2.0, -1.0], [0.0, 1.0])
    """
    w = np.asarray(weights, dtype=float)
    r = np.asarray(thresholds, dtype=float)
    if w[0] <= 0:
        raise DataError(
            "the PI model has no inverse: the weight of the zero-threshold operator is "
            f"{w[0]:g}; it must be > 0 (does the data excite the whole input range?)"
        )
    partial = np.cumsum(w)
    r_inv = np.array([np.sum(w[: i + 1] * (r[i] - r[: i + 1])) for i in range(r.size)])
    w_inv = np.empty_like(w)
    w_inv[0] = 1.0 / w[0]
    w_inv[1:] = -w[1:] / (partial[1:] * partial[:-1])
    return w_inv, r_inv


class PrandtlIshlinskii:
    """A PI hysteresis model, voltage (V) -> position (µm), with its analytic inverse.

    Parameters
    ----------
    thresholds : sequence of float, V
        Play-operator thresholds, increasing, starting at 0.
    fit_offset : bool
        Identify a constant offset ``c`` (µm, either sign) with the weights.

    Attributes
    ----------
    weights_ : ndarray of shape (m,), µm/V
        Identified weights, all >= 0.
    offset_ : float, µm
    rms_residual_ : float, µm
        Rms of ``position - predict(voltage)`` on the fitting data.
    inverse_weights_ : ndarray of shape (m,), V/µm
    inverse_thresholds_ : ndarray of shape (m,), µm
    voltage_range_ : (float, float), V
        The range of the fitting voltages: :meth:`feedforward` clamps to it.
    position_range_ : (float, float), µm
        The range of the fitting positions: :meth:`feedforward` refuses
        desired positions beyond it (by more than 5 % of its span).

    Examples
    --------
    >>> u = 75 - 75 * np.cos(np.linspace(0, 6 * np.pi, 3000))
    >>> truth = play(u, [0.0, 30.0]) @ [0.4, 0.1]
    >>> model = PrandtlIshlinskii(thresholds=[0.0, 30.0]).fit(u, truth)
    >>> np.round(model.weights_, 6).tolist()
    [0.4, 0.1]
    >>> bool(np.allclose(model.inverse(model.predict(u)), u))
    True
    """

    def __init__(
        self, thresholds: Sequence[float] = DEFAULT_THRESHOLDS_V, *, fit_offset: bool = True
    ) -> None:
        self.thresholds = thresholds
        self.fit_offset = fit_offset

    def _thresholds(self) -> np.ndarray:
        r = np.asarray(self.thresholds, dtype=float)
        if r.ndim != 1 or r.size == 0 or r[0] != 0 or (np.diff(r) <= 0).any():
            raise DataError(
                f"thresholds must be a strictly increasing 1-D sequence starting at 0 V, got {r}"
            )
        return r

    def fit(
        self, voltage: np.ndarray, position: np.ndarray, *, skip: int = 0
    ) -> PrandtlIshlinskii:
        """Identify the weights (and offset) from a recording, by NNLS.

        Parameters
        ----------
        voltage : ndarray of shape (n,), V
            The amplifier voltage, starting from the rest state at ``voltage[0]``.
        position : ndarray of shape (n,), µm
            The position it produced.
        skip : int
            Leading samples that only set the operators' memory and are left
            out of the least squares (the virgin curve and the creep transient
            of a recording that starts at rest).
        """
        return self.fit_many([voltage], [position], skip=skip)

    def fit_many(
        self, voltages: Sequence[np.ndarray], positions: Sequence[np.ndarray], *, skip: int = 0
    ) -> PrandtlIshlinskii:
        """Identify the weights (and offset) from several recordings at once, by NNLS.

        Each recording's operators start from the state 0 (each starts at
        rest); ``skip`` leading samples of each are left out of the least
        squares. Otherwise as :meth:`fit`.
        """
        r = self._thresholds()
        if len(voltages) != len(positions) or not voltages:
            raise DataError(
                f"fit_many needs as many voltage as position recordings (at least one), got "
                f"{len(voltages)} and {len(positions)}"
            )
        blocks, targets, all_u = [], [], []
        for i, (voltage, position) in enumerate(zip(voltages, positions, strict=True)):
            u = np.asarray(voltage, dtype=float)
            y = np.asarray(position, dtype=float)
            label = "" if len(voltages) == 1 else f"recording {i}: "
            if u.ndim != 1 or u.shape != y.shape:
                raise DataError(
                    f"{label}voltage and position must be 1-D of the same length, got {u.shape} and {y.shape}"
                )
            if not (np.isfinite(u).all() and np.isfinite(y).all()):
                raise DataError(f"{label}voltage and position must be finite (no NaN or inf)")
            if not 0 <= skip < u.size - (2 * r.size if len(voltages) == 1 else 0):
                raise DataError(
                    f"{label}skip={skip} leaves {u.size - skip} samples; fitting {r.size} weights needs "
                    f"more than {2 * r.size} (0 <= skip < {u.size - 2 * r.size})"
                )
            blocks.append(play(u, r)[skip:])
            targets.append(y[skip:])
            all_u.append(u)
        regressors = np.vstack(blocks)
        y = np.concatenate(targets)
        if y.size <= 2 * r.size:
            raise DataError(
                f"{y.size} samples after skip={skip}; fitting {r.size} weights needs more than {2 * r.size}"
            )
        if self.fit_offset:
            ones = np.ones((y.size, 1))
            regressors = np.hstack([regressors, ones, -ones])
        coef, _ = nnls(regressors, y)
        self.weights_ = coef[: r.size]
        self.offset_ = float(coef[r.size] - coef[r.size + 1]) if self.fit_offset else 0.0
        self.rms_residual_ = float(np.sqrt(np.mean((regressors @ coef - y) ** 2)))
        self.thresholds_ = r
        u = np.concatenate(all_u)
        self.voltage_range_ = (float(u.min()), float(u.max()))
        self.position_range_ = (float(y.min()), float(y.max()))
        if self.weights_[0] > 0:
            self.inverse_weights_, self.inverse_thresholds_ = inverse_parameters(self.weights_, r)
        return self

    def predict(self, voltage: np.ndarray) -> np.ndarray:
        """Position (µm, shape (n,)) for a voltage sequence (V, shape (n,))."""
        check_fitted(self, "weights_")
        return play(voltage, self.thresholds_) @ self.weights_ + self.offset_

    def inverse(self, position: np.ndarray) -> np.ndarray:
        """Voltage (V, shape (n,)) that makes the model produce ``position`` (µm, shape (n,))."""
        check_fitted(self, "weights_")
        if not hasattr(self, "inverse_weights_"):
            inverse_parameters(self.weights_, self.thresholds_)  # raises the explanation
        y = np.asarray(position, dtype=float) - self.offset_
        return play(y, self.inverse_thresholds_) @ self.inverse_weights_

    def feedforward(
        self, desired_um: np.ndarray, *, allow_extrapolation: bool = False, tolerance: float = 0.05
    ) -> np.ndarray:
        """The feed-forward voltage (V, shape (n,)) for desired positions (µm, shape (n,)).

        :meth:`inverse`, clamped to the voltage range the model was fitted on
        (``voltage_range_``). Desired positions beyond the fitted position
        range by more than ``tolerance`` of its span raise EnvelopeError
        unless ``allow_extrapolation``.
        """
        check_fitted(self, "weights_")
        yd = np.asarray(desired_um, dtype=float)
        if yd.ndim != 1 or yd.size < 1:
            raise DataError(f"desired positions must be a 1-D array of at least one sample, got shape {yd.shape}")
        bad = ~np.isfinite(yd)
        if bad.any():
            i = int(np.argmax(bad))
            raise DataError(f"desired sample {i} is {yd[i]}; every sample must be a finite number in um")
        lo, hi = self.position_range_
        margin = tolerance * max(hi - lo, 1e-9)
        outside = (yd < lo - margin) | (yd > hi + margin)
        if outside.any() and not allow_extrapolation:
            i = int(np.argmax(outside))
            raise EnvelopeError(
                f"desired sample {i} is {yd[i]:.4g} um, outside the positions the PI model was fitted on "
                f"({lo:.4g}..{hi:.4g} um, {int(outside.sum())} samples outside); identify it on data "
                "that covers the range, or accept extrapolation with allow_extrapolation=True",
                suggest={"allow_extrapolation": ""},
            )
        return np.clip(self.inverse(yd), *self.voltage_range_)
