"""``tune`` on a preset's recordings, against the defaults, on tracking tests the search never saw.

Usage: python benchmarks/tune_preset.py [--plant NAME] [--trials N] [--count N] [--duration S]
                                        [--seed N] [--num-cpus N] [--score tracking|modelling] [--out DIR]
                                        [--quick]

1. Records ``--count`` closed-loop excitations of ``--duration`` s on the preset, as
   ``piezotrack excite --plant NAME`` makes them (its position range, speed and the plant's
   limits), and two more from another seed as the validation recordings the search scores on.
2. Runs :func:`piezotrack.sweep.tune.tune` on Ray (``--num-cpus``, a local instance) for
   ``--trials`` trials; trial 0 is ``piezotrack train``'s defaults. The search space
   (:data:`BENCH_SPACE`) is the default one less its costliest corners (2 kHz models, three
   layers), with 40, 80 or 160 epochs, so that a trial takes minutes on a 2-core machine.
   ``--score tracking`` (the default) scores each trial by tracking the validation
   references on the preset (``tune --plant``); ``--score modelling`` by the validation
   modelling error (``tune`` without a plant).
3. Tracks, with the tuned model and with trial 0's (the defaults), tests none of the above
   used: the paper's four sines scaled to the preset's stroke (four periods, the first not
   scored) and a multisine 0.5-10 Hz over the working range; plain PI beside them.

Prints the trials, then the erms (measured output and true position, µm) of the three on
each test; writes DIR/tune_preset.json. The models stay in DIR (tuned.ptk,
tuned.defaults.ptk) with the trials table (tuned.ptk.trials.csv).

``--quick``: one trial (the defaults) of an 8-unit, one-layer network trained one epoch on two
1 s recordings, and two periods of each sine: a check that the script runs (its numbers mean
nothing).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import time
from pathlib import Path

import numpy as np
from _records import recorded, table
from default_flow import recordings

from piezotrack.experiments.paper import SINE_OMEGAS_RAD_S
from piezotrack.experiments.stages import TAIL_S, score
from piezotrack.learn.closed_lstm import ClosedLSTM
from piezotrack.learn.model_file import load_model
from piezotrack.sweep.tune import TuneSpace, tune
from piezotrack.trajectories import families
from piezotrack.trajectory import Trajectory
from piezotrack.twin import TwinPlant, presets

#: The default search space less 2 kHz models and three layers (a trial then fits in minutes on 2
#: cores); its epochs 40, 80 and 160.
BENCH_SPACE = TuneSpace(
    past_ms=(4.0, 8.0, 12.0),
    future_ms=(4.0, 8.0, 12.0),
    model_rate_hz=(500.0, 1000.0),
    hidden=(32, 64, 96),
    layers=(1, 2),
    epochs=(40, 80, 160),
    lr_range=(1e-3, 1e-2),
)
#: ``--quick``'s search space and trial 0 (the defaults but a tiny network, one epoch).
QUICK_DEFAULTS = {"hidden": 8, "layers": 1, "epochs": 1}
QUICK_SPACE = dataclasses.replace(BENCH_SPACE, **{k: (v,) for k, v in QUICK_DEFAULTS.items()})
#: Seeds of the validation recordings and of the multisine's phases: apart from the training's.
VALIDATION_SEED, TEST_SEED = 1_000, 2_000


def tests(config, periods: int = 4, multisine_s: float = 3.0) -> list[tuple[str, Trajectory, float]]:
    """(name, desired, skip s) of the held-out tracking tests on ``config``'s stroke (sines of ``periods``
    periods, a ``multisine_s`` multisine)."""
    out = []
    for w in SINE_OMEGAS_RAD_S:
        desired = presets.scaled_sine(config, w, periods=periods, tail_s=TAIL_S)
        out.append((f"sine {w:g} rad/s", desired, 2 * np.pi / w))
    lo, hi = presets.working_range(config)
    rate = config.sampling.rate_hz
    x = families.multisine(
        multisine_s + TAIL_S,
        rate,
        frequencies_hz=(0.5, 1.0, 2.0, 5.0, 10.0),
        offset_um=(lo + hi) / 2,
        amplitude_um=(hi - lo) / 2 * 0.9,
        seed=TEST_SEED,
    )
    out.append(("multisine 0.5-10 Hz", Trajectory(1 / rate, {"desired": x}, name="multisine"), 0.5))
    return out


@recorded
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--plant", default="short_stroke", help="preset name or plant TOML (default short_stroke)")
    parser.add_argument("--trials", type=int, default=8, help="trials in all, trial 0 the defaults (default 8)")
    parser.add_argument("--count", type=int, default=24, help="training recordings (default 24)")
    parser.add_argument("--duration", type=float, default=3.0, help="each, s (default 3)")
    parser.add_argument("--seed", type=int, default=0, help="seeds the data, the sampler and every training")
    parser.add_argument("--num-cpus", type=int, default=2, help="CPUs of the local Ray instance (default 2)")
    parser.add_argument(
        "--score",
        choices=("tracking", "modelling"),
        default="tracking",
        help="what the search minimises on the validation recordings (default tracking)",
    )
    parser.add_argument("--out", default="tune_preset_out", help="folder for the models and the JSON")
    parser.add_argument("--quick", action="store_true", help="one tiny trial: checks that the script runs")
    args = parser.parse_args()
    if args.quick:
        args.trials, args.count, args.duration = 1, 2, 1.0
    logging.basicConfig(level=logging.WARNING)
    start = time.perf_counter()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    config = presets.load(args.plant)
    plant = TwinPlant(config)
    train = recordings(args.count, args.duration, args.seed, plant)
    validation = recordings(2, args.duration, VALIDATION_SEED + args.seed, plant)
    result = tune(
        train,
        validation,
        out / "tuned.ptk",
        trials=args.trials,
        space=QUICK_SPACE if args.quick else BENCH_SPACE,
        defaults=QUICK_DEFAULTS if args.quick else None,
        seed=args.seed,
        num_cpus=args.num_cpus,
        plant=config if args.score == "tracking" else None,
    )
    print(
        f"{args.plant}: {len(train)} x {args.duration:g} s training, 2 validation recordings, scored by "
        f"{result.scored_by}; {len(result.rows)} trials ({time.perf_counter() - start:.0f} s so far)"
    )
    for row in result.rows:
        settings = ", ".join(
            f"{k}={row[k]:g}" for k in ("past_ms", "future_ms", "model_rate_hz", "hidden", "layers", "epochs", "lr")
        )
        mark = "  <- best" if row["best"] else ""
        print(
            f"  trial {row['trial']}: {row['state']}, validation modelling {row['val_erms_um']:.5f} µm, "
            f"tracking {row['track_erms_um']:.5f} µm, {row['train_s']:.0f} s; {settings}{mark}"
        )
    if result.default_model is None:
        raise SystemExit("trial 0 (the defaults) failed: nothing to compare with")
    models = {
        "defaults": ClosedLSTM.from_model(load_model(result.default_model)),
        "tuned": ClosedLSTM.from_model(load_model(result.model)),
    }
    noise = config.sensor.noise_rms_um
    print(f"\nheld-out tracking on {args.plant} (sensor noise {noise:g} µm rms), erms µm, measured / true:")
    print(f"{'test':<22} | {'PID':>17} | {'defaults':>17} | {'tuned':>17}")
    rows = []
    for j, (name, desired, skip) in enumerate(tests(config, *((2, 1.0) if args.quick else (4, 3.0)))):
        figures = {}
        for label, method in (("PID", None), *models.items()):
            plant.reset(seed=TEST_SEED + j)
            notes: list[str] = []
            s = score(method, plant, desired, skip_s=skip, notes=notes)
            figures[label] = {
                "erms_um": s.errors.erms_um,
                "true_erms_um": s.true_errors.erms_um,
                "extrapolated": bool(notes),
            }
        rows.append({"test": name, **figures})
        print(
            f"{name:<22} | "
            + " | ".join(
                f"{figures[k]['erms_um']:8.5f}/{figures[k]['true_erms_um']:8.5f}"
                + ("*" if figures[k]["extrapolated"] else "")
                for k in ("PID", "defaults", "tuned")
            )
        )
    table(
        f"held-out tracking on {args.plant}, erms µm (measured / true; * extrapolated)",
        ["test", "PID", "defaults", "tuned"],
        [
            [
                r["test"],
                *(
                    f"{r[k]['erms_um']:.5f} / {r[k]['true_erms_um']:.5f}" + ("*" if r[k]["extrapolated"] else "")
                    for k in ("PID", "defaults", "tuned")
                ),
            ]
            for r in rows
        ],
    )
    mean = {k: float(np.mean([r[k]["true_erms_um"] for r in rows])) for k in ("defaults", "tuned")}
    verdict = "at least as good as" if mean["tuned"] <= mean["defaults"] else "worse than"
    print(
        f"\nmean true-position erms over the tests: defaults {mean['defaults']:.5f} µm, tuned "
        f"{mean['tuned']:.5f} µm: the tuned model is {verdict} the defaults on tests the search never saw"
    )
    report = {
        "plant": args.plant,
        "seed": args.seed,
        "scored_by": result.scored_by,
        "trials": list(result.rows),
        "tests": rows,
        "best_settings": dict(result.best_settings),
        "validation_score_um": {"defaults": result.default_erms_um, "tuned": result.best_erms_um},
        "mean_true_erms_um": mean,
        "wall_s": time.perf_counter() - start,
    }
    (out / "tune_preset.json").write_text(json.dumps(report, indent=2, default=float) + "\n", encoding="utf-8")
    print(f"wrote {out / 'tune_preset.json'} ({time.perf_counter() - start:.0f} s)")


if __name__ == "__main__":
    main()
