"""Public conformance checkers: is this a plant, is this a tracking method?

As scikit-learn's ``check_estimator`` and Gymnasium's ``check_env`` do, each
checker runs a fixed set of small named checks on what it is given, collects
every finding and returns a report (or raises an error listing every failure):

* :func:`check_plant` — any plant (the twin, a replayed recording, a rig
  behind a driver) against the contract of :mod:`piezotrack.plant`; returns a
  :class:`PlantReport`, raises :class:`PlantConformanceError`;
* :func:`check_method` — a tracking method (an instance, its class or its
  registered name) against the contract of :mod:`piezotrack.methods`, fitted
  on tiny sources made on a twin from the method's own declared
  ``tiny_params`` and ``fits_on``; returns a :class:`MethodReport`, raises
  :class:`MethodConformanceError`.

``tests/test_method_conformance.py`` runs :func:`check_method` on every
registered method, so a new method needs no edit of the suite: it declares its
tags (``tiny_params`` among them) and passes.
"""

from __future__ import annotations

import copy
import dataclasses
import inspect
from collections.abc import Callable, Mapping
from typing import Any, NamedTuple, TypeVar

import numpy as np

from piezotrack.errors import ConfigError, DataError, NotFittedError, PiezotrackError
from piezotrack.estimator import Estimator
from piezotrack.methods import (
    METHODS,
    RECORDINGS,
    FeedforwardMethod,
    TrackingMethod,
    UnsupportedPlantError,
    fit_method,
    load_methods,
    make,
    score,
    tags,
)
from piezotrack.plant import FEEDBACK_LAWS, FEEDFORWARD, REFERENCE, Plant, PlantLimits, as_reference_array
from piezotrack.trajectories.excitation import plant_references, record
from piezotrack.trajectory import Trajectory
from piezotrack.twin import TwinPlant

__all__ = [
    "ConformanceReport",
    "MethodConformanceError",
    "MethodReport",
    "PlantConformanceError",
    "PlantReport",
    "check_method",
    "check_plant",
]


class PlantConformanceError(PiezotrackError, ValueError):
    """A plant does not meet the plant contract; the message lists every failure."""


class MethodConformanceError(PiezotrackError, ValueError):
    """A tracking method does not meet the method contract; the message lists every failure."""


@dataclasses.dataclass(frozen=True)
class ConformanceReport:
    """What a checker found (:class:`PlantReport`, :class:`MethodReport`).

    Attributes
    ----------
    subject : str
        What was checked: a plant's type name, a method's registry name and class.
    passed : tuple of str
        Checks that passed.
    failures : tuple of str
        Checks that failed, each with what was wrong.
    skipped : tuple of str
        Checks not run, with why.
    """

    subject: str
    passed: tuple[str, ...]
    failures: tuple[str, ...]
    skipped: tuple[str, ...]

    @property
    def ok(self) -> bool:
        """Whether no check failed."""
        return not self.failures

    def __str__(self) -> str:
        counts = f"{len(self.passed)} passed, {len(self.failures)} failed, {len(self.skipped)} skipped"
        lines = [f"{self.subject}: {counts}"]
        lines += [f"  FAIL {f}" for f in self.failures]
        lines += [f"  skip {s}" for s in self.skipped]
        return "\n".join(lines)


class PlantReport(ConformanceReport):
    """What :func:`check_plant` found; the subject is the plant's type name (also ``plant``)."""

    @property
    def plant(self) -> str:
        """The plant's type name."""
        return self.subject


class MethodReport(ConformanceReport):
    """What :func:`check_method` found; the subject is the method's registry name and class (``"pid (PID)"``)."""

    @property
    def method(self) -> str:
        """The method's registry name and class."""
        return self.subject


_R = TypeVar("_R", bound=ConformanceReport)


class _Findings:
    """The checks' findings as they are made: passed, failed (with why) and skipped."""

    def __init__(self) -> None:
        self.passed: list[str] = []
        self.failures: list[str] = []
        self.skipped: list[str] = []

    def check(self, label: str, ok: bool, why: str = "") -> bool:
        """Record ``label`` as passed or (with ``why``) failed; returns ``ok``."""
        (self.passed.append(label) if ok else self.failures.append(f"{label}: {why}" if why else label))
        return ok

    def attempt(self, label: str, fn: Callable[[], Any]) -> tuple[bool, Any]:
        """``(True, fn())``, or ``(False, None)`` with the exception recorded as a failure of ``label``."""
        try:
            return True, fn()
        except Exception as exc:  # noqa: BLE001 - any failure is a finding
            self.failures.append(f"{label}: raised {type(exc).__name__}: {exc}")
            return False, None

    def refuses(
        self,
        label: str,
        fn: Callable[[], Any],
        *,
        error: type[BaseException] = ValueError,
        expected: str = "a ValueError",
        accepted: str = "it was accepted",
        says: str | None = None,
    ) -> bool:
        """Whether ``fn()`` raised ``error`` (whose message contains ``says``); any other outcome is a failure."""
        try:
            fn()
        except error as exc:
            if says is not None and says not in str(exc):
                self.failures.append(f"{label}: the {type(exc).__name__} does not say {says!r}: {exc}")
                return False
            self.passed.append(label)
            return True
        except Exception as exc:  # noqa: BLE001 - any other failure is a finding
            self.failures.append(f"{label}: raised {type(exc).__name__} ({exc}), expected {expected}")
            return False
        self.failures.append(f"{label}: {accepted}")
        return False

    def report(
        self, report_cls: type[_R], subject: str, error: type[Exception], contract: str, raise_on_failure: bool
    ) -> _R:
        """The report of ``report_cls`` on ``subject``; raises ``error`` listing the failures if asked to."""
        if self.failures and raise_on_failure:
            raise error(
                f"{subject} does not meet the {contract} ({len(self.failures)} failure(s)):\n"
                + "\n".join(f"- {f}" for f in self.failures)
            )
        return report_cls(subject, tuple(self.passed), tuple(self.failures), tuple(self.skipped))


def _sine(dt: float, limits: PlantLimits, n: int, *, fraction: float, hz: float, phase: float = 0.0) -> np.ndarray:
    """A sine about the middle of the stroke, ``fraction`` of its span in amplitude, inside the declared speed and
    acceleration (slower than ``hz`` where they demand it), µm."""
    lo, hi = limits.stroke_um
    mid, amp = 0.5 * (lo + hi), fraction * (hi - lo)
    t = np.arange(n) * dt
    f = hz
    v_lim, a_lim = limits.velocity_um_s, limits.acceleration_um_s2
    if np.isfinite(v_lim) and v_lim > 0:
        f = min(f, 0.5 * v_lim / (2 * np.pi * amp))
    if np.isfinite(a_lim) and a_lim > 0:
        f = min(f, np.sqrt(0.5 * a_lim / amp) / (2 * np.pi))
    return mid + amp * np.sin(2 * np.pi * f * t + phase)


# --------------------------------------------------------------------------- the plant checks


class _Declared(NamedTuple):
    """What a plant declared, once checked."""

    dt: float
    limits: PlantLimits
    inputs: frozenset[str]


_PLANT_MEMBERS = ("dt", "limits", "inputs", "feedback", "reset", "run", "run_batch")


def _check_protocol(found: _Findings, plant: Any) -> bool:
    return found.check(
        f"implements the Plant protocol ({', '.join(_PLANT_MEMBERS)})",
        isinstance(plant, Plant),
        "missing " + ", ".join(a for a in _PLANT_MEMBERS if not hasattr(plant, a)),
    )


def _check_dt(found: _Findings, plant: Any) -> float | None:
    ok, dt = found.attempt("dt", lambda: plant.dt)
    if not ok or not found.check(
        "dt is a finite positive number of seconds",
        isinstance(dt, (int, float, np.floating)) and np.isfinite(dt) and dt > 0,
        f"got {dt!r}",
    ):
        return None
    return dt


def _check_limits(found: _Findings, plant: Any) -> PlantLimits | None:
    ok, lim = found.attempt("limits", lambda: plant.limits)
    if not ok or not found.check("limits is a PlantLimits", isinstance(lim, PlantLimits), f"got {type(lim).__name__}"):
        return None
    lo, hi = lim.stroke_um
    sane = [
        found.check(
            "stroke_um is finite with min < max", bool(np.isfinite([lo, hi]).all() and lo < hi), f"got {lim.stroke_um}"
        ),
        found.check("voltage_V has min < max", bool(lim.voltage_V[0] < lim.voltage_V[1]), f"got {lim.voltage_V}"),
        found.check(
            "velocity_um_s and acceleration_um_s2 are positive",
            lim.velocity_um_s > 0 and lim.acceleration_um_s2 > 0,
            f"got {lim.velocity_um_s}, {lim.acceleration_um_s2}",
        ),
    ]
    return lim if all(sane) else None


def _check_inputs(found: _Findings, plant: Any) -> frozenset[str] | None:
    ok, declared = found.attempt("inputs and feedback", lambda: (plant.inputs, plant.feedback))
    if not ok:
        return None
    inputs, feedback = declared
    named = found.check(
        "inputs is a set of input names",
        isinstance(inputs, (set, frozenset)) and all(isinstance(k, str) for k in inputs),
        f"got {inputs!r}",
    )
    known = found.check(
        f"feedback is one of {', '.join(FEEDBACK_LAWS)}", feedback in FEEDBACK_LAWS, f"got {feedback!r}"
    )
    if not (named and known):
        return None
    found.check(
        "a closed-loop plant accepts the reference",
        REFERENCE in inputs or feedback == "open",
        f"feedback {feedback!r} but inputs {sorted(inputs)} lack {REFERENCE!r}",
    )
    return frozenset(inputs)


def _check_declarations(found: _Findings, plant: Any) -> _Declared | None:
    """The protocol, ``dt``, ``limits``, ``inputs`` and ``feedback``; None where the runs cannot be checked."""
    if not _check_protocol(found, plant):
        return None
    dt = _check_dt(found, plant)
    limits = _check_limits(found, plant) if dt is not None else None
    inputs = _check_inputs(found, plant) if limits is not None else None
    return None if inputs is None else _Declared(dt, limits, inputs)


def _check_first_run(found: _Findings, plant: Any, ref: np.ndarray, declared: _Declared, seed: int) -> bool:
    """``reset`` and one ``run``: its Trajectory, rate, signals and length; False where nothing more can run."""
    ok, _ = found.attempt("reset(seed)", lambda: plant.reset(seed))
    if not ok:
        return False
    given = ref.copy()
    ok, run = found.attempt("run(reference)", lambda: plant.run(given))
    if not ok:
        return False
    found.check("run does not modify its input", np.array_equal(given, ref))
    if not found.check("run returns a Trajectory", isinstance(run, Trajectory), f"got {type(run).__name__}"):
        return False
    dt, n = declared.dt, ref.size
    found.check(
        "the trajectory is sampled at plant.dt", np.isclose(run.dt, dt, rtol=1e-9), f"dt {run.dt} vs plant.dt {dt}"
    )
    has = [
        found.check(f"the trajectory has {sig!r}", sig in run, f"it has {sorted(run.signals)}")
        for sig in ("reference", "actual")
    ]
    if all(has):
        found.check(
            "the trajectory has one sample per reference sample", run.n == n, f"{run.n} samples for a reference of {n}"
        )
        if run.n == n:
            lo, hi = declared.limits.stroke_um
            found.check(
                "trajectory 'reference' equals the reference played",
                np.allclose(run["reference"], ref, rtol=0, atol=1e-9 * max(1.0, hi - lo)),
            )
        found.check("'actual' is finite", bool(np.isfinite(run["actual"]).all()))
    return True


def _check_reproducible(found: _Findings, plant: Any, ref: np.ndarray, seed: int, claims: bool) -> None:
    if not claims:
        found.skipped.append("reset(seed) reproducibility: the plant declares reproducible = False")
        return

    def twice():
        plant.reset(seed)
        a = plant.run(ref)
        plant.reset(seed)
        return a, plant.run(ref)

    ok, pair = found.attempt("reset(seed) reproducibility", twice)
    if ok:
        a, b = pair
        found.check(
            "reset(seed) makes run repeat exactly",
            all(k in b and np.array_equal(a[k], b[k]) for k in a.signals),
            "the same seed gave different results; seed all randomness in reset",
        )


def _check_batch(found: _Findings, plant: Any, ref: np.ndarray, seed: int, claims: bool) -> None:
    ref2 = ref[::-1].copy()

    def batch_vs_single():
        plant.reset(seed)
        batch = plant.run_batch(np.stack([ref, ref2]))
        plant.reset(seed)
        return batch, [plant.run(ref), plant.run(ref2)]

    ok, pair = found.attempt("run_batch(references)", batch_vs_single)
    if not ok:
        return
    batch, single = pair
    if not found.check(
        "run_batch returns one Trajectory per reference",
        isinstance(batch, list | tuple) and len(batch) == 2 and all(isinstance(b, Trajectory) for b in batch),
        f"got {type(batch).__name__}",
    ):
        return
    if claims:
        found.check(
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
        found.check(
            "run_batch gives the shapes of run one by one", all(b.n == s.n for b, s in zip(batch, single, strict=True))
        )


def _check_feedforward(found: _Findings, plant: Any, ref: np.ndarray, inputs: frozenset[str]) -> None:
    """``feedforward_V`` is taken where declared and refused (with a ValueError) where not."""
    zeros = np.zeros(ref.size)
    if FEEDFORWARD not in inputs:
        found.refuses(
            "run rejects feedforward_V (not declared in inputs)",
            lambda: plant.run(ref, feedforward_V=zeros),
            accepted=f"it was accepted; declare {FEEDFORWARD!r} in inputs or refuse it",
        )
        return
    ok, run_ff = found.attempt(
        "run(reference, feedforward_V=...) (declared in inputs)", lambda: plant.run(ref, feedforward_V=zeros)
    )
    if ok:
        found.check(
            "run with feedforward_V returns a Trajectory of the reference's length",
            isinstance(run_ff, Trajectory) and run_ff.n == ref.size,
            f"got {type(run_ff).__name__}",
        )


def _check_bad_references(found: _Findings, plant: Any, ref: np.ndarray, declared: _Declared, seed: int) -> None:
    """NaN, out-of-stroke, 2-D, empty and wrong-rate references are refused with a ValueError."""
    lo, hi = declared.limits.stroke_um
    middle = np.arange(ref.size) == ref.size // 2
    bad_inputs = {
        "a NaN sample": np.where(middle, np.nan, ref),
        "a sample above the stroke": np.where(middle, hi + 0.1 * (hi - lo) + 1.0, ref),
        "a sample below the stroke": np.where(middle, lo - 0.1 * (hi - lo) - 1.0, ref),
        "a 2-D array": np.stack([ref, ref]),
        "an empty array": np.zeros(0),
        "a Trajectory at another rate": Trajectory(2 * declared.dt, {"reference": ref}),
    }
    if REFERENCE not in declared.inputs:  # an open loop ignores its reference's positions
        for label in ("a sample above the stroke", "a sample below the stroke"):
            del bad_inputs[label]
            found.skipped.append(f"run rejects {label}: the plant does not take a reference (feedback 'open')")
    for label, bad in bad_inputs.items():
        plant.reset(seed)
        found.refuses(
            f"run rejects {label}",
            lambda bad=bad: plant.run(bad),
            expected="a ValueError (e.g. piezotrack.errors.DataError)",
        )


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
    found = _Findings()
    declared = _check_declarations(found, plant)
    if declared is not None:
        ref = _sine(declared.dt, declared.limits, n, fraction=0.1, hz=20.0)
        claims = getattr(plant, "reproducible", True) if reproducible is None else reproducible
        if _check_first_run(found, plant, ref, declared, seed):
            _check_reproducible(found, plant, ref, seed, claims)
            _check_batch(found, plant, ref, seed, claims)
            plant.reset(seed)
            _check_feedforward(found, plant, ref, declared.inputs)
            _check_bad_references(found, plant, ref, declared, seed)
    return found.report(PlantReport, type(plant).__name__, PlantConformanceError, "plant contract", raise_on_failure)


# --------------------------------------------------------------------------- the method checks


class _ProbePlant:
    """A plant that declares ``inputs`` and ``feedback`` and counts what is played on it (``played``).

    It follows the Plant protocol: it validates each reference as a plant must,
    refuses inputs it does not declare, and measures the reference itself (a
    perfect loop), recording a given ``feedforward_V`` as ``feedforward``.
    """

    def __init__(self, dt: float, limits: PlantLimits, *, inputs: frozenset[str], feedback: str) -> None:
        self.dt, self.limits, self.inputs, self.feedback = dt, limits, inputs, feedback
        self.played = 0

    def reset(self, seed: int | None = None) -> None:
        """Nothing to seed."""

    def run(self, reference: np.ndarray, **inputs: np.ndarray) -> Trajectory:
        undeclared = sorted(set(inputs) - (self.inputs - {REFERENCE}))
        if undeclared:
            raise DataError(f"{type(self).__name__} takes no {', '.join(undeclared)}")
        ref = as_reference_array(reference, self.limits, self.dt, check_stroke=REFERENCE in self.inputs)
        self.played += 1
        signals = {"reference": ref, "actual": ref.copy()}
        if FEEDFORWARD in inputs:
            signals["feedforward"] = np.asarray(inputs[FEEDFORWARD], dtype=float)
        return Trajectory(self.dt, signals, name=f"probe{self.played - 1}")

    def run_batch(self, references: np.ndarray, **inputs: np.ndarray) -> list[Trajectory]:
        return [self.run(r, **{k: v[i] for k, v in inputs.items()}) for i, r in enumerate(np.asarray(references))]


#: Desired trajectory of the method checks: a 5 Hz sine over a seventh of the stroke (5 µm on the twin), 0.3 s.
_DESIRED_FRACTION, _DESIRED_HZ, _DESIRED_S = 1 / 14, 5.0, 0.3
#: Recordings of a method fitted on recordings: 4 closed-loop excitations of 0.6 s, 10 strokes a second.
_RECORDINGS, _RECORDING_S, _RECORDING_STROKES_PER_S = 4, 0.6, 10.0


class _Sources:
    """The tiny sources a method is fitted and tracked on, made on ``plant`` (reset to ``seed`` before each use)."""

    def __init__(self, plant: Any, seed: int) -> None:
        self.plant, self.seed = plant, seed
        n = int(round(_DESIRED_S / plant.dt))
        yd = _sine(plant.dt, plant.limits, n, fraction=_DESIRED_FRACTION, hz=_DESIRED_HZ, phase=-np.pi / 2)
        self.desired = Trajectory(plant.dt, {"desired": yd}, name="conformance")
        lo, hi = plant.limits.stroke_um
        self.amplitude_um = _DESIRED_FRACTION * (hi - lo)

    def fresh(self) -> Any:
        """The plant, reset to the seed."""
        self.plant.reset(self.seed)
        return self.plant

    def for_fit(self, fits_on: tuple[str, ...]) -> dict[str, Any]:
        """``fit_method``'s keywords: the plant and the desired trajectory, recordings where preferred."""
        sources = {"plant": self.fresh(), "desired": self.desired}
        if fits_on[0] == RECORDINGS:
            limits = self.plant.limits
            speed = _RECORDING_STROKES_PER_S * (limits.stroke_um[1] - limits.stroke_um[0])
            refs = plant_references(
                _RECORDINGS, _RECORDING_S, 1 / self.plant.dt, limits, seed=self.seed + 2, velocity_um_s=speed
            )
            sources["recordings"] = record(self.fresh(), refs)
            self.fresh()
        return sources

    def probe(self, method: Any, *, supported: bool) -> _ProbePlant:
        """A probe plant declaring what ``method`` needs, or (not ``supported``) an open loop taking no input."""
        if not supported:
            return _ProbePlant(self.plant.dt, self.plant.limits, inputs=frozenset(), feedback="open")
        declared = tags(method)
        feedback = (declared.needs_feedback or ("pi",))[0]
        inputs = frozenset({REFERENCE, declared.commands})
        return _ProbePlant(self.plant.dt, self.plant.limits, inputs=inputs, feedback=feedback)


def _same(a: Any, b: Any) -> bool:
    """Whether two parameter values are equal (arrays element by element)."""
    try:
        return bool(a == b)
    except (ValueError, TypeError):
        return bool(np.array_equal(a, b))


def _method_class(method_or_name: Any) -> type:
    if isinstance(method_or_name, str):
        load_methods()
        if method_or_name not in METHODS:
            raise ConfigError(f"unknown tracking method {method_or_name!r}; choose one of {', '.join(sorted(METHODS))}")
        return METHODS[method_or_name]
    return method_or_name if isinstance(method_or_name, type) else type(method_or_name)


def _registered(cls: type) -> bool:
    return METHODS.get(getattr(cls, "name", None)) is cls


def _check_tags(found: _Findings, cls: type) -> bool:
    """The tags are declared (:func:`~piezotrack.methods.tags`) and valid."""
    ok, declared = found.attempt("declares its tags (commands, fits_on, display_name)", lambda: tags(cls))
    if not ok:
        return False
    laws = declared.needs_feedback
    checks = [
        found.check(
            f"commands is {REFERENCE!r} or {FEEDFORWARD!r}",
            declared.commands in (REFERENCE, FEEDFORWARD),
            f"got {declared.commands!r}",
        ),
        found.check(
            f"needs_feedback is None or a tuple of {', '.join(FEEDBACK_LAWS)}",
            laws is None or (isinstance(laws, tuple) and bool(laws) and all(law in FEEDBACK_LAWS for law in laws)),
            f"got {laws!r}",
        ),
        found.check(
            "display_name is a non-empty string",
            isinstance(declared.display_name, str) and bool(declared.display_name),
            f"got {declared.display_name!r}",
        ),
        found.check(
            "tiny_params is a mapping of parameter names",
            isinstance(getattr(cls, "tiny_params", None), Mapping)
            and all(isinstance(k, str) for k in declared.tiny_params),
            f"got {getattr(cls, 'tiny_params', None)!r} (declare tiny_params = {{}} where the defaults fit in seconds)",
        ),
    ]
    return all(checks)


_METHOD_MEMBERS = ("name", "display_name", "commands", "needs_feedback", "fits_on", "tiny_params", "fit", "track")


def _check_construction(found: _Findings, cls: type) -> bool:
    """It constructs with defaults, unfitted, as what it declares; the constructor only stores its arguments."""
    ok, method = found.attempt("constructs with defaults", cls)
    if not ok:
        return False
    commands = tags(cls).commands
    kinds = [
        found.check(
            "is a TrackingMethod and an Estimator",
            isinstance(method, TrackingMethod) and isinstance(method, Estimator),
            "missing " + ", ".join(a for a in _METHOD_MEMBERS if not hasattr(method, a))
            if not isinstance(method, TrackingMethod)
            else "not a piezotrack.estimator.Estimator",
        ),
        found.check(
            "is a FeedforwardMethod exactly when it commands a feed-forward voltage",
            isinstance(method, FeedforwardMethod) == (commands == FEEDFORWARD),
            f"commands {commands!r}",
        ),
    ]
    if all(kinds):
        found.check("is not fitted when constructed", not method.is_fitted())
    names = list(inspect.signature(cls).parameters)
    label = "the constructor only stores its arguments (no validation: fit validates)"
    ok, odd = found.attempt(label, lambda: cls(**{k: "nonsense" for k in names}))
    if ok:
        stored = all(getattr(odd, k, None) == "nonsense" for k in names) and not odd.is_fitted()
        found.check(label, stored, "a parameter given 'nonsense' was not stored as it is")
    return all(kinds)


def _check_get_params(found: _Findings, cls: type) -> None:
    signature = inspect.signature(cls).parameters
    params = cls().get_params()
    found.check(
        "get_params are the constructor arguments with their defaults",
        list(params) == list(signature) and all(_same(params[k], p.default) for k, p in signature.items()),
        f"get_params {params!r}, constructor {dict((k, p.default) for k, p in signature.items())!r}",
    )


def _tiny_value(method: Any, key: str) -> Any:
    prefix, dot, field = key.partition(".")
    value = getattr(method, prefix)
    return getattr(value, field) if dot else value


def _check_tiny(found: _Findings, cls: type) -> Any:
    """The method built from its ``tiny_params`` (with :func:`~piezotrack.methods.make` where registered), or None."""
    tiny = tags(cls).tiny_params
    if _registered(cls):
        ok, method = found.attempt(f"make({cls.name!r}, **tiny_params)", lambda: make(cls.name, **tiny))
    else:
        ok, method = found.attempt("set_params(**tiny_params)", lambda: cls().set_params(**tiny))
    if not ok:
        return None
    wrong = [k for k, v in tiny.items() if not _same(_tiny_value(method, k), v)]
    found.check("tiny_params are the parameters it is built with", not wrong, f"{', '.join(wrong)} differ")
    return method


def _check_set_params(found: _Findings, cls: type) -> None:
    """``set_params`` refuses unknown names and resolves the dotted names of the nested settings it declares."""
    found.refuses(
        "set_params refuses an unknown name",
        lambda: cls().set_params(no_such_setting=1),
        error=ConfigError,
        expected="a ConfigError",
        says=f"{cls.__name__} has no parameter 'no_such_setting'",
    )
    found.refuses(
        "set_params refuses a dotted name of no nested settings",
        lambda: cls().set_params(**{"no_such_setting.field": 1}),
        error=ConfigError,
        expected="a ConfigError",
    )
    tiny = tags(cls).tiny_params
    for prefix, settings in dict(getattr(cls, "nested", {})).items():
        if not found.check(
            f"nested {prefix!r} is a parameter holding a dataclass",
            prefix in inspect.signature(cls).parameters and dataclasses.is_dataclass(settings),
            f"{cls.__name__}.nested names {prefix!r}: {settings!r}",
        ):
            continue
        _check_nested(found, cls, prefix, settings, tiny)


def _check_nested(found: _Findings, cls: type, prefix: str, settings: type, tiny: Mapping[str, Any]) -> None:
    """One nested settings parameter: a dotted name sets its field; an unknown field is refused."""
    given = [k for k in tiny if k.startswith(prefix + ".")]
    key = given[0] if given else f"{prefix}.{dataclasses.fields(settings)[0].name}"
    field = key.partition(".")[2]

    def resolve():
        value = tiny[key] if given else getattr(getattr(cls(), prefix) or settings(), field)
        nested = getattr(cls().set_params(**{key: value}), prefix)
        return isinstance(nested, settings) and _same(getattr(nested, field), value)

    ok, resolved = found.attempt(f"set_params resolves {key}", resolve)
    if ok:
        found.check(f"set_params resolves {key}", resolved, f"{prefix} is not a {settings.__name__} with that {field}")
    found.refuses(
        f"set_params refuses {prefix}.no_such_field",
        lambda: cls().set_params(**{f"{prefix}.no_such_field": 1}),
        error=ConfigError,
        expected="a ConfigError",
    )


def _check_unfitted(found: _Findings, method: Any, sources: _Sources) -> None:
    probe = sources.probe(method, supported=True)
    if found.refuses(
        "track before fit raises NotFittedError",
        lambda: method.track(probe, sources.desired, allow_extrapolation=True),
        error=NotFittedError,
        expected="a NotFittedError (piezotrack.errors)",
        says="fit",
    ):
        found.check("track before fit plays nothing", probe.played == 0, f"it played {probe.played} run(s) first")


def _check_fit(found: _Findings, method: Any, sources: _Sources) -> bool:
    """``fit_method`` on what the method prefers of what it declares it fits on; returns the method, fitted."""
    fits_on = tags(method).fits_on
    ok, result = found.attempt(f"fit_method on {fits_on[0]}", lambda: fit_method(method, **sources.for_fit(fits_on)))
    return ok and found.check(
        "fit returns the method itself, fitted", result is method and method.is_fitted(), f"got {result!r}"
    )


def _check_clone(found: _Findings, method: Any) -> None:
    """``clone`` gives an equal, unfitted method that shares no mutable parameter."""
    ok, clone = found.attempt("clone()", method.clone)
    if not ok:
        return
    params, copied = method.get_params(), clone.get_params()
    found.check(
        "clone gives an equal unfitted method",
        clone is not method
        and type(clone) is type(method)
        and list(params) == list(copied)
        and all(_same(params[k], copied[k]) for k in params)
        and method.is_fitted()
        and not clone.is_fitted(),
        f"clone {clone!r} of {method!r} (fitted: {clone.is_fitted()})",
    )
    shared = [
        k
        for k, v in copied.items()
        if (isinstance(v, (list, dict, np.ndarray)) or hasattr(v, "__dict__")) and v is params[k]
    ]
    found.check("clone shares no mutable parameter", not shared, f"{', '.join(shared)} shared")
    if copied:
        key = next(iter(copied))
        before = copy.deepcopy(params[key])
        clone.set_params(**{key: "changed"})
        found.check("set_params on the clone leaves the method alone", _same(method.get_params()[key], before), key)


def _check_tracks(found: _Findings, method: Any, sources: _Sources) -> None:
    """``score`` on the plant gives finite errors, well inside the desired sine's amplitude."""
    desired = sources.desired
    ok, scored = found.attempt(
        "track and score", lambda: score(method, sources.fresh(), desired, skip_s=0.05, allow_extrapolation=True)
    )
    if not ok:
        return
    run, errors = scored
    found.check(
        "track returns the desired trajectory's samples with it",
        run.n == desired.n and "desired" in run and np.array_equal(run["desired"], desired["desired"]),
        f"{run.n} samples for {desired.n}, signals {sorted(run.signals)}",
    )
    found.check(
        "score gives finite errors within twice the desired amplitude",
        bool(np.isfinite(errors.erms_um) and errors.erms_um < 2 * sources.amplitude_um),
        f"erms {errors.erms_um:.4g} µm for a sine of {sources.amplitude_um:.4g} µm",
    )


def _check_plants(found: _Findings, method: Any, sources: _Sources) -> None:
    """A plant lacking what it commands is refused before anything is played; one declaring it runs it."""
    lacking = sources.probe(method, supported=False)
    label = "a plant lacking what it commands is refused with UnsupportedPlantError"
    if found.refuses(
        label,
        lambda: method.track(lacking, sources.desired, allow_extrapolation=True),
        error=UnsupportedPlantError,
        expected="an UnsupportedPlantError (piezotrack.methods)",
        accepted="it was accepted (see piezotrack.methods.check_supports)",
        says="declares inputs",
    ):
        found.check(f"{label} before anything is played", lacking.played == 0, f"it played {lacking.played} run(s)")
    supporting = sources.probe(method, supported=True)
    ok, run = found.attempt(
        "track on a plant declaring what it needs",
        lambda: method.track(supporting, sources.desired, allow_extrapolation=True),
    )
    if ok:
        feedforward = tags(method).commands == FEEDFORWARD
        found.check(
            "a plant declaring what it needs plays the desired trajectory once, with what it commands",
            supporting.played == 1 and run.n == sources.desired.n and ("feedforward" in run) == feedforward,
            f"{supporting.played} run(s), {run.n} samples, signals {sorted(run.signals)}",
        )


def _subject(cls: type) -> str:
    name = getattr(cls, "name", None)
    return f"{name} ({cls.__name__})" if isinstance(name, str) and name != cls.__name__ else cls.__name__


def check_method(
    method_or_name: Any, *, plant: Any = None, seed: int = 0, raise_on_failure: bool = True
) -> MethodReport:
    """Check that a tracking method meets the method contract of :mod:`piezotrack.methods`.

    The method is built from its own declared ``tiny_params`` (with
    :func:`~piezotrack.methods.make` where it is registered), so the checks
    take seconds. Checks: the tags are declared and valid; it constructs with
    defaults, unfitted, as the kind it declares (``commands``); the
    constructor only stores its arguments; ``get_params`` are the constructor
    arguments with their defaults; ``set_params`` refuses unknown names and
    resolves the dotted names of the settings it declares ``nested``;
    ``track`` before ``fit`` raises :class:`~piezotrack.errors.NotFittedError`;
    :func:`~piezotrack.methods.fit_method` fits it on what it declares it fits
    on (``fits_on``; the first of them: nothing, a few closed-loop excitation
    recordings made on the plant, the plant itself, or trials of the plant on
    a short desired sine) and returns it; ``clone`` gives an equal unfitted
    method; ``track`` (``allow_extrapolation=True``) and
    :func:`~piezotrack.methods.score` give finite errors; a plant lacking what
    it commands (an open loop taking no input) is refused with
    :class:`~piezotrack.methods.UnsupportedPlantError` before anything is
    played on it, and a plant declaring what it needs runs it.

    Parameters
    ----------
    method_or_name : TrackingMethod, type or str
        A method, its class, or a registered name (:data:`~piezotrack.methods.METHODS`);
        the checks build their own instances of the class.
    plant : Plant, optional
        What the method is fitted and tracked on; default a twin
        (:class:`~piezotrack.twin.TwinPlant`).
    seed : int
        The plant is reset to it before each use.
    raise_on_failure : bool
        Raise :class:`MethodConformanceError` listing every failure (default);
        otherwise return the report.

    Returns
    -------
    MethodReport

    Examples
    --------
    >>> check_method("pid").ok
    True
    """
    cls = _method_class(method_or_name)
    found = _Findings()
    if _check_tags(found, cls) and _check_construction(found, cls):
        _check_get_params(found, cls)
        _check_set_params(found, cls)
        method = _check_tiny(found, cls)
        if method is not None:
            sources = _Sources(TwinPlant() if plant is None else plant, seed)
            _check_unfitted(found, method, sources)
            if _check_fit(found, method, sources):
                _check_clone(found, method)
                _check_tracks(found, method, sources)
                _check_plants(found, method, sources)
            else:
                found.skipped.append("clone, track, score and the plant checks: the method could not be fitted")
        else:
            found.skipped.append("fit, clone, track, score and the plant checks: the tiny method could not be built")
    return found.report(MethodReport, _subject(cls), MethodConformanceError, "method contract", raise_on_failure)
