"""What every tracking method looks like: two protocols, estimator manners and a registry.

A tracking method (PID, ILC, RBF-ILC, Closed-LSTM, PI-PISMC, Open-LSTM)
behaves like a scikit-learn estimator (:class:`piezotrack.estimator.Estimator`):

* the constructor only stores its hyper-parameters;
* ``fit(source)`` validates, learns, sets learned attributes ending in ``_``
  and returns the method itself; what ``source`` is depends on the method
  (recordings, a plant, or :class:`Trials` of a plant on one desired
  trajectory);
* ``track(plant, desired)`` plays a desired trajectory on a plant through the
  method and returns the recording with the ``desired`` signal added.

Methods come in two kinds, by what they command (``commands``):

* :class:`ReferenceMethod` — rewrite the loop's **reference** and leave its
  feedback alone (PID, the identity; ILC; RBF-ILC; Closed-LSTM);
* :class:`FeedforwardMethod` — play the desired trajectory as the reference
  and add a **feed-forward voltage** beside the loop (PI-PISMC, Open-LSTM).

A method states what it needs of a plant (``commands`` and
``needs_feedback``); :func:`check_supports` compares that with what the
plant declares (``plant.inputs``, ``plant.feedback``) and raises
:class:`UnsupportedPlantError` before anything runs. Calling ``track`` before
``fit`` raises :class:`NotFittedError`. Methods are registered by name in
:data:`METHODS` with :func:`register` (:func:`piezotrack.methods.make` builds
the built-in ones by name); :func:`score` runs one and measures its tracking
errors.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from typing import Any, ClassVar, Protocol, TypeVar, runtime_checkable

import numpy as np

from piezotrack.analysis.metrics import TrackingErrors, tracking_errors
from piezotrack.errors import DataError, NotFittedError, PiezotrackError
from piezotrack.plant import FEEDFORWARD, REFERENCE, Plant, ReconfigurablePlant, describe_plant
from piezotrack.trajectory import Trajectory

__all__ = [
    "FIT_SOURCES",
    "METHODS",
    "NOTHING",
    "PLANT",
    "RECORDINGS",
    "TRIALS",
    "FeedforwardMethod",
    "MethodTags",
    "NotFittedError",
    "ReferenceMethod",
    "TrackingMethod",
    "Trials",
    "UnsupportedPlantError",
    "check_fitted",
    "check_supports",
    "desired_signal",
    "display_name",
    "fit_method",
    "open_loop_plant",
    "play_feedforward",
    "register",
    "score",
    "tags",
    "with_drive_voltage",
]


class UnsupportedPlantError(PiezotrackError, TypeError):
    """A method cannot run on the plant (or source) it was given; the message says what each declares."""


#: What a method fits on (its ``fits_on`` tag, in order of preference; :func:`fit_method` reads it):
#: nothing at all (PID), closed- or open-loop recordings, a plant it records on itself, or
#: :class:`Trials` of a plant on one desired trajectory (ILC).
NOTHING, RECORDINGS, PLANT, TRIALS = "nothing", "recordings", "plant", "trials"
FIT_SOURCES: tuple[str, ...] = (NOTHING, RECORDINGS, PLANT, TRIALS)


@runtime_checkable
class TrackingMethod(Protocol):
    """A learned or model-based way of making a plant follow a desired trajectory.

    Besides ``fit`` and ``track``, a method declares its tags as class attributes
    (read together by :func:`tags`): what it commands, the feedback it needs, what
    it fits on, the name tables show, and a tiny configuration the conformance
    suite (:func:`piezotrack.checks.check_method`) runs it with.
    """

    name: str
    #: The name tables and figures show ("Closed-LSTM"); ``name`` is the registry's ("closed_lstm").
    display_name: ClassVar[str]
    #: What the method commands: :data:`~piezotrack.plant.REFERENCE` or :data:`~piezotrack.plant.FEEDFORWARD`.
    commands: ClassVar[str]
    #: The feedback laws it can run beside (None: any closed loop for a reference method, any at all otherwise).
    needs_feedback: ClassVar[tuple[str, ...] | None]
    #: What ``fit`` takes, in order of preference: members of :data:`FIT_SOURCES`.
    fits_on: ClassVar[tuple[str, ...]]
    #: Constructor parameters (dotted keys for nested settings) of a configuration that fits in seconds.
    tiny_params: ClassVar[Mapping[str, Any]]

    def fit(self, source: Any, *, progress: bool = False) -> TrackingMethod: ...

    def track(self, plant: Plant, desired: Trajectory, *, allow_extrapolation: bool = False) -> Trajectory: ...


class ReferenceMethod(TrackingMethod, Protocol):
    """A method that rewrites the reference of the plant's own closed loop (``commands == "reference"``).

    Not checkable with ``isinstance`` (it adds no member to tell it by): read
    ``tags(method).commands`` instead.
    """

    _is_runtime_protocol = False  # before Python 3.12 a Protocol subclass inherits @runtime_checkable


@runtime_checkable
class FeedforwardMethod(TrackingMethod, Protocol):
    """A method that adds a voltage beside the loop (``commands == "feedforward_V"``).

    ``feedforward(desired_um)`` gives that voltage, V, for desired positions, µm.
    """

    def feedforward(self, desired_um: np.ndarray) -> np.ndarray: ...


@dataclasses.dataclass(frozen=True)
class MethodTags:
    """A method's declarations in one place (as scikit-learn's estimator tags).

    Attributes
    ----------
    name, display_name : str
        The registry's name and the one tables show.
    commands : str
        :data:`~piezotrack.plant.REFERENCE` or :data:`~piezotrack.plant.FEEDFORWARD`.
    needs_feedback : tuple of str or None
    fits_on : tuple of str
        Members of :data:`FIT_SOURCES`, in order of preference.
    tiny_params : mapping
        A configuration that fits in seconds.
    """

    name: str
    display_name: str
    commands: str
    needs_feedback: tuple[str, ...] | None
    fits_on: tuple[str, ...]
    tiny_params: Mapping[str, Any]

    @property
    def fits_per_trajectory(self) -> bool:
        """Whether ``fit`` learns one desired trajectory on the plant (:data:`TRIALS`): fitted per test."""
        return self.fits_on[0] == TRIALS


def tags(method: object) -> MethodTags:
    """The tags a method (or method class) declares; a missing or unknown one is a :class:`TypeError`."""
    cls = method if isinstance(method, type) else type(method)
    missing = [a for a in ("commands", "fits_on", "display_name") if not hasattr(cls, a)]
    if missing:
        raise TypeError(f"{cls.__name__} declares no {', '.join(missing)}: a tracking method must (see TrackingMethod)")
    fits_on = tuple(cls.fits_on)
    unknown = [f for f in fits_on if f not in FIT_SOURCES]
    if not fits_on or unknown:
        raise TypeError(f"{cls.__name__}.fits_on must name some of {', '.join(FIT_SOURCES)}, got {fits_on!r}")
    return MethodTags(
        name=getattr(cls, "name", cls.__name__),
        display_name=cls.display_name,
        commands=cls.commands,
        needs_feedback=getattr(cls, "needs_feedback", None),
        fits_on=fits_on,
        tiny_params=dict(getattr(cls, "tiny_params", {})),
    )


@dataclasses.dataclass(frozen=True)
class Trials:
    """What a trial-learning method (ILC) fits on: a plant it may run again and again, and one desired trajectory.

    Attributes
    ----------
    plant : Plant
        The plant every trial runs on.
    desired : Trajectory
        With a ``desired`` signal, µm, at the plant's rate.
    start : ndarray of shape (n,), optional
        The reference of the first trial, µm (default: the desired trajectory itself). A learned
        inverse's reference for ``desired`` (``ClosedLSTM.compensate``) starts the trials near
        where they converge.
    """

    plant: Plant
    desired: Trajectory
    start: np.ndarray | None = None


def check_supports(method: object, plant: object) -> None:
    """Raise :class:`UnsupportedPlantError` unless ``plant`` declares what ``method`` needs.

    A reference method needs ``"reference"`` among ``plant.inputs`` and a
    closed loop (``plant.feedback != "open"``); a feed-forward method needs
    ``"feedforward_V"``; either may name the feedback laws it needs
    (``needs_feedback``).
    """
    commands = getattr(method, "commands", REFERENCE)
    laws = getattr(method, "needs_feedback", None)
    inputs = getattr(plant, "inputs", None)
    feedback = getattr(plant, "feedback", None)
    missing = []
    if inputs is None or commands not in inputs:
        missing.append(f"the input {commands!r}")
    if laws is not None and feedback not in laws:
        missing.append(f"feedback {' or '.join(map(repr, laws))}")
    elif laws is None and commands == REFERENCE and feedback in (None, "open"):
        missing.append("a closed loop (feedback other than 'open')")
    if missing:
        what = "rewrites the reference of a closed loop" if commands == REFERENCE else "adds a feed-forward voltage"
        raise UnsupportedPlantError(
            f"{type(method).__name__} {what} and needs {' and '.join(missing)}; {describe_plant(plant)}. "
            + (
                "Use a plant that declares them"
                + (" (a RigPlant subclass sets accepts_feedforward = True)" if commands == FEEDFORWARD else "")
                + ", or a method of the other kind."
            )
        )


#: Tracking methods by name (filled by :func:`register`).
METHODS: dict[str, type] = {}

_T = TypeVar("_T", bound=type)


def register(name: str) -> Callable[[_T], _T]:
    """Class decorator adding a method to :data:`METHODS` under ``name``.

    The class gets ``name`` as a class attribute.
    """

    def add(cls: _T) -> _T:
        known = METHODS.get(name)
        same = known is not None and (known.__module__, known.__qualname__) == (cls.__module__, cls.__qualname__)
        if known is not None and not same:  # re-imports of the same class (doctest collection) are fine
            raise ValueError(f"a tracking method is already registered as {name!r}: {METHODS[name]}")
        cls.name = name
        METHODS[name] = cls
        return cls

    return add


def score(
    method: TrackingMethod,
    plant: Plant,
    desired: Trajectory,
    *,
    skip_s: float = 0.0,
    signal: str = "actual",
    **track_options: Any,
) -> tuple[Trajectory, TrackingErrors]:
    """Track ``desired`` on ``plant`` with a fitted ``method`` and measure the errors.

    Parameters
    ----------
    method : TrackingMethod
        Fitted.
    plant : Plant
    desired : Trajectory
        With a ``desired`` signal, µm.
    skip_s : float
        Start of the run left out of the figures, s.
    signal : str
        The recorded position scored, ``"actual"`` (measured) or ``"true"``.
    **track_options
        Passed to ``method.track`` (e.g. ``allow_extrapolation``).

    Returns
    -------
    (Trajectory, TrackingErrors)
        The run (with ``desired``) and its figures (:func:`piezotrack.analysis.metrics.tracking_errors`).
    """
    run = method.track(plant, desired, **track_options)
    if signal not in run:
        raise DataError(f"the run has no {signal!r} signal to score (it has {', '.join(sorted(run.signals))})")
    return run, tracking_errors(run["desired"], run[signal], dt=run.dt, skip_s=skip_s)


def check_fitted(method: object, *attributes: str) -> None:
    """Raise :class:`NotFittedError` unless ``method`` has all the learned ``attributes``."""
    missing = [a for a in attributes if not hasattr(method, a)]
    if missing:
        cls = type(method).__name__
        raise NotFittedError(f"this {cls} is not fitted yet (no {', '.join(missing)}); call fit(...) before track(...)")


def desired_signal(desired: Trajectory, plant: Plant) -> np.ndarray:
    """The ``desired`` signal of a trajectory, checked against the plant's rate; µm, (n,)."""
    if not isinstance(desired, Trajectory):
        raise DataError(f"desired must be a Trajectory with a 'desired' signal, got {type(desired).__name__}")
    if not np.isclose(desired.dt, plant.dt, rtol=1e-6):
        raise DataError(
            f"the desired trajectory is sampled at {desired.rate_hz:g} Hz but the plant runs at "
            f"{1 / plant.dt:g} Hz; resample it to the plant's rate"
        )
    yd = np.asarray(desired["desired"], dtype=float)
    if yd.size < 2 or not np.isfinite(yd).all():
        raise DataError("the desired signal must have at least 2 finite samples")
    return yd


def open_loop_plant(source: object) -> Plant | None:
    """``source`` in open loop with a voltage drive, for the methods that identify there; ``None`` if not a plant.

    A plant whose feedback is ``"open"`` is kept; one that can switch its feedback (a
    :class:`~piezotrack.plant.ReconfigurablePlant`, as the twin) is rebuilt with ``with_feedback("open")``.
    Raises :class:`UnsupportedPlantError` for a closed loop that cannot open, or an open loop without the
    ``"feedforward_V"`` input; a source that is no plant (recordings) gives ``None``.
    """
    if not isinstance(source, Plant):
        return None
    if source.feedback != "open":
        if not isinstance(source, ReconfigurablePlant):
            raise UnsupportedPlantError(
                "identifying in open loop needs a plant whose feedback is 'open', or one that can switch its "
                f"feedback (with_feedback, as the twin); {describe_plant(source)}"
            )
        source = source.with_feedback("open")
    if FEEDFORWARD not in source.inputs:
        raise UnsupportedPlantError(
            f"identifying in open loop needs a voltage drive ({FEEDFORWARD!r}); {describe_plant(source)}"
        )
    return source


def with_drive_voltage(run: Trajectory) -> Trajectory:
    """An open-loop run a method made itself, with its ``voltage`` signal: the twin records its amplifier's
    output; a rig run in open loop has only the drive it was given (``feedforward``), which is then its
    voltage. Not for a user's recording, whose ``feedforward`` may sit beside a closed loop."""
    if "voltage" in run or "feedforward" not in run:
        return run
    return run.with_signals(voltage=run["feedforward"])


def play_feedforward(
    method: object, plant: Plant, desired: Trajectory, voltage: Callable[[np.ndarray], np.ndarray]
) -> Trajectory:
    """Play ``desired`` as the reference of ``plant`` with ``voltage(yd)`` (V, (n,)) beside it.

    The feed-forward methods' ``track``: :func:`check_supports`, the desired signal checked
    (:func:`desired_signal`), the run, and the recording with ``desired`` added.
    """
    check_supports(method, plant)
    yd = desired_signal(desired, plant)
    run = plant.run(yd, feedforward_V=voltage(yd))
    return run.with_signals(desired=yd)


def display_name(name: str) -> str:
    """The name tables show for a registered method's name (``"open_lstm"`` -> ``"Open-LSTM"``); else ``name``."""
    cls = METHODS.get(name)
    return cls.display_name if cls is not None else name


def fit_method(
    method: Any,
    *,
    plant: Plant | None = None,
    recordings: Sequence[Trajectory] | None = None,
    desired: Trajectory | None = None,
    start: np.ndarray | None = None,
    progress: bool = False,
) -> Any:
    """Fit ``method`` on what it declares it fits on (``fits_on``), from what is given; returns the method.

    The first of the method's declared sources that is given is used:
    ``nothing`` (PID), ``recordings``, ``plant`` (it records what it needs itself)
    or ``trials`` (``plant`` and ``desired`` together, :class:`Trials`, with ``start``, the
    first trial's reference, when given). A method with
    a ``stroke_um`` parameter left unset and fitted on recordings gets the plant's
    declared stroke when a plant is given (as ``piezotrack train --plant`` does).

    Raises
    ------
    UnsupportedPlantError
        When none of its sources is given; the message says what it fits on.
    """
    declared = tags(method)
    for source in declared.fits_on:
        if source == NOTHING:
            return method.fit(None, progress=progress)
        if source == RECORDINGS and recordings is not None:
            recordings = list(recordings)
            if plant is not None and "stroke_um" in method.get_params() and method.stroke_um is None:
                from piezotrack.learn.defaults import default_stroke

                method.set_params(
                    stroke_um=default_stroke([r["reference"] for r in recordings], within=plant.limits.stroke_um)
                )
            return method.fit(recordings, progress=progress)
        if source == PLANT and plant is not None:
            return method.fit(plant, progress=progress)
        if source == TRIALS and plant is not None and desired is not None:
            return method.fit(Trials(plant, desired, start), progress=progress)
    wants = {NOTHING: "nothing", RECORDINGS: "recordings=", PLANT: "plant=", TRIALS: "plant= and desired="}
    raise UnsupportedPlantError(
        f"{declared.name} ({type(method).__name__}) fits on {' or '.join(declared.fits_on)}: give "
        + " or ".join(wants[s] for s in declared.fits_on)
    )
