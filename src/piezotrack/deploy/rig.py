"""Driving a real rig from Python, and checking any plant against the contract.

:class:`RigPlant` turns "play this reference, give me the measurement" into a
full :class:`~piezotrack.plant.Plant`: subclass it, declare ``dt`` and
``limits``, implement :meth:`RigPlant.play`. Validation (rate, NaN, stroke,
slew rate), the :class:`~piezotrack.trajectory.Trajectory` result and the
batched form come from the base class::

    class MyRig(RigPlant):
        def __init__(self, daq):
            super().__init__(dt=1e-4, limits=PlantLimits(stroke_um=(0.0, 60.0)))
            self.daq = daq

        def play(self, reference):
            return self.daq.play_and_record(reference)   # measured position, µm

A rig declares, as every plant does, the inputs it accepts and the feedback
law that runs inside it (``inputs``, ``feedback``): by default the reference
only, under a PI loop (``feedback="pi"``). A rig whose driver can add a
voltage to its controller's output sets ``accepts_feedforward = True`` and
takes it in ``play(reference, feedforward_V=...)``; feed-forward methods
(PI-PISMC, Open-LSTM) then run on it.

The digital twin (:class:`piezotrack.twin.TwinPlant`) is the reference
implementation of the contract. :func:`check_plant` runs the conformance
checks (like Gymnasium's ``check_env``) on any plant.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

from piezotrack.errors import DataError, PiezotrackError
from piezotrack.plant import FEEDBACK_LAWS, FEEDFORWARD, REFERENCE, Plant, PlantLimits, as_reference_array
from piezotrack.trajectory import Trajectory


class PlantConformanceError(PiezotrackError, ValueError):
    """A plant does not meet the plant contract; the message lists every failure."""


class RigPlant:
    """Base class for a plant played on real hardware (or anything external).

    Parameters
    ----------
    dt : float
        Sample time of the servo loop the reference is played at, s.
    limits : PlantLimits
        What the rig can take; references outside the stroke or faster than
        ``limits.velocity_um_s`` are refused before anything is played.
    name : str
        Prefix of the returned trajectories' names.
    feedback : str
        The feedback law running in the rig's controller, one of
        :data:`piezotrack.plant.FEEDBACK_LAWS` (``"other"`` for one
        piezotrack does not know).

    Notes
    -----
    A rig is not reproducible (``reproducible = False``): ``reset(seed)``
    only records the seed and calls :meth:`on_reset`. ``run_batch`` plays the
    references one after another.
    """

    #: Whether reset(seed) makes runs repeat exactly (a real rig cannot promise it).
    reproducible = False
    #: Refuse references faster than ``limits.velocity_um_s`` (a hardware safety net).
    check_velocity = True
    #: Whether :meth:`play` takes ``feedforward_V`` (V, added to the controller output); set in a subclass.
    accepts_feedforward = False

    def __init__(self, dt: float, limits: PlantLimits, *, name: str = "rig", feedback: str = "pi") -> None:
        self._dt = dt
        self._limits = limits
        self._feedback = feedback
        self.name = name
        self.seed: int | None = None
        self.runs = 0

    @property
    def dt(self) -> float:
        return self._dt

    @property
    def limits(self) -> PlantLimits:
        return self._limits

    @property
    def inputs(self) -> frozenset[str]:
        """``{"reference"}``, with ``"feedforward_V"`` where ``accepts_feedforward``."""
        return frozenset({REFERENCE, FEEDFORWARD} if self.accepts_feedforward else {REFERENCE})

    @property
    def feedback(self) -> str:
        return self._feedback

    def play(self, reference: np.ndarray, **inputs: np.ndarray) -> np.ndarray | Mapping[str, np.ndarray]:
        """Play ``reference`` (n,) µm at ``dt`` and return what was measured.

        Return the measured position (n,) µm, or a mapping with at least
        ``"actual"`` and optionally ``"voltage"`` (V), ``"true"`` (µm) or other
        recorded signals, each (n,). Implement this in a subclass. A rig with
        ``accepts_feedforward = True`` is also given ``feedforward_V`` (n,), V.
        """
        raise NotImplementedError(f"{type(self).__name__} must implement play(reference)")

    def on_reset(self, seed: int | None) -> None:
        """Hook called by :meth:`reset` (e.g. home the stage); does nothing by default."""

    def reset(self, seed: int | None = None) -> None:
        """Start a new sequence of runs; ``seed`` is recorded for the metadata."""
        self.seed = seed
        self.runs = 0
        self.on_reset(seed)

    def run(self, reference: np.ndarray | Trajectory, **inputs: np.ndarray) -> Trajectory:
        """Validate and play one reference; returns reference, actual and what ``play`` gave."""
        takes = sorted(self.inputs - {REFERENCE})
        unknown = sorted(set(inputs) - set(takes))
        if unknown:
            hint = (
                " (a subclass whose play() takes feedforward_V sets accepts_feedforward = True)"
                if FEEDFORWARD in unknown
                else ""
            )
            raise DataError(
                f"{type(self).__name__} takes {', '.join(takes) or 'no inputs'} beside the "
                f"reference, got {', '.join(unknown)}{hint}"
            )
        ref = as_reference_array(reference, self.limits, self.dt)
        extra = {}
        for key, value in inputs.items():
            arr = np.asarray(value, dtype=float)
            if arr.shape != ref.shape or not np.isfinite(arr).all():
                raise DataError(
                    f"{key} must be {ref.shape[0]} finite samples, one per reference sample, "
                    f"got shape {arr.shape}" + ("" if arr.shape != ref.shape else " with NaN or inf")
                )
            extra[key] = arr.copy()
        if self.check_velocity and ref.size > 1:
            self.limits.widened(1e-9).require(
                ref,
                self.dt,
                quantities=("velocity",),
                what="the reference",
                advice="slow the trajectory down, or raise limits.velocity_um_s if the rig can take it",
            )
        measured = self.play(ref.copy(), **extra)
        signals: dict[str, Any]
        if isinstance(measured, Mapping):
            signals = dict(measured)
            if "actual" not in signals:
                raise DataError(
                    f"{type(self).__name__}.play returned {sorted(signals)}; "
                    "it must include 'actual' (the measured position, um)"
                )
        else:
            signals = {"actual": measured}
        for key, value in signals.items():
            arr = np.asarray(value, dtype=float)
            if arr.shape != ref.shape:
                raise DataError(
                    f"{type(self).__name__}.play returned {key!r} of shape "
                    f"{arr.shape}; expected {ref.shape}, one sample per reference "
                    "sample"
                )
            signals[key] = arr
        signals["reference"] = ref
        if FEEDFORWARD in extra:
            signals.setdefault("feedforward", extra[FEEDFORWARD])
        self.runs += 1
        return Trajectory(self.dt, signals, name=f"{self.name}{self.runs - 1}")

    def run_batch(self, references: np.ndarray, **inputs: np.ndarray) -> list[Trajectory]:
        """Play references (b, n) one after another."""
        refs = np.asarray(references, dtype=float)
        if refs.ndim != 2:
            raise DataError(f"references must have shape (batch, samples), got {refs.shape}")
        rows = {}
        for key, value in inputs.items():
            arr = np.asarray(value, dtype=float)
            if arr.shape != refs.shape:
                raise DataError(f"{key} must have the shape of the references {refs.shape}, got {arr.shape}")
            rows[key] = arr
        return [self.run(row, **{k: v[i] for k, v in rows.items()}) for i, row in enumerate(refs)]


@dataclasses.dataclass(frozen=True)
class PlantReport:
    """What :func:`check_plant` found.

    Attributes
    ----------
    plant : str
        The plant's type name.
    passed : tuple of str
        Checks that passed.
    failures : tuple of str
        Checks that failed, each with what was wrong.
    skipped : tuple of str
        Checks not run, with why.
    """

    plant: str
    passed: tuple[str, ...]
    failures: tuple[str, ...]
    skipped: tuple[str, ...]

    @property
    def ok(self) -> bool:
        return not self.failures

    def __str__(self) -> str:
        lines = [f"{self.plant}: {len(self.passed)} passed, {len(self.failures)} failed, {len(self.skipped)} skipped"]
        lines += [f"  FAIL {f}" for f in self.failures]
        lines += [f"  skip {s}" for s in self.skipped]
        return "\n".join(lines)


def _probe_reference(plant, n: int) -> np.ndarray:
    """A smooth reference inside the stroke and the declared speed/acceleration."""
    lo, hi = plant.limits.stroke_um
    mid, amp = 0.5 * (lo + hi), 0.1 * (hi - lo)
    t = np.arange(n) * plant.dt
    f = 20.0
    v_lim, a_lim = plant.limits.velocity_um_s, plant.limits.acceleration_um_s2
    if np.isfinite(v_lim) and v_lim > 0:
        f = min(f, 0.5 * v_lim / (2 * np.pi * amp))
    if np.isfinite(a_lim) and a_lim > 0:
        f = min(f, np.sqrt(0.5 * a_lim / amp) / (2 * np.pi))
    return mid + amp * np.sin(2 * np.pi * f * t)


def check_plant(
    plant: Any, *, n: int = 2000, seed: int = 0, reproducible: bool | None = None, raise_on_failure: bool = True
) -> PlantReport:
    """Check that ``plant`` meets the plant contract of :mod:`piezotrack.plant`.

    Checks: the Plant protocol; ``dt`` finite and positive; limits declared
    and sane; ``inputs`` a set of names and ``feedback`` a known law, the
    reference among the inputs of a closed loop; ``feedforward_V`` taken
    where declared and refused where not; ``run`` returns a Trajectory at ``dt`` with ``reference`` (equal
    to the input) and finite ``actual`` of the input's length and does not
    modify its input; ``reset(seed)`` reproduces runs (where the plant
    claims it); ``run_batch`` equals ``run`` one by one (values where
    reproducible, else shapes); NaN, out-of-stroke, 2-D, empty and
    wrong-rate references are rejected with a ``ValueError``.

    Parameters
    ----------
    plant : Plant
    n : int
        Samples per probe run.
    seed : int
        Seed for the reproducibility checks.
    reproducible : bool, optional
        Whether to demand exact repeats; default ``plant.reproducible`` if it
        has that attribute, else True (the contract's default).
    raise_on_failure : bool
        Raise :class:`PlantConformanceError` listing every failure (default);
        otherwise return the report.

    Returns
    -------
    PlantReport

    Examples
    --------
    >>> from piezotrack.twin import TwinPlant
    >>> check_plant(TwinPlant(), n=500).ok
    True
    """
    name = type(plant).__name__
    passed: list[str] = []
    failures: list[str] = []
    skipped: list[str] = []

    def check(label: str, ok: bool, why: str = "") -> bool:
        (passed.append(label) if ok else failures.append(f"{label}: {why}" if why else label))
        return ok

    def attempt(label: str, fn):
        try:
            return True, fn()
        except Exception as exc:  # noqa: BLE001 - any failure is a finding
            failures.append(f"{label}: raised {type(exc).__name__}: {exc}")
            return False, None

    def report() -> PlantReport:
        result = PlantReport(name, tuple(passed), tuple(failures), tuple(skipped))
        if failures and raise_on_failure:
            raise PlantConformanceError(
                f"{name} does not meet the plant contract ({len(failures)} failure(s)):\n"
                + "\n".join(f"- {f}" for f in failures)
            )
        return result

    if not check(
        "implements the Plant protocol (dt, limits, inputs, feedback, reset, run, run_batch)",
        isinstance(plant, Plant),
        "missing "
        + ", ".join(
            a for a in ("dt", "limits", "inputs", "feedback", "reset", "run", "run_batch") if not hasattr(plant, a)
        ),
    ):
        return report()
    ok, dt = attempt("dt", lambda: plant.dt)
    if ok and not check(
        "dt is a finite positive number of seconds",
        isinstance(dt, (int, float, np.floating)) and np.isfinite(dt) and dt > 0,
        f"got {dt!r}",
    ):
        return report()
    if not ok:
        return report()
    ok, lim = attempt("limits", lambda: plant.limits)
    if not ok or not check("limits is a PlantLimits", isinstance(lim, PlantLimits), f"got {type(lim).__name__}"):
        return report()
    lo, hi = lim.stroke_um
    sane = [
        check(
            "stroke_um is finite with min < max", bool(np.isfinite([lo, hi]).all() and lo < hi), f"got {lim.stroke_um}"
        ),
        check("voltage_V has min < max", bool(lim.voltage_V[0] < lim.voltage_V[1]), f"got {lim.voltage_V}"),
        check(
            "velocity_um_s and acceleration_um_s2 are positive",
            lim.velocity_um_s > 0 and lim.acceleration_um_s2 > 0,
            f"got {lim.velocity_um_s}, {lim.acceleration_um_s2}",
        ),
    ]
    if not all(sane):
        return report()
    ok, declared = attempt("inputs and feedback", lambda: (plant.inputs, plant.feedback))
    if not ok:
        return report()
    inputs, feedback = declared
    if not all(
        [
            check(
                "inputs is a set of input names",
                isinstance(inputs, (set, frozenset)) and all(isinstance(k, str) for k in inputs),
                f"got {inputs!r}",
            ),
            check(f"feedback is one of {', '.join(FEEDBACK_LAWS)}", feedback in FEEDBACK_LAWS, f"got {feedback!r}"),
        ]
    ):
        return report()
    check(
        "a closed-loop plant accepts the reference",
        REFERENCE in inputs or feedback == "open",
        f"feedback {feedback!r} but inputs {sorted(inputs)} lack {REFERENCE!r}",
    )

    ref = _probe_reference(plant, n)
    ref2 = ref[::-1].copy()
    claims = getattr(plant, "reproducible", True) if reproducible is None else reproducible

    ok, _ = attempt("reset(seed)", lambda: plant.reset(seed))
    if not ok:
        return report()
    given = ref.copy()
    ok, run = attempt("run(reference)", lambda: plant.run(given))
    if not ok:
        return report()
    check("run does not modify its input", np.array_equal(given, ref))
    if not check("run returns a Trajectory", isinstance(run, Trajectory), f"got {type(run).__name__}"):
        return report()
    check("the trajectory is sampled at plant.dt", np.isclose(run.dt, dt, rtol=1e-9), f"dt {run.dt} vs plant.dt {dt}")
    has = [
        check(f"the trajectory has {sig!r}", sig in run, f"it has {sorted(run.signals)}")
        for sig in ("reference", "actual")
    ]
    if all(has):
        check(
            "the trajectory has one sample per reference sample", run.n == n, f"{run.n} samples for a reference of {n}"
        )
        if run.n == n:
            check(
                "trajectory 'reference' equals the reference played",
                np.allclose(run["reference"], ref, rtol=0, atol=1e-9 * max(1.0, hi - lo)),
            )
        check("'actual' is finite", bool(np.isfinite(run["actual"]).all()))

    if claims:

        def twice():
            plant.reset(seed)
            a = plant.run(ref)
            plant.reset(seed)
            return a, plant.run(ref)

        ok, pair = attempt("reset(seed) reproducibility", twice)
        if ok:
            a, b = pair
            check(
                "reset(seed) makes run repeat exactly",
                all(k in b and np.array_equal(a[k], b[k]) for k in a.signals),
                "the same seed gave different results; seed all randomness in reset",
            )
    else:
        skipped.append("reset(seed) reproducibility: the plant declares reproducible = False")

    def batch_vs_single():
        plant.reset(seed)
        batch = plant.run_batch(np.stack([ref, ref2]))
        plant.reset(seed)
        single = [plant.run(ref), plant.run(ref2)]
        return batch, single

    ok, pair = attempt("run_batch(references)", batch_vs_single)
    if ok:
        batch, single = pair
        if check(
            "run_batch returns one Trajectory per reference",
            isinstance(batch, list | tuple) and len(batch) == 2 and all(isinstance(b, Trajectory) for b in batch),
            f"got {type(batch).__name__}",
        ):
            if claims:
                check(
                    "run_batch equals run one by one",
                    all(
                        np.array_equal(b[k], s[k])
                        for b, s in zip(batch, single, strict=True)
                        for k in ("reference", "actual")
                        if k in b and k in s
                    ),
                    "batched and one-by-one runs differ; seed run j of a sequence the same way",
                )
            else:
                check(
                    "run_batch gives the shapes of run one by one",
                    all(b.n == s.n for b, s in zip(batch, single, strict=True)),
                )

    plant.reset(seed)
    if FEEDFORWARD in inputs:
        ok, run_ff = attempt(
            "run(reference, feedforward_V=...) (declared in inputs)", lambda: plant.run(ref, feedforward_V=np.zeros(n))
        )
        if ok:
            check(
                "run with feedforward_V returns a Trajectory of the reference's length",
                isinstance(run_ff, Trajectory) and run_ff.n == n,
                f"got {type(run_ff).__name__}",
            )
    else:
        try:
            plant.run(ref, feedforward_V=np.zeros(n))
        except ValueError:
            passed.append("run rejects feedforward_V (not declared in inputs)")
        except Exception as exc:  # noqa: BLE001
            failures.append(
                f"run rejects feedforward_V (not declared in inputs): raised {type(exc).__name__} "
                f"({exc}), expected a ValueError"
            )
        else:
            failures.append(
                "run rejects feedforward_V (not declared in inputs): it was accepted; declare "
                f"{FEEDFORWARD!r} in inputs or refuse it"
            )

    middle = np.arange(n) == n // 2
    bad_inputs = {
        "a NaN sample": np.where(middle, np.nan, ref),
        "a sample above the stroke": np.where(middle, hi + 0.1 * (hi - lo) + 1.0, ref),
        "a sample below the stroke": np.where(middle, lo - 0.1 * (hi - lo) - 1.0, ref),
        "a 2-D array": np.stack([ref, ref]),
        "an empty array": np.zeros(0),
        "a Trajectory at another rate": Trajectory(2 * dt, {"reference": ref}),
    }
    if REFERENCE not in inputs:  # an open loop ignores its reference's positions
        for label in ("a sample above the stroke", "a sample below the stroke"):
            del bad_inputs[label]
            skipped.append(f"run rejects {label}: the plant does not take a reference (feedback 'open')")
    for label, bad in bad_inputs.items():
        plant.reset(seed)
        try:
            plant.run(bad)
        except ValueError:
            passed.append(f"run rejects {label}")
        except Exception as exc:  # noqa: BLE001
            failures.append(
                f"run rejects {label}: raised {type(exc).__name__} ({exc}), "
                "expected a ValueError (e.g. piezotrack.errors.DataError)"
            )
        else:
            failures.append(f"run rejects {label}: it was accepted")
    return report()
