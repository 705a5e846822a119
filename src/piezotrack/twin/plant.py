"""The digital twin as a :class:`~piezotrack.plant.Plant`."""

from __future__ import annotations

import math

import numpy as np

from piezotrack.errors import DataError
from piezotrack.plant import FEEDFORWARD, REFERENCE, PlantLimits, as_reference_array
from piezotrack.trajectory import Trajectory
from piezotrack.twin import loop
from piezotrack.twin.config import PlantConfig, validate

_CONTROLLER_CODES = {"pi": loop.CTRL_PI, "open": loop.CTRL_OPEN, "pismc": loop.CTRL_PISMC}


def pack_params(c: PlantConfig) -> np.ndarray:
    """The parameter vector :func:`piezotrack.twin.loop.run_loop` reads."""
    p = np.zeros(loop.N_PARAMS)
    ts = 1.0 / c.sampling.rate_hz
    p[loop.P_TS] = ts
    p[loop.P_SUB] = c.sampling.substeps
    p[loop.P_WA] = 2 * math.pi * c.amplifier.bandwidth_hz
    p[loop.P_VMIN], p[loop.P_VMAX] = c.amplifier.v_min, c.amplifier.v_max
    h = c.hysteresis
    p[loop.P_DP], p[loop.P_ALPHA], p[loop.P_BETA], p[loop.P_GAMMA] = h.d_p, h.alpha, h.beta, h.gamma
    p[loop.P_A1], p[loop.P_TAU1] = c.creep.a1, c.creep.tau1_s
    p[loop.P_A2], p[loop.P_TAU2] = c.creep.a2, c.creep.tau2_s
    m = c.mechanics
    p[loop.P_K], p[loop.P_C], p[loop.P_M] = m.stiffness_N_per_um, m.damping_Ns_per_m, m.mass_kg
    f = c.friction
    p[loop.P_S0], p[loop.P_S1], p[loop.P_S2] = f.sigma0_N_per_um, f.sigma1_Ns_per_um, f.sigma2_Ns_per_um
    p[loop.P_FC], p[loop.P_FS], p[loop.P_VS] = f.fc_N, f.fs_N, f.vs_um_per_s
    p[loop.P_DECAY] = math.exp(-2 * math.pi * c.sensor.filter_corner_hz * ts)
    p[loop.P_G0] = c.sensor.filter_gain
    k = c.controller
    p[loop.P_CTRL] = _CONTROLLER_CODES[k.kind]
    p[loop.P_KP] = k.kp_V_per_um
    p[loop.P_KITS] = k.kp_V_per_um / k.ti_s * ts
    p[loop.P_UMIN], p[loop.P_UMAX] = k.u_min, k.u_max
    p[loop.P_LAM], p[loop.P_KSW], p[loop.P_PHI] = k.smc_lambda_per_s, k.smc_gain_V, k.smc_boundary_um
    p[loop.P_XLO], p[loop.P_XHI] = divergence_bounds(c)
    p[loop.P_SLEW] = slew_limit_V_per_s(c)
    p[loop.P_ARATE] = h.alpha_rate_s_per_V
    p[loop.P_ACAP] = max(ALPHA_CAP, h.alpha)
    p[loop.P_DELAY] = c.sensor.delay_samples
    return p


#: Largest rate-dependent Bouc-Wen alpha (``hysteresis.alpha_rate_s_per_V``), below 1
#: so that the hysteretic gain d_p*(1 - alpha) never vanishes.
ALPHA_CAP = 0.95


def slew_limit_V_per_s(c: PlantConfig) -> float:
    """The amplifier's slew limit I_max / C, V/s (inf when no current limit is set).

    >>> slew_limit_V_per_s(PlantConfig())
    inf
    >>> slew_limit_V_per_s(PlantConfig().replace(amplifier={"current_max_mA": 60.0, "capacitance_uF": 6.0}))
    10000.0
    """
    a = c.amplifier
    if a.current_max_mA <= 0.0:
        return math.inf
    return a.current_max_mA * 1e-3 / (a.capacitance_uF * 1e-6)


#: A run whose true position leaves this many times the plant's reach has diverged.
DIVERGENCE_FACTOR = 10.0

#: Most RK4 substeps (runs x samples x substeps) one call may integrate: about
#: five minutes on a loaded 2-core machine (7.5 million substeps/s measured);
#: more is refused up front rather than left to hang.
MAX_WORK_SUBSTEPS = 2_000_000_000


def divergence_bounds(c: PlantConfig) -> tuple[float, float]:
    """The true positions beyond which a run counts as diverged, µm.

    ``DIVERGENCE_FACTOR`` times the largest of the stroke's ends, its span
    and the static reach ``d_p * max(|v_min|, |v_max|)``, either side of zero.
    """
    lim = c.limits
    reach = c.hysteresis.d_p * max(abs(c.amplifier.v_min), abs(c.amplifier.v_max))
    span = lim.stroke_max_um - lim.stroke_min_um
    bound = DIVERGENCE_FACTOR * max(abs(lim.stroke_min_um), abs(lim.stroke_max_um), span, reach)
    return -bound, bound


def virgin_hysteresis(u: float | np.ndarray, c: PlantConfig) -> np.ndarray:
    """Bouc-Wen state h after a monotonic sweep from 0 V to ``u`` (closed form), µm.

    h(u) = sign(u) * alpha*d_p/(beta+gamma) * (1 - exp(-(beta+gamma)*|u|)).
    """
    h = c.hysteresis
    u = np.asarray(u, dtype=float)
    rate = h.beta + h.gamma
    return np.sign(u) * h.alpha * h.d_p / rate * (1.0 - np.exp(-rate * np.abs(u)))


def equilibrium_voltage(position_um: float, c: PlantConfig) -> float:
    """The voltage holding the plant at rest at ``position_um`` from a virgin state."""
    d_p = c.hysteresis.d_p
    lo, hi = c.amplifier.v_min, c.amplifier.v_max
    target = position_um

    def x_h(u: float) -> float:
        return d_p * u - float(virgin_hysteresis(u, c))

    if target <= x_h(lo):
        return lo
    if target >= x_h(hi):
        return hi
    for _ in range(200):  # bisection: x_h is strictly increasing because alpha < 1
        mid = 0.5 * (lo + hi)
        if x_h(mid) < target:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-12:
            break
    return 0.5 * (lo + hi)


def rest_state(c: PlantConfig, *, position_um: float = 0.0, voltage_V: float | None = None) -> np.ndarray:
    """State vector of a plant at rest, either at a position or at a voltage."""
    u = equilibrium_voltage(position_um, c) if voltage_V is None else float(voltage_V)
    h = float(virgin_hysteresis(u, c))
    x = c.hysteresis.d_p * u - h
    s = np.zeros(loop.N_STATE)
    s[loop.S_UA], s[loop.S_H] = u, h
    s[loop.S_Q1] = s[loop.S_Q2] = s[loop.S_X] = x
    s[loop.S_YF] = c.sensor.filter_gain * x
    s[loop.S_I] = u if c.controller.kind != "open" else 0.0
    return s


class TwinPlant:
    """The simulated closed-loop PEA.

    Parameters
    ----------
    config : PlantConfig, optional
        The twin's parameters (default: the reference twin), validated
        (:func:`piezotrack.twin.config.validate`: ranges and a stable loop).

    Notes
    -----
    Each run starts at rest at the first reference sample (or, open loop,
    at the first feed-forward voltage). Run number ``j`` after
    ``reset(seed)`` draws its sensor noise from ``SeedSequence(seed,
    spawn_key=(j,))``, so a batch equals the same runs one by one and the
    same seed gives the same result.

    With ``controller.kind = "open"`` the reference is ignored and the
    feed-forward voltage drives the amplifier directly.

    A closed-loop reference faster than ``limits.velocity_um_s`` is refused
    (``check_speed=False`` lets a deliberate step through); a call that would
    integrate more than :data:`MAX_WORK_SUBSTEPS` substeps is refused up
    front; a run whose true position leaves :func:`divergence_bounds` (or
    stops being finite) raises :class:`~piezotrack.errors.DataError` with the
    time it happened instead of returning such data.

    Examples
    --------
    >>> plant = TwinPlant()
    >>> plant.reset(seed=1)
    >>> run = plant.run(np.full(100, 30.0))
    >>> sorted(run.signals)
    ['actual', 'reference', 'true', 'voltage']
    """

    def __init__(self, config: PlantConfig | None = None) -> None:
        self.config = config or PlantConfig()
        validate(self.config)  # a PlantConfig built directly has not been checked
        self._params = pack_params(self.config)
        self._seed: int | None = None
        self._runs = 0
        self.reset()

    @property
    def dt(self) -> float:
        return self.config.dt

    @property
    def limits(self) -> PlantLimits:
        motion, amp = self.config.limits.motion, self.config.amplifier
        return PlantLimits(
            stroke_um=motion.stroke_um,
            velocity_um_s=motion.velocity_um_s,
            acceleration_um_s2=motion.acceleration_um_s2,
            voltage_V=(amp.v_min, amp.v_max),
        )

    @property
    def inputs(self) -> frozenset[str]:
        """The reference (closed loop only), the feed-forward voltage and the two disturbances."""
        others = {FEEDFORWARD, "disturbance_V", "disturbance_N"}
        return frozenset(others | {REFERENCE} if self._closed else others)

    @property
    def feedback(self) -> str:
        """The controller that runs: ``"pi"``, ``"pismc"`` or ``"open"`` (``config.controller.kind``)."""
        return self.config.controller.kind

    def with_feedback(self, law: str, **gains: float) -> TwinPlant:
        """A new twin of this configuration with controller ``law`` and these controller fields.

        >>> TwinPlant().with_feedback("open").feedback
        'open'
        """
        return TwinPlant(self.config.replace(controller={"kind": law, **gains}))

    def reset(self, seed: int | None = None) -> None:
        """Start a new, reproducible sequence of runs."""
        self._seed = int(np.random.SeedSequence().entropy) if seed is None else int(seed)
        self._runs = 0

    def run(self, reference: np.ndarray | Trajectory, *, check_speed: bool = True,
            **inputs: np.ndarray) -> Trajectory:
        """Play one reference (µm, at the plant rate); see :meth:`run_batch`."""
        ref = as_reference_array(reference, self.limits, self.dt, check_stroke=self._closed)
        batch_inputs = {k: np.asarray(v, float)[None, :] for k, v in inputs.items()}
        return self.run_batch(ref[None, :], check_speed=check_speed, **batch_inputs)[0]

    def _check_speed(self, row: np.ndarray, j: int) -> None:
        """Refuse reference ``j`` if it is faster than ``limits.velocity_um_s``
        (speed by :func:`piezotrack.motion.step_rates`, as every range check);
        the :class:`~piezotrack.errors.RangeError` names the worst sample."""
        self.limits.widened(1e-9).require(
            row, self.dt, quantities=("velocity",), what=f"reference {j}",
            advice="slow the trajectory down or raise limits.velocity_um_s in the plant configuration",
        )

    @property
    def _closed(self) -> bool:
        return self.config.controller.kind != "open"

    def run_batch(
        self,
        references: np.ndarray,
        *,
        feedforward_V: np.ndarray | None = None,
        disturbance_V: np.ndarray | None = None,
        disturbance_N: np.ndarray | None = None,
        check_speed: bool = True,
    ) -> list[Trajectory]:
        """Play ``b`` references at once.

        Parameters
        ----------
        references : ndarray of shape (b, n), µm
        feedforward_V : ndarray of shape (b, n), V, optional
            Added to the controller output (an inverse model's voltage).
        disturbance_V : ndarray of shape (b, n), V, optional
            A voltage disturbance added to the controller output.
        disturbance_N : ndarray of shape (b, n), N, optional
            A force disturbance on the actuator.
        check_speed : bool
            Refuse a closed-loop reference faster than
            ``limits.velocity_um_s`` (default). False lets a deliberate step
            through (a step-response test).

        Returns
        -------
        list of Trajectory
            Each with ``reference``, ``actual`` (measured), ``true`` and
            ``voltage`` (commanded amplifier input).

        Raises
        ------
        DataError
            For a malformed reference or input, a reference faster than the
            declared speed limit, a request that would take too long
            (:data:`MAX_WORK_SUBSTEPS`), or a run that diverges (its true
            position leaves :func:`divergence_bounds` or stops being finite),
            naming the run and the time.
        """
        refs = np.asarray(references, dtype=float)
        if refs.ndim != 2:
            raise DataError(f"references must have shape (batch, samples), got {refs.shape}")
        for j, row in enumerate(refs):
            as_reference_array(row, self.limits, self.dt, check_stroke=self._closed)
            if check_speed and self._closed:
                self._check_speed(row, j)
        b, n = refs.shape
        work = b * n * self.config.sampling.substeps
        if work > MAX_WORK_SUBSTEPS:
            raise DataError(
                f"{b} run(s) of {n} samples at {self.config.sampling.substeps} substeps is "
                f"{work:.3g} integration steps, more than the {MAX_WORK_SUBSTEPS:.3g} one call may "
                "take (minutes of CPU); play fewer or shorter references per call, or lower "
                "sampling.substeps"
            )
        extra = {}
        for name, arr in (("feedforward_V", feedforward_V), ("disturbance_V", disturbance_V),
                          ("disturbance_N", disturbance_N)):
            if arr is None:
                extra[name] = np.zeros((b, n))
                continue
            arr = np.asarray(arr, dtype=float)
            if arr.shape != (b, n):
                raise DataError(f"{name} must have the shape of the references {(b, n)}, got {arr.shape}")
            if not np.isfinite(arr).all():
                raise DataError(f"{name} contains NaN or inf; every sample must be finite")
            extra[name] = np.ascontiguousarray(arr)
        noise = np.empty((b, n))
        state = np.empty((b, loop.N_STATE))
        for i in range(b):
            seq = np.random.SeedSequence(self._seed, spawn_key=(self._runs + i,))
            noise[i] = np.random.default_rng(seq).standard_normal(n) * self.config.sensor.noise_rms_um
            if self._closed:
                state[i] = rest_state(self.config, position_um=refs[i, 0] / self.config.sensor.filter_gain)
            else:
                state[i] = rest_state(self.config, voltage_V=extra["feedforward_V"][i, 0])
        self._runs += b
        actual, true, voltage = np.empty((b, n)), np.empty((b, n)), np.empty((b, n))
        diverged = np.full(b, -1, dtype=np.int64)
        loop.run_loop(state, np.ascontiguousarray(refs), extra["feedforward_V"], extra["disturbance_V"],
                      extra["disturbance_N"], noise, self._params, actual, true, voltage, diverged)
        if (diverged >= 0).any():
            i = int(np.argmax(diverged >= 0))
            k = int(diverged[i])
            lo, hi = divergence_bounds(self.config)
            raise DataError(
                f"the twin diverged in run {self._runs - b + i} at t = {k * self.dt:.6g} s (sample {k}): "
                f"its true position became {true[i, k]:.4g} um, outside {lo:g}..{hi:g} um "
                f"({DIVERGENCE_FACTOR:g} x the plant's reach); the configuration or the inputs make "
                "the loop unstable: lower the controller gains or the feed-forward/disturbance inputs"
            )
        out = []
        for i in range(b):
            signals = {"reference": refs[i], "actual": actual[i], "true": true[i], "voltage": voltage[i]}
            if feedforward_V is not None:
                signals["feedforward"] = extra["feedforward_V"][i]
            out.append(Trajectory(self.dt, signals, name=f"run{self._runs - b + i}"))
        return out
