"""The CLI's default flow in this process, for the benchmarks: excite, train, compensate, simulate.

``piezotrack excite`` and ``piezotrack train`` run through the CLI's own
``main`` (same defaults, same files); compensating and simulating use the
library exactly as ``piezotrack compensate`` and ``piezotrack simulate``
(default twin, noise seed 0) do, without writing the runs to files.
"""

from __future__ import annotations

import contextlib
import io
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from piezotrack.cli import main as cli_main
from piezotrack.learn.closed_lstm import ClosedLSTM
from piezotrack.learn.defaults import DEFAULT_EPOCHS, DEFAULT_INTERPOLATION, DEFAULT_LR, DEFAULT_SEQ_LEN
from piezotrack.learn.features import FeatureSpec, Timing
from piezotrack.learn.model_file import load_model
from piezotrack.learn.training import TrainConfig
from piezotrack.trajectories.excitation import plant_references, record_batches
from piezotrack.trajectory import Trajectory
from piezotrack.twin import TwinPlant


def cli(*argv: str) -> str:
    """Run ``piezotrack ARGV`` in this process; its standard output, or SystemExit with its error."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli_main(list(argv))
    if code:
        raise SystemExit(f"piezotrack {' '.join(argv)} failed ({code}): {err.getvalue().strip()}")
    return out.getvalue()


def excite_and_train(
    workdir: Path, seed: int, *, excite: tuple[str, ...] = (), train: tuple[str, ...] = (), reuse: bool = False
) -> tuple[Path, float]:
    """``excite --out train.csv --seed S``, then ``train --data train.csv --out model.ptk --seed S``.

    Returns the model path and the training command's wall time, s (with ``reuse``, a model
    an earlier run left in ``workdir`` is kept, with the time :func:`train_once` wrote beside
    it, or NaN).
    """
    data, model = workdir / f"train-{seed}.csv", workdir / f"model-{seed}.ptk"
    if not (reuse and model.is_file()):
        cli("excite", "--out", str(data), "--seed", str(seed), *excite)

    def run() -> None:
        cli("train", "--data", str(data), "--out", str(model), "--seed", str(seed), "--no-progress", *train)

    return model, train_once(model, run, reuse=reuse)


#: ``--quick``'s excite and train flags: two tiny recordings, one epoch (a check that a script runs).
QUICK_EXCITE = ("--count", "2", "--duration", "2")
QUICK_TRAIN = ("--epochs", "1")


def workdir_or_scratch(workdir: Path | None, prefix: str) -> tuple[Path, tempfile.TemporaryDirectory | None]:
    """``workdir`` (made if missing), or a temporary folder; the second item keeps the latter alive."""
    scratch = None if workdir else tempfile.TemporaryDirectory(prefix=prefix)
    folder = workdir or Path(scratch.name)
    folder.mkdir(parents=True, exist_ok=True)
    return folder, scratch


def train_once(model: Path, train: Callable[[], object], *, reuse: bool = False) -> float:
    """Call ``train`` (which writes ``model``) unless ``reuse`` finds ``model`` already there; its wall time, s.

    Each training's time is written beside its model (``MODEL.seconds``), and a reused
    model's is read from there (NaN where an earlier run wrote none), so that a later
    run can add variants to a workdir and still report every training's time.
    """
    timing = model.with_name(model.name + ".seconds")
    if reuse and model.is_file():
        return float(timing.read_text()) if timing.is_file() else float("nan")
    start = time.perf_counter()
    train()
    seconds = time.perf_counter() - start
    timing.write_text(f"{seconds:.1f}\n")
    return seconds


def track(model_path: Path, desired: np.ndarray, dt: float, *, noise_seed: int = 0) -> Trajectory:
    """Compensate ``desired`` with the model file and run the reference on the default twin."""
    estimator = ClosedLSTM.from_model(load_model(model_path))
    reference = estimator.compensate(Trajectory(dt, {"desired": desired}))["reference"]
    plant = TwinPlant()
    plant.reset(seed=noise_seed)
    return plant.run(reference).with_signals(desired=desired)


def recordings(count: int, duration_s: float, seed: int = 0, plant: TwinPlant | None = None) -> list[Trajectory]:
    """Closed-loop recordings of ``count`` references as ``piezotrack excite`` makes them (not via files),
    on ``plant`` (default: the reference twin; its noise is reseeded from ``seed``)."""
    plant = TwinPlant() if plant is None else plant
    refs_seed, noise_seed = np.random.SeedSequence(seed).spawn(2)
    refs = plant_references(count, duration_s, 1 / plant.dt, plant.limits, seed=refs_seed)  # excite's
    plant.reset(seed=int(noise_seed.generate_state(1)[0]))
    return record_batches(plant, refs)  # eight at a time, as excite plays them


def cli_estimator(
    recs: list[Trajectory], *, seed: int = 0, epochs: int = DEFAULT_EPOCHS, threads: int | None = None
) -> ClosedLSTM:
    """The estimator ``piezotrack train`` builds with its defaults (and these three settings)."""
    lo = min(float(r["reference"].min()) for r in recs)
    hi = max(float(r["reference"].max()) for r in recs)
    return ClosedLSTM(
        network="lstm",
        features=FeatureSpec("pos+vel", target="correction", interpolation=DEFAULT_INTERPOLATION),
        timing=Timing(model_rate_hz=None, past_ms=8.0, future_ms=8.0, filter_fraction=0.25),
        train=TrainConfig(
            epochs=epochs, seq_len=DEFAULT_SEQ_LEN, lr=DEFAULT_LR, seed=seed, device="cpu", threads=threads
        ),
        stroke_um=(lo - 0.1 * (hi - lo), hi + 0.1 * (hi - lo)),
    )
