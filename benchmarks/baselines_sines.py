"""The baselines on the default twin: the seed paper's Table 3 and Table 4 rows.

Usage: python benchmarks/baselines_sines.py [--seed N] [--trials N]

Prints

1. the Prandtl-Ishlinskii weights identified in open loop against the
   cross-check fit of TWIN.md;
2. erms/emax of plain PI ("PID") and PI-PISMC, and as ablations the erms of
   the inverse-PI feed-forward on plain PI feedback ("ff+PI") and of the
   PISMC feedback without feed-forward ("SMC"), on ``30 + 30 sin(w t)`` for
   w = 5, 15, 30, 50 rad/s (first period skipped, three periods scored);
3. erms per trial of the standard ILC and the RBF-network ILC over ``--trials``
   trials on a random NURBS trajectory (2 s, 99th percentile of |v| 600 µm/s).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _records import recorded, table

from piezotrack.analysis.metrics import tracking_errors
from piezotrack.baselines import ILC, PIPISMC, RBFILC
from piezotrack.experiments import paper
from piezotrack.methods import Trials
from piezotrack.trajectories import NurbsSpec, random_nurbs, sine, spec_for_velocity
from piezotrack.trajectory import Trajectory
from piezotrack.twin import TwinPlant

TWIN_MD_WEIGHTS = (0.3284, 0.0564, 0.0355, 0.0336, 0.0309, 0.0252, 0, 0, 0, 0)
PAPER_ERMS = {w: (row["PID"][1], row["PI-PISMC"][1]) for w, row in paper.TABLE3.items()}  # Table 3, µm


def plant(seed: int) -> TwinPlant:
    twin = TwinPlant()
    twin.reset(seed=seed)
    return twin


@recorded
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seed", type=int, default=1, help="noise seed of every run")
    parser.add_argument("--trials", type=int, default=10, help="ILC trials")
    args = parser.parse_args()
    start = time.perf_counter()

    pismc = PIPISMC(seed=args.seed).fit(TwinPlant())
    ff_only = PIPISMC(smc_gain_V=0.0, seed=args.seed)
    ff_only.model_ = pismc.model_  # the same identified model, no sliding-mode term
    model = pismc.model_
    print("Prandtl-Ishlinskii weights (µm/V), thresholds 0, 15, ..., 135 V")
    print(f"  identified : {' '.join(f'{w:.4f}' for w in model.weights_)}")
    print(f"  TWIN.md    : {' '.join(f'{w:.4f}' for w in TWIN_MD_WEIGHTS)}")
    print(f"  offset {model.offset_:.3f} µm, residual {model.rms_residual_:.3f} µm rms (TWIN.md: 0.23 µm rms)")

    print("\nSine 30 + 30 sin(w t), measured output, first period skipped, 3 periods scored")
    header = (
        f"{'w rad/s':>8} | {'PID erms':>8} {'emax':>7} | {'PI-PISMC':>8} {'emax':>7} | "
        f"{'ff+PI':>7} | {'SMC':>7} | paper PID / PI-PISMC erms"
    )
    print(header)
    print("-" * len(header))
    sine_rows = []
    for w in paper.SINE_OMEGAS_RAD_S:
        period = 2 * np.pi / w
        desired = Trajectory(1e-4, {"desired": sine(4 * period, 1e4, omega_rad_s=w)})
        yd = desired["desired"]
        pid = tracking_errors(yd, plant(args.seed).run(yd)["actual"], dt=1e-4, skip_s=period)
        ours = tracking_errors(yd, pismc.track(plant(args.seed), desired)["actual"], dt=1e-4, skip_s=period)
        ff_pi = tracking_errors(yd, ff_only.track(plant(args.seed), desired)["actual"], dt=1e-4, skip_s=period)
        smc = tracking_errors(yd, pismc.closed_loop(plant(args.seed)).run(yd)["actual"], dt=1e-4, skip_s=period)
        print(
            f"{w:>8g} | {pid.erms_um:8.4f} {pid.emax_um:7.4f} | {ours.erms_um:8.4f} "
            f"{ours.emax_um:7.4f} | {ff_pi.erms_um:7.4f} | {smc.erms_um:7.4f} | "
            f"{PAPER_ERMS[w][0]:.4f} / {PAPER_ERMS[w][1]:.4f}"
        )
        sine_rows.append(
            [
                w,
                pid.erms_um,
                pid.emax_um,
                ours.erms_um,
                ours.emax_um,
                ff_pi.erms_um,
                smc.erms_um,
                PAPER_ERMS[w][0],
                PAPER_ERMS[w][1],
            ]
        )
    table(
        "sines 30 + 30 sin(w t) µm, measured output, first period skipped (µm)",
        [
            "w rad/s",
            "PID erms",
            "PID emax",
            "PI-PISMC erms",
            "PI-PISMC emax",
            "ff+PI erms",
            "SMC erms",
            "paper PID erms",
            "paper PI-PISMC erms",
        ],
        sine_rows,
    )

    spec = spec_for_velocity(600.0, NurbsSpec(duration_s=2.0), count=2)
    yd = random_nurbs(spec, seed=args.seed)[0]
    desired = Trajectory(1e-4, {"desired": yd}, name="nurbs")
    v = np.gradient(yd, 1e-4)
    pid = tracking_errors(yd, plant(args.seed).run(yd)["actual"])
    print(
        f"\nRandom NURBS, {yd.size / 1e4:g} s, {yd.min():.1f}..{yd.max():.1f} µm, "
        f"|v| rms {np.sqrt(np.mean(v**2)):.0f} max {np.abs(v).max():.0f} µm/s; "
        f"PID erms {pid.erms_um:.4f} emax {pid.emax_um:.4f} µm (paper Table 4: 0.8045)"
    )
    ilc = ILC(trials=args.trials).fit(Trials(plant(args.seed), desired))
    rbf = RBFILC(trials=args.trials).fit(Trials(plant(args.seed), desired))
    print(
        f"(RBF-ILC: alpha * lambda_max(S^T S) = {rbf.stability_:.2f}; paper Table 4 ILC erms after 5 trials: 0.0303 µm)"
    )
    print(f"{'trial':>5} | {'ILC erms':>8} | {'RBF-ILC erms':>12}")
    for j, (a, b) in enumerate(zip(ilc.history_, rbf.history_, strict=True)):
        print(f"{j:>5} | {a:8.4f} | {b:12.4f}")
    table(
        f"ILC erms per trial on a random NURBS trajectory (µm); PID {pid.erms_um:.4f}",
        ["trial", "ILC erms", "RBF-ILC erms"],
        [[j, a, b] for j, (a, b) in enumerate(zip(ilc.history_, rbf.history_, strict=True))],
    )
    print(f"\n({time.perf_counter() - start:.1f} s)")


if __name__ == "__main__":
    main()
