"""The digital twin as a :class:`~piezotrack.plant.Plant`."""

from __future__ import annotations

import numpy as np

from piezotrack.errors import DataError
from piezotrack.plant import FEEDFORWARD, REFERENCE, PlantLimits, as_reference_array
from piezotrack.trajectory import Trajectory
from piezotrack.twin import loop
from piezotrack.twin.config import PlantConfig, validate
from piezotrack.twin.state import (  # noqa: F401  (names this module has always offered)
    ALPHA_CAP,
    DIVERGENCE_FACTOR,
    divergence_bounds,
    equilibrium_voltage,
    pack_params,
    rest_state,
    slew_limit_V_per_s,
    virgin_hysteresis,
)

#: Most RK4 substeps (runs x samples x substeps) one call may integrate: about
#: five minutes on a loaded 2-core machine (7.5 million substeps/s measured);
#: more is refused up front rather than left to hang.
MAX_WORK_SUBSTEPS = 2_000_000_000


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
    def sensor_delay_s(self) -> float:
        """How late the sensor reads the position, s (an optional declaration of the plant contract)."""
        return float(self.config.sensor.delay_samples) / float(self.config.sampling.rate_hz)

    @property
    def noise_rms_um(self) -> float:
        """The sensor's noise, µm rms (an optional declaration of the plant contract: the floor of a measurement)."""
        return float(self.config.sensor.noise_rms_um)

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

    def run(self, reference: np.ndarray | Trajectory, *, check_speed: bool = True, **inputs: np.ndarray) -> Trajectory:
        """Play one reference (µm, at the plant rate); see :meth:`run_batch`."""
        ref = as_reference_array(reference, self.limits, self.dt, check_stroke=self._closed)
        batch_inputs = {k: np.asarray(v, float)[None, :] for k, v in inputs.items()}
        return self.run_batch(ref[None, :], check_speed=check_speed, **batch_inputs)[0]

    def _check_speed(self, row: np.ndarray, j: int) -> None:
        """Refuse reference ``j`` if it is faster than ``limits.velocity_um_s``
        (speed by :func:`piezotrack.motion.step_rates`, as every range check);
        the :class:`~piezotrack.errors.RangeError` names the worst sample."""
        self.limits.widened(1e-9).require(
            row,
            self.dt,
            quantities=("velocity",),
            what=f"reference {j}",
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
        for name, arr in (
            ("feedforward_V", feedforward_V),
            ("disturbance_V", disturbance_V),
            ("disturbance_N", disturbance_N),
        ):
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
        loop.run_loop(
            state,
            np.ascontiguousarray(refs),
            extra["feedforward_V"],
            extra["disturbance_V"],
            extra["disturbance_N"],
            noise,
            self._params,
            actual,
            true,
            voltage,
            diverged,
        )
        if (diverged >= 0).any():
            i = int(np.argmax(diverged >= 0))
            k = int(diverged[i])
            lo, hi = divergence_bounds(self.config)
            raise DataError(
                f"the twin diverged in run {self._runs - b + i} at t = {k * self.dt:.6g} s (sample {k}): "
                f"its true position became {true[i, k]:.4g} µm, outside {lo:g}..{hi:g} µm "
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
