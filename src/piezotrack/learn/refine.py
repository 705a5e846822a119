"""Refining a closed-loop inverse with its own runs (data aggregation).

A model trained on random excitation is used where the desired trajectories are, and the
references it then sends are not the ones it was trained on. Each round of :func:`refine`
plays new random desired trajectories (the excitation ``piezotrack excite`` makes on the
plant's envelope) through the current model on the plant, records what the loop did with
the references the model sent — new pairs of actual position and reference, near where the
model works — adds them to the data and retrains the same network on all of it. The round's
model is scored on test trajectories (the paper's sines on the plant's envelope by default),
so what each round gains is measured, not assumed.

The plant may be the twin or a rig (any :class:`~piezotrack.plant.Plant`);
``piezotrack refine`` runs it from the command line.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence

import numpy as np

from piezotrack.analysis.metrics import tracking_errors
from piezotrack.envelope import Envelope, Scenario
from piezotrack.errors import ConfigError
from piezotrack.learn.closed_lstm import ClosedLSTM
from piezotrack.learn.training import TrainConfig
from piezotrack.plant import Plant, inside_plant_limits
from piezotrack.trajectories.excitation import plant_references, record_batches
from piezotrack.trajectory import Trajectory

__all__ = ["RefineRound", "default_tests", "model_train_config", "pi_loop_erms", "refine", "refine_table"]

#: The paper's sine frequencies, rad/s, the default test of every round.
TEST_OMEGAS = (5.0, 15.0, 30.0, 50.0)


@dataclasses.dataclass(frozen=True)
class RefineRound:
    """One round: its model's measured (and, where the plant has one, true) erms per test, µm.

    Attributes
    ----------
    round : int
        0 is the model given; round r was trained after r rounds of new runs.
    recordings : int
        Recordings the round's model was trained on (0 for round 0: not known).
    measured_um, true_um : dict of str to float
        Erms per test trajectory (``true_um`` empty when the plant reports no true position).
    train_s : float
        The round's training time, s.
    """

    round: int
    recordings: int
    measured_um: dict[str, float]
    true_um: dict[str, float]
    train_s: float


def default_tests(plant: Plant, periods: int = 3) -> list[Scenario]:
    """The paper's sines on ``plant``'s declared envelope (the first period left out of each score)."""
    envelope = Envelope.from_plant(plant)
    return [Scenario.paper_sine(envelope, w, rate_hz=1 / plant.dt, periods=periods) for w in TEST_OMEGAS]


def _score(model: ClosedLSTM, plant: Plant, tests: Sequence[Scenario], seed: int) -> tuple[dict, dict]:
    measured, true = {}, {}
    for test in tests:
        plant.reset(seed=seed)
        run = model.track(plant, test.desired, allow_extrapolation=True)
        end = test.desired.n - int(round(test.tail_s / test.desired.dt))
        yd = test.desired["desired"][:end]
        measured[test.name] = tracking_errors(yd, run["actual"][:end], dt=run.dt, skip_s=test.skip_s).erms_um
        if "true" in run:
            true[test.name] = tracking_errors(yd, run["true"][:end], dt=run.dt, skip_s=test.skip_s).erms_um
    return measured, true


def model_train_config(model: ClosedLSTM, seed: int) -> TrainConfig:
    """The training settings stored in ``model``'s file (the defaults where it has none), with ``seed``."""
    stored = dict(model.model_.meta.get("train") or {})
    return dataclasses.replace(TrainConfig(**stored), seed=seed)


def pi_loop_erms(plant: Plant, tests: Sequence[Scenario], seed: int) -> dict[str, float]:
    """The loop alone on ``tests`` (the desired trajectory as its reference): measured erms per test, µm."""
    out = {}
    for test in tests:
        plant.reset(seed=seed)
        run = plant.run(test.desired["desired"])
        end = test.desired.n - int(round(test.tail_s / test.desired.dt))
        yd = test.desired["desired"][:end]
        out[test.name] = tracking_errors(yd, run["actual"][:end], dt=run.dt, skip_s=test.skip_s).erms_um
    return out


def _new_runs(model: ClosedLSTM, plant: Plant, count: int, duration_s: float, seed: int, r: int) -> list[Trajectory]:
    """``count`` random desired trajectories played through ``model`` on ``plant``: (reference, actual) pairs."""
    refs_seed, noise_seed = np.random.SeedSequence([seed, r]).spawn(2)
    desired = plant_references(count, duration_s, 1 / plant.dt, plant.limits, seed=refs_seed)
    references = []
    for yd in desired:
        sent = model.compensate(Trajectory(plant.dt, {"desired": yd}), allow_extrapolation=True)["reference"]
        references.append(inside_plant_limits(sent, plant, what="the refining reference"))
    plant.reset(seed=int(noise_seed.generate_state(1)[0]))
    return record_batches(plant, references, names=f"refine{r}-")


def _retrained(model: ClosedLSTM, train: TrainConfig) -> ClosedLSTM:
    """A new estimator with ``model``'s network, features, filter and stroke, to train on more data."""
    fitted = model.model_
    params = {**model.get_params(), "features": fitted.spec, "train": train, "stroke_um": tuple(fitted.stroke_um)}
    return ClosedLSTM(**params)


def refine(
    model: ClosedLSTM,
    plant: Plant,
    recordings: Sequence[Trajectory],
    *,
    rounds: int = 2,
    count: int = 8,
    duration_s: float = 4.0,
    seed: int = 0,
    train: TrainConfig | None = None,
    tests: Sequence[Scenario] | None = None,
    progress: bool = False,
) -> tuple[ClosedLSTM, list[RefineRound]]:
    """Refine a fitted closed-loop model on ``plant`` for ``rounds`` rounds (see the module notes).

    Parameters
    ----------
    model : ClosedLSTM
        Fitted (e.g. ``ClosedLSTM.from_model(load_model(path))``).
    plant : Plant
        The closed loop the model compensates.
    recordings : sequence of Trajectory
        The data the model was trained on (``reference`` and ``actual``); each round trains on
        these and every round's new runs.
    rounds, count, duration_s : int, int, float
        Rounds, new desired trajectories per round and their length, s.
    seed : int
        Seeds the new trajectories, the plant's noise and the training.
    train : TrainConfig, optional
        Training settings (default: the model's own, from its file, with ``seed``).
    tests : sequence of Scenario, optional
        What each round is scored on (default :func:`default_tests`).

    Returns
    -------
    (ClosedLSTM, list of RefineRound)
        The last round's model and every round's figures, round 0 (the model given) first.
    """
    if int(rounds) != rounds or rounds < 1 or int(count) != count or count < 1:
        raise ConfigError(f"rounds and count must be whole numbers >= 1, got {rounds!r} and {count!r}")
    if train is None:
        train = model_train_config(model, seed)
    tests = list(default_tests(plant) if tests is None else tests)
    data = list(recordings)
    measured, true = _score(model, plant, tests, seed)
    history = [RefineRound(0, 0, measured, true, 0.0)]
    for r in range(1, int(rounds) + 1):
        data += _new_runs(model, plant, int(count), duration_s, seed, r)
        start = time.perf_counter()
        model = _retrained(model, train).fit(data, progress=progress)
        seconds = time.perf_counter() - start
        measured, true = _score(model, plant, tests, seed)
        history.append(RefineRound(r, len(data), measured, true, seconds))
    return model, history


def refine_table(history: Sequence[RefineRound], noise_rms_um: float | None = None) -> str:
    """The rounds as a Markdown table: measured (and true) erms per test, µm, and the training time."""
    names = list(history[0].measured_um)
    has_true = bool(history[0].true_um)
    head = ["round", "recordings"] + [f"{n} measured" for n in names]
    head += [f"{n} true" for n in names] if has_true else []
    head += ["train s"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for h in history:
        cells = [str(h.round), str(h.recordings) if h.recordings else "(given)"]
        cells += [f"{h.measured_um[n]:.4f}" for n in names]
        cells += [f"{h.true_um[n]:.4f}" for n in names] if has_true else []
        cells += [f"{h.train_s:.0f}" if h.round else ""]
        lines.append("| " + " | ".join(cells) + " |")
    if noise_rms_um:
        lines.append("")
        lines.append(f"sensor noise {noise_rms_um:g} µm rms: the floor of a measured erms")
    return "\n".join(lines)
