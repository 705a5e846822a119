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

import logging
from collections.abc import Sequence

import numpy as np
from numba import njit
from scipy.optimize import nnls

from piezotrack.errors import ConfigError, DataError, EnvelopeError
from piezotrack.methods.contract import check_fitted

__all__ = [
    "DEFAULT_THRESHOLDS_V",
    "INITIAL_STATES",
    "PrandtlIshlinskii",
    "cycle_lead_in",
    "inverse_parameters",
    "play",
    "starts_mid_cycle",
]

log = logging.getLogger(__name__)

#: How :meth:`PrandtlIshlinskii.feedforward` sets the play operators' state before the first sample:
#: ``"rest"`` from the demagnetised state (loaded monotonically to the first value), ``"cycle"`` as if
#: the trajectory's own cycle had been run before it, ``"auto"`` the cycle when the trajectory starts
#: moving (mid-cycle, with a warning) and rest otherwise.
INITIAL_STATES = ("auto", "rest", "cycle")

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


def inverse_parameters(weights: np.ndarray, thresholds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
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


def starts_mid_cycle(x: np.ndarray, *, fraction: float = 0.01) -> bool:
    """Whether a trajectory is already moving at its start (it starts mid-cycle, not from rest).

    Moving: the median of its second few samples differs from that of its first few by more
    than ``fraction`` of its span (a few = max(5, n // 200) samples, so sensor noise is not motion).

    >>> t = np.linspace(0, 2, 2000)
    >>> starts_mid_cycle(np.sin(2 * np.pi * t)), starts_mid_cycle(-np.cos(2 * np.pi * t))
    (True, False)
    """
    x = np.asarray(x, dtype=float)
    m = max(5, x.size // 200)
    if x.size < 2 * m:
        return False
    span = float(np.ptp(x))
    return bool(span > 0 and abs(np.median(x[m : 2 * m]) - np.median(x[:m])) > fraction * span)


def cycle_lead_in(x: np.ndarray, *, fraction: float = 0.02) -> np.ndarray:
    """Turning points to run before ``x`` so that play operators hold the state of its steady cycle.

    The trajectory's first two turning points ``a`` (the one it moves towards) and ``b``
    (the next): a steady cyclic motion came to ``x[0]`` from ``b`` after passing ``a``, so
    the lead-in is ``[a, b]`` (``a`` at least and ``b`` at most ``x[0]`` when it rises, the
    reverse when it falls). A turning point is where ``x`` comes back by ``fraction`` of its
    span from its running extreme. Play operators are rate-independent, so the turning
    points alone set their state.

    >>> t = np.linspace(0, 1.5, 1500)
    >>> np.round(cycle_lead_in(10 * np.sin(2 * np.pi * t)), 3).tolist()
    [10.0, -10.0]
    """
    x = np.asarray(x, dtype=float)
    if x.size < 2:
        return x[:1].copy()
    span = float(np.ptp(x))
    m = max(5, x.size // 200)
    rising = bool(np.median(x[m : 2 * m]) >= np.median(x[:m])) if x.size >= 2 * m else bool(x[-1] >= x[0])
    band = fraction * span

    def turning(k0: int, up: bool) -> tuple[int, float]:
        seg = x[k0:]
        run = np.maximum.accumulate(seg) if up else np.minimum.accumulate(seg)
        back = np.flatnonzero((run - seg > band) if up else (seg - run > band))
        end = int(back[0]) if back.size else seg.size
        k = int(np.argmax(seg[:end]) if up else np.argmin(seg[:end]))
        return k0 + k, float(seg[k])

    ka, a = turning(0, rising)
    _, b = turning(ka, not rising)
    x0 = float(x[0])
    a, b = (max(a, x0), min(b, x0)) if rising else (min(a, x0), max(b, x0))
    return np.array([a, b])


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

    #: What :func:`~piezotrack.baselines.identify.save_feedforward` writes it as.
    feedforward_kind = "pi"

    def __init__(self, thresholds: Sequence[float] = DEFAULT_THRESHOLDS_V, *, fit_offset: bool = True) -> None:
        self.thresholds = thresholds
        self.fit_offset = fit_offset

    def _thresholds(self) -> np.ndarray:
        r = np.asarray(self.thresholds, dtype=float)
        if r.ndim != 1 or r.size == 0 or r[0] != 0 or (np.diff(r) <= 0).any():
            raise DataError(f"thresholds must be a strictly increasing 1-D sequence starting at 0 V, got {r}")
        return r

    def fit(self, voltage: np.ndarray, position: np.ndarray, *, skip: int = 0) -> PrandtlIshlinskii:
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
        self,
        voltages: Sequence[np.ndarray],
        positions: Sequence[np.ndarray],
        *,
        skip: int | Sequence[int] = 0,
        masks: Sequence[np.ndarray] | None = None,
    ) -> PrandtlIshlinskii:
        """Identify the weights (and offset) from several recordings at once, by NNLS.

        Each recording's operators start from the state 0 (each starts at
        rest) and run through the whole recording; ``skip`` leading samples of
        each (one number for all, or one per recording) and the samples where
        ``masks`` (bool, one per recording) is False are left out of the least
        squares. Otherwise as :meth:`fit`.
        """
        r = self._thresholds()
        if len(voltages) != len(positions) or not voltages:
            raise DataError(
                f"fit_many needs as many voltage as position recordings (at least one), got "
                f"{len(voltages)} and {len(positions)}"
            )
        skips = [int(skip)] * len(voltages) if np.ndim(skip) == 0 else [int(k) for k in skip]
        if len(skips) != len(voltages):
            raise DataError(f"fit_many needs one skip per recording, got {len(skips)} for {len(voltages)}")
        if masks is not None and len(masks) != len(voltages):
            raise DataError(f"fit_many needs one mask per recording, got {len(masks)} for {len(voltages)}")
        blocks, targets, all_u = [], [], []
        for i, (voltage, position) in enumerate(zip(voltages, positions, strict=True)):
            skip = skips[i]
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
            keep = np.zeros(u.size, bool)
            keep[skip:] = True
            if masks is not None:
                m = np.asarray(masks[i], bool)
                if m.shape != u.shape:
                    raise DataError(f"{label}the mask has {m.size} samples, the recording {u.size}")
                keep &= m
            blocks.append(play(u, r)[keep])
            targets.append(y[keep])
            all_u.append(u)
        regressors = np.vstack(blocks)
        y = np.concatenate(targets)
        if y.size <= 2 * r.size:
            raise DataError(f"{y.size} samples left to fit; fitting {r.size} weights needs more than {2 * r.size}")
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
        self.position_rms_ = float(np.std(y))
        if self.weights_[0] > 0:
            self.inverse_weights_, self.inverse_thresholds_ = inverse_parameters(self.weights_, r)
        return self

    def predict(self, voltage: np.ndarray) -> np.ndarray:
        """Position (µm, shape (n,)) for a voltage sequence (V, shape (n,))."""
        check_fitted(self, "weights_")
        return play(voltage, self.thresholds_) @ self.weights_ + self.offset_

    def inverse(self, position: np.ndarray, *, lead_in: np.ndarray | None = None) -> np.ndarray:
        """Voltage (V, shape (n,)) that makes the model produce ``position`` (µm, shape (n,)).

        The inverse's operators start from the demagnetised state (the position
        ``offset_``); ``lead_in`` (µm) are positions run before ``position`` to set their
        state (e.g. :func:`cycle_lead_in`), left out of the result.
        """
        check_fitted(self, "weights_")
        if not hasattr(self, "inverse_weights_"):
            inverse_parameters(self.weights_, self.thresholds_)  # raises the explanation
        y = np.asarray(position, dtype=float) - self.offset_
        lead = np.zeros(0) if lead_in is None else np.asarray(lead_in, dtype=float).reshape(-1) - self.offset_
        out = play(np.concatenate([lead, y]), self.inverse_thresholds_) @ self.inverse_weights_
        return out[lead.size :]

    def feedforward(
        self,
        desired_um: np.ndarray,
        *,
        allow_extrapolation: bool = False,
        tolerance: float = 0.05,
        initial_state: str = "auto",
    ) -> np.ndarray:
        """The feed-forward voltage (V, shape (n,)) for desired positions (µm, shape (n,)).

        :meth:`inverse`, clamped to the voltage range the model was fitted on
        (``voltage_range_``). Desired positions beyond the fitted position
        range by more than ``tolerance`` of its span raise EnvelopeError
        unless ``allow_extrapolation``.

        ``initial_state`` (see :data:`INITIAL_STATES`) sets the operators' state before
        the first sample: a trajectory that starts moving (mid-cycle, with a history the
        model cannot know) is by default (``"auto"``) taken to continue its own steady
        cycle (:func:`cycle_lead_in`), with a warning; one that starts at rest is taken
        from the demagnetised state.
        """
        check_fitted(self, "weights_")
        if initial_state not in INITIAL_STATES:
            raise ConfigError(f"initial_state must be one of {', '.join(INITIAL_STATES)}, got {initial_state!r}")
        yd = np.asarray(desired_um, dtype=float)
        if yd.ndim != 1 or yd.size < 1:
            raise DataError(f"desired positions must be a 1-D array of at least one sample, got shape {yd.shape}")
        bad = ~np.isfinite(yd)
        if bad.any():
            i = int(np.argmax(bad))
            raise DataError(f"desired sample {i} is {yd[i]}; every sample must be a finite number in µm")
        lo, hi = self.position_range_
        margin = tolerance * max(hi - lo, 1e-9)
        outside = (yd < lo - margin) | (yd > hi + margin)
        if outside.any() and not allow_extrapolation:
            i = int(np.argmax(outside))
            raise EnvelopeError(
                f"desired sample {i} is {yd[i]:.4g} µm, outside the positions the PI model was fitted on "
                f"({lo:.4g}..{hi:.4g} µm, {int(outside.sum())} samples outside); identify it on data "
                "that covers the range, or accept extrapolation with allow_extrapolation=True",
                suggest={"allow_extrapolation": ""},
            )
        lead = None
        if initial_state == "cycle" or (initial_state == "auto" and starts_mid_cycle(yd)):
            lead = cycle_lead_in(yd)
            if initial_state == "auto":
                log.warning(
                    "the desired trajectory starts mid-cycle (moving at %.4g µm), from a hysteresis state the PI "
                    "model cannot know; assuming it continues its own steady cycle (turning points %.4g and %.4g "
                    "µm before it). Start it from rest, or set initial_state='rest' or 'cycle' to choose",
                    yd[0],
                    lead[0],
                    lead[1],
                )
        return np.clip(self.inverse(yd, lead_in=lead), *self.voltage_range_)
