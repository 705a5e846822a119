"""Slow-state inputs for Closed-LSTM, measured before any is built into the feature set.

Usage: python benchmarks/slow_state_inputs.py [--seeds 0,1,2] [--variants default,play,low-pass]
       [--plants reference,short_stroke] [--workdir DIR [--reuse]]

Creep (the reference twin's time constants are 0.1 s and 3 s) and hysteresis remember more
than the network's 8 ms window and 0.4 s training chunks show. This script appends slow-state
channels to every feature vector, in this process only (it patches
``piezotrack.learn.features.window_features`` where training and compensation call it, and
the input count), then runs the CLI default flow of ``benchmarks/seed_spread.py`` (``excite``,
``train``, the paper's sines compensated on the default twin, noise seed 0; four periods, the
first skipped) for each variant and seed; with ``--plants``, on each preset named (``excite`` and
``train`` with ``--plant NAME``, the sines scaled to its stroke, ``benchmarks/stage_reach.py``'s
tests), where a fine-sensor stage's figure is its measured erms as a multiple of its sensor noise:

* ``default``: no patch, the shipped features;
* ``play``: the states of five play operators run over the model-rate positions, thresholds
  1, 3, 6, 12 and 24 µm, each as ``p - y`` (the hysteresis memory of the last turning points);
* ``low-pass``: the positions low-passed at the creep's time constants, 0.1 s and 3 s, each as
  ``lp - y`` (the creep's slow states).

Each operator or filter starts at the trajectory's first position, as the twin starts at rest.
Printed, per plant: the true-position erms (µm) of each sine per variant and seed on the reference
twin, the measured erms over the sensor noise on the others, then each variant's mean and worst
over the seeds, and the training time. ``--reuse --workdir DIR`` scores the models an earlier run
left in DIR and trains only the missing ones (``default_flow.train_once``). ``--quick``: two
tiny recordings, one epoch: a check that the script runs (its figures mean nothing). The models
are not usable outside this script (their input count is the patched one).
"""

from __future__ import annotations

import argparse
import contextlib
from collections.abc import Iterator
from pathlib import Path

import numpy as np
from _records import recorded
from default_flow import QUICK_EXCITE, QUICK_TRAIN, cli, train_once, workdir_or_scratch
from scipy import signal
from seed_spread import score, tests

import piezotrack.learn.features as features
import piezotrack.learn.model as model
import piezotrack.learn.training as training
from piezotrack.baselines.prandtl_ishlinskii import play
from piezotrack.experiments.paper import SINE_OMEGAS_RAD_S
from piezotrack.experiments.stages import TAIL_S
from piezotrack.experiments.stages import score as score_on
from piezotrack.learn.closed_lstm import ClosedLSTM
from piezotrack.learn.model_file import load_model
from piezotrack.twin import TwinPlant, presets

#: Play-operator thresholds, µm.
PLAY_THRESHOLDS_UM = (1.0, 3.0, 6.0, 12.0, 24.0)
#: Low-pass time constants, s: the reference twin's creep.
LOW_PASS_TAUS_S = (0.1, 3.0)
VARIANTS = ("default", "play", "low-pass")


def play_states(y: np.ndarray, thresholds: tuple[float, ...]) -> np.ndarray:
    """``p_i - y`` of play operators of the given thresholds run over ``y`` (B, T) from ``y[:, 0]``: (B, T, len).

    The Prandtl-Ishlinskii baseline's :func:`~piezotrack.baselines.prandtl_ishlinskii.play` (which
    starts from 0), shifted by the first position: a play operator moves with its input.
    """
    return np.stack([play(row - row[0], thresholds) + row[0] for row in y]) - y[..., None]


def low_pass_states(y: np.ndarray, taus_s: tuple[float, ...], dt: float) -> np.ndarray:
    """``lp_i - y`` of first-order low-passes ``s_k = a s_(k-1) + (1 - a) y_k`` from ``y[:, 0]`` (B, T): (B, T, len)."""
    out = []
    for tau in taus_s:
        a = np.exp(-dt / tau)
        out.append(signal.lfilter([1 - a], [1, -a], y, axis=-1, zi=a * y[:, :1])[0])
    return np.stack(out, axis=-1) - y[..., None]


@contextlib.contextmanager
def slow_inputs(variant: str) -> Iterator[None]:
    """Append the variant's slow-state channels to every feature vector while inside."""
    if variant == "default":
        yield
        return
    width = len(PLAY_THRESHOLDS_UM) if variant == "play" else len(LOW_PASS_TAUS_S)
    shipped, n_inputs = features.window_features, features.FeatureSpec.n_inputs

    def with_slow(y_m, spec, dt_m):
        y = np.asarray(y_m, dtype=float)
        flat = y.reshape(-1, y.shape[-1])
        if variant == "play":
            extra = play_states(flat, PLAY_THRESHOLDS_UM)
        else:
            extra = low_pass_states(flat, LOW_PASS_TAUS_S, dt_m)
        return np.concatenate([shipped(y_m, spec, dt_m), extra.reshape(y.shape + (width,))], axis=-1)

    modules = (features, model, training)
    for m in modules:
        m.window_features = with_slow
    features.FeatureSpec.n_inputs = property(lambda spec: spec.window * spec.channels + width)
    try:
        yield
    finally:
        for m in modules:
            m.window_features = shipped
        features.FeatureSpec.n_inputs = n_inputs


def noise_multiples(path: Path, plant_name: str, *, allow_extrapolation: bool = False) -> list[float]:
    """Measured erms over the sensor noise of the paper's sines scaled to a preset, tracked with a model."""
    config = presets.load(plant_name)
    estimator = ClosedLSTM.from_model(load_model(path))
    out = []
    for w in SINE_OMEGAS_RAD_S:
        desired = presets.scaled_sine(config, w, periods=4, tail_s=TAIL_S)
        plant = TwinPlant(config)
        plant.reset(seed=0)
        found = score_on(estimator, plant, desired, skip_s=2 * np.pi / w, allow_extrapolation=allow_extrapolation)
        out.append(found.errors.erms_um / config.sensor.noise_rms_um)
    return out


@recorded
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", default="0,1,2", help="comma-separated seeds (default 0,1,2)")
    parser.add_argument("--variants", default=",".join(VARIANTS), help=f"comma-separated, of {', '.join(VARIANTS)}")
    parser.add_argument("--plants", default="reference", help="comma-separated presets (default reference)")
    parser.add_argument("--workdir", type=Path, default=None, help="keep the data and models here")
    parser.add_argument("--reuse", action="store_true", help="with --workdir: keep the models an earlier run left")
    parser.add_argument("--quick", action="store_true", help="tiny sizes: checks the script, figures mean nothing")
    args = parser.parse_args()
    seeds = [int(s) for s in args.seeds.split(",") if s.strip()]
    variants = [v.strip() for v in args.variants.split(",") if v.strip()]
    plants = [p.strip() for p in args.plants.split(",") if p.strip()]
    unknown = sorted(set(variants) - set(VARIANTS))
    if unknown:
        parser.error(f"unknown variants {', '.join(unknown)}; choose from {', '.join(VARIANTS)}")
    if args.reuse and args.workdir is None:
        parser.error("--reuse needs --workdir (the folder of the earlier run)")
    excite, quick = (QUICK_EXCITE, QUICK_TRAIN) if args.quick else ((), ())
    cases = [c for c in tests(2 if args.quick else 4) if c[0].startswith("sine")]
    workdir, _scratch = workdir_or_scratch(args.workdir, "slow-state-")
    made: set[Path] = set()  # the data files this run recorded
    for plant in plants:
        # the reference twin's files keep the names of the runs before --plants
        prefix, on = ("", ()) if plant == "reference" else (f"{plant}-", ("--plant", plant))
        figures: dict[str, dict[int, list[float]]] = {v: {} for v in variants}
        seconds: dict[str, list[float]] = {v: [] for v in variants}
        for seed in seeds:
            data = workdir / f"{prefix}train-{seed}.csv"
            for variant in variants:
                path = workdir / f"{prefix}{variant}-{seed}.ptk"

                def train(data=data, path=path, seed=seed, on=on) -> None:
                    if data not in made and not (args.reuse and data.is_file()):
                        cli("excite", "--out", str(data), "--seed", str(seed), *on, *excite)
                    made.add(data)
                    # --keep-learned: the network is measured, not a simple inverse that may replace it
                    cli("train", "--data", str(data), "--out", str(path), "--seed", str(seed), "--no-progress",
                        "--keep-learned", *on, *quick)  # fmt: skip

                with slow_inputs(variant):
                    seconds[variant].append(train_once(path, train, reuse=args.reuse))
                    if plant == "reference":
                        result = score(path, cases, allow_extrapolation=args.quick)
                        figures[variant][seed] = [result[c[0]]["true"]["erms_um"] for c in cases]
                    else:
                        figures[variant][seed] = noise_multiples(path, plant, allow_extrapolation=args.quick)
                shown = ", ".join(f"{v:.4f}" for v in figures[variant][seed])
                print(f"{plant}, seed {seed}, {variant}: {shown}", flush=True)
        what = "true-position erms (µm)" if plant == "reference" else "measured erms over the sensor noise"
        names = [f"sine {w:g} rad/s" for w in SINE_OMEGAS_RAD_S]
        print(f"\n{plant}: {what} of the paper's sines, default flow with slow-state inputs; seeds {seeds}\n")
        print(f"| inputs | seed | {' | '.join(names)} | train s |")
        print("|---|---|" + "---|" * len(names) + "---|")
        for variant in variants:
            for i, seed in enumerate(seeds):
                cells = " | ".join(f"{v:.4f}" for v in figures[variant][seed])
                print(f"| {variant} | {seed} | {cells} | {seconds[variant][i]:.0f} |")
            table = np.array([figures[variant][s] for s in seeds])
            mean, worst = (" | ".join(f"{v:.4f}" for v in row) for row in (table.mean(0), table.max(0)))
            print(f"| {variant} | mean | {mean} | {np.mean(seconds[variant]):.0f} |")
            print(f"| {variant} | worst | {worst} | {max(seconds[variant]):.0f} |")


if __name__ == "__main__":
    main()
