"""A repetitive task started from the model: ILC's trials from the learned inverse's reference, and from scratch.

Usage: python benchmarks/ilc_from_model.py [--seeds 0,1,2] [--trials 8] [--quick] [--workdir DIR]

For each seed s, the CLI default flow on the reference twin (``piezotrack excite --seed s``,
``piezotrack train --seed s``); then, on each of the paper's sines 30 + 30 sin(w t) µm (three
periods), the standard ILC (:class:`piezotrack.baselines.ILC`, its defaults) runs ``--trials``
trials twice on the same twin (noise seed 0): from the desired trajectory as its first
reference (plain ILC), and from the model's compensated reference
(``Trials(start=...)``). Each run's converged error is its last trial's measured erms; the
table gives the first trial that comes within 1.2x of it, for both, and the errors of the
first and the last trial (mean, min and max over the seeds).

``--quick`` only checks that the script works (4 recordings, 1 epoch, one seed, 3 trials):
its figures mean nothing. The full run trains 3 models (minutes each): run it on an idle machine.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
from _records import recorded
from default_flow import excite_and_train

from piezotrack.baselines import ILC
from piezotrack.experiments import stages
from piezotrack.experiments.paper import SINE_OMEGAS_RAD_S
from piezotrack.learn.closed_lstm import ClosedLSTM
from piezotrack.learn.model_file import load_model
from piezotrack.methods import fit_method
from piezotrack.twin import TwinPlant

QUICK_EXCITE = ("--count", "4", "--duration", "1.0")
QUICK_TRAIN = ("--epochs", "1")
#: Within this factor of its own converged (last-trial) error, a run counts as converged.
WITHIN = 1.2


def trials_to_converge(history: np.ndarray) -> int:
    """The first trial (1-based) whose erms is within :data:`WITHIN` of the last trial's."""
    return int(np.argmax(history <= WITHIN * history[-1])) + 1


def histories(model_path: Path, trials: int) -> dict[float, dict[str, np.ndarray]]:
    """Per sine: the measured erms per trial, µm, of plain ILC and of ILC started from the model."""
    estimator = ClosedLSTM.from_model(load_model(model_path))
    plant = TwinPlant()
    out = {}
    for w in SINE_OMEGAS_RAD_S:
        desired = stages.sine_desired(w, 1 / plant.dt, 3)
        start = estimator.compensate(desired, allow_extrapolation=True)["reference"]
        runs = {}
        for label, first in (("plain", None), ("from the model", start)):
            plant.reset(seed=0)
            runs[label] = fit_method(ILC(trials=trials), plant=plant, desired=desired, start=first).history_
        out[w] = runs
    return out


def spread(values: list[float], fmt: str = ".4f") -> str:
    return f"{np.mean(values):{fmt}} ({min(values):{fmt}}-{max(values):{fmt}})"


@recorded
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="0,1,2", help="comma-separated seeds (default 0,1,2)")
    parser.add_argument("--trials", type=int, default=8, help="ILC trials per run (default 8)")
    parser.add_argument("--quick", action="store_true", help="a check that the script runs (figures mean nothing)")
    parser.add_argument("--workdir", type=Path, help="keep the recordings and models here (reused when present)")
    args = parser.parse_args()
    seeds = [0] if args.quick else [int(s) for s in args.seeds.split(",")]
    trials = 3 if args.quick else args.trials
    with tempfile.TemporaryDirectory() as tmp:
        work = args.workdir or Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        runs = []
        for seed in seeds:
            model, _ = excite_and_train(
                work,
                seed,
                excite=QUICK_EXCITE if args.quick else (),
                train=QUICK_TRAIN if args.quick else (),
                reuse=args.workdir is not None,
            )
            runs.append(histories(model, trials))
    print(f"reference twin, ILC {trials} trials, seeds {','.join(map(str, seeds))}; measured erms in µm and")
    print(f"trials to within {WITHIN:g}x of the run's own last trial, mean (min-max) over the seeds")
    print()
    print("| sine | start | trials to converge | first trial erms | last trial erms |")
    print("|---|---|---|---|---|")
    worst = 0
    for w in SINE_OMEGAS_RAD_S:
        for label in ("plain", "from the model"):
            h = [r[w][label] for r in runs]
            n = [trials_to_converge(x) for x in h]
            if label != "plain":
                worst = max(worst, *n)
            print(
                f"| {w:g} rad/s | {label} | {spread(n, '.1f')} | {spread([x[0] for x in h])} | "
                f"{spread([x[-1] for x in h])} |"
            )
    print()
    print(f"most trials to converge when started from the model: {worst} (issue 26's bound: 2)")


if __name__ == "__main__":
    main()
