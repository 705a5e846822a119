"""Input features of the inverse model and the rate change around it.

The inverse model runs at ``loop_rate / decimation`` (the *model rate*).
From a position trajectory sampled at the model rate it sees, at step j,
the window y(j-n … j+m) and, by feature set, the central-difference
velocities and accelerations at the same points (the paper's feature sets
1, 2 and 3). The window is padded at both ends by repeating the first and
last sample, i.e. the trajectory is taken to be at rest before and after.

The model predicts, per step, either the reference itself or the
correction yr − y (``target``). Either way its output becomes a correction
c_m(j) = yr_m(j) − y_m(j), linearly interpolated back to the loop rate and
added to the desired trajectory: yr(k) = yd(k) + c(k).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from piezotrack.errors import ConfigError, DataError

FEATURE_SETS = {"pos": 1, "pos+vel": 2, "pos+vel+acc": 3}
TARGETS = ("correction", "reference")


@dataclasses.dataclass(frozen=True)
class FeatureSpec:
    """Which features the inverse model sees.

    Parameters
    ----------
    features : {"pos", "pos+vel", "pos+vel+acc"}
        The paper's three feature sets.
    past, future : int
        n and m of the window y(j-n … j+m), in model steps.
    decimation : int
        Loop samples per model step (10: a 1 kHz model beside a 10 kHz loop).
    target : {"correction", "reference"}
        What the network predicts at each step.
    """

    features: str = "pos+vel"
    past: int = 8
    future: int = 8
    decimation: int = 10
    target: str = "correction"

    def validate(self) -> FeatureSpec:
        if self.features not in FEATURE_SETS:
            raise ConfigError(f"features must be one of {', '.join(FEATURE_SETS)}, got {self.features!r}")
        if self.target not in TARGETS:
            raise ConfigError(f"target must be one of {', '.join(TARGETS)}, got {self.target!r}")
        for name in ("past", "future"):
            if getattr(self, name) < 0:
                raise ConfigError(f"window {name} must be >= 0, got {getattr(self, name)}")
        if self.decimation < 1:
            raise ConfigError(f"decimation must be >= 1, got {self.decimation}")
        return self

    @property
    def channels(self) -> int:
        return FEATURE_SETS[self.features]

    @property
    def window(self) -> int:
        return self.past + self.future + 1

    @property
    def n_inputs(self) -> int:
        """Length of one feature vector."""
        return self.window * self.channels

    @property
    def preview_steps(self) -> int:
        """Model steps of future positions needed for one output (window + difference)."""
        return self.future + 1

    @property
    def history_steps(self) -> int:
        """Model steps of past positions needed for one output."""
        return self.past + 1


def decimate(signal: np.ndarray, decimation: int) -> np.ndarray:
    """Every ``decimation``-th sample, starting with the first (axis -1)."""
    return np.asarray(signal)[..., ::decimation]


def window_features(y_m: np.ndarray, spec: FeatureSpec, dt_m: float) -> np.ndarray:
    """Feature vectors for every model step.

    Parameters
    ----------
    y_m : ndarray of shape (..., T), µm
        Positions at the model rate.
    spec : FeatureSpec
    dt_m : float
        Model sample time, s.

    Returns
    -------
    ndarray of shape (..., T, spec.n_inputs)
        Ordered as [positions y(j-n … j+m), velocities (µm/s) …, accelerations (µm/s²) …].

    Examples
    --------
    >>> f = window_features(np.arange(5.0), FeatureSpec("pos+vel", 1, 1, 1), 1.0)
    >>> f[2].tolist()
    [1.0, 2.0, 3.0, 1.0, 1.0, 1.0]
    """
    y_m = np.asarray(y_m, dtype=float)
    if y_m.shape[-1] < 1:
        raise DataError("cannot compute features of an empty trajectory")
    pad = [(0, 0)] * (y_m.ndim - 1) + [(spec.past + 1, spec.future + 1)]
    yp = np.pad(y_m, pad, mode="edge")
    T = y_m.shape[-1]
    channels = [yp]
    if spec.channels >= 2:
        vel = np.zeros_like(yp)
        vel[..., 1:-1] = (yp[..., 2:] - yp[..., :-2]) / (2 * dt_m)
        channels.append(vel)
    if spec.channels >= 3:
        acc = np.zeros_like(yp)
        acc[..., 1:-1] = (yp[..., 2:] - 2 * yp[..., 1:-1] + yp[..., :-2]) / dt_m**2
        channels.append(acc)
    offsets = np.arange(-spec.past, spec.future + 1)
    index = (spec.past + 1) + np.arange(T)[:, None] + offsets[None, :]  # (T, window)
    return np.concatenate([ch[..., index] for ch in channels], axis=-1)


def correction_to_loop_rate(c_m: np.ndarray, n: int, decimation: int) -> np.ndarray:
    """Linear interpolation of a model-rate correction to ``n`` loop samples.

    Loop sample k = j*D + r takes c_m(j) + r/D * (c_m(j+1) − c_m(j)); past the
    last model step the last value is held.
    """
    c_m = np.asarray(c_m, dtype=float)
    k = np.arange(n)
    j = np.minimum(k // decimation, c_m.shape[-1] - 1)
    j1 = np.minimum(j + 1, c_m.shape[-1] - 1)
    frac = (k - (k // decimation) * decimation) / decimation
    return c_m[..., j] + frac * (c_m[..., j1] - c_m[..., j])
