"""Why PI-PISMC beats Open-LSTM on the default twin: the two open-loop inverses side by side.

Usage: python benchmarks/open_loop_inverses.py [--count N] [--epochs N]
       [--slew V_PER_S] [--seq-len N] [--seed N]

Both baselines put an inverse of the *open-loop* plant (position -> voltage)
in front of a feedback loop: PI-PISMC an identified Prandtl-Ishlinskii model,
Open-LSTM a trained LSTM. This script trains the Open-LSTM (by default at
the full reproduction's size: 32 open-loop recordings of 4 s, 30 epochs),
identifies the PI model, and prints, for ``30 + 30 sin(w t)`` µm at
w = 5, 15, 30, 50 rad/s (first period skipped, three scored), the erms of
the measured output

* with each inverse alone on the open-loop twin ("alone"): how good the
  inverse itself is;
* with each inverse beside the unchanged PI loop ("+ PI"): the
  feed-forward's contribution, the same feedback for both;
* PI-PISMC as the reproduction runs it (its own sliding-mode feedback).

On the twin's rate-independent Bouc-Wen loop the PI model is close to exact,
so its inverse alone stays near 0.3 µm at every frequency; the LSTM, a black
box, does not get there with this much data.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _records import recorded, table

from piezotrack.analysis.metrics import tracking_errors
from piezotrack.baselines import PIPISMC
from piezotrack.baselines.open_lstm import OpenLSTM
from piezotrack.experiments.paper import SINE_OMEGAS_RAD_S
from piezotrack.learn.training import TrainConfig
from piezotrack.trajectories import sine
from piezotrack.trajectory import Trajectory
from piezotrack.twin import PlantConfig, TwinPlant

DT = 1e-4


def twin(config: PlantConfig, seed: int) -> TwinPlant:
    plant = TwinPlant(config)
    plant.reset(seed=seed)
    return plant


def erms(desired: np.ndarray, run: Trajectory, period: float) -> float:
    """erms of the measured output against ``desired``, the first period skipped."""
    return tracking_errors(desired, run["actual"], dt=DT, skip_s=period).erms_um


@recorded
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--count", type=int, default=32, help="open-loop recordings of 4 s (default 32)")
    parser.add_argument("--epochs", type=int, default=30, help="training epochs (default 30)")
    parser.add_argument("--slew", type=float, default=4000.0, help="fastest excitation slew, V/s (default 4000)")
    parser.add_argument("--seq-len", type=int, default=200, help="training chunk, model steps (default 200)")
    parser.add_argument("--seed", type=int, default=1, help="noise seed of the test runs (default 1)")
    args = parser.parse_args()
    start = time.perf_counter()

    closed, open_loop = PlantConfig(), PlantConfig().replace(controller={"kind": "open"})
    lstm = OpenLSTM(
        count=args.count,
        slew_V_s=args.slew,
        seed=500,
        train=TrainConfig(epochs=args.epochs, seq_len=args.seq_len, seed=0),
    ).fit(TwinPlant(), progress=True)
    pismc = PIPISMC(seed=3).fit(TwinPlant())
    print(
        f"Open-LSTM: {args.count} recordings x 4 s, {args.epochs} epochs, slew {args.slew:g} V/s, "
        f"seq_len {args.seq_len}; trained in {time.perf_counter() - start:.0f} s"
    )
    print("\nerms of the measured output (µm), 30 + 30 sin(w t), first period skipped")
    header = (
        f"{'w rad/s':>7} | {'PI inv alone':>12} {'LSTM alone':>10} | {'PI inv + PI':>11} "
        f"{'LSTM + PI':>9} | {'PI-PISMC':>8}"
    )
    print(header)
    print("-" * len(header))
    figures = []
    for w in SINE_OMEGAS_RAD_S:
        period = 2 * np.pi / w
        yd = sine(4 * period, 1 / DT, omega_rad_s=w)
        desired = Trajectory(DT, {"desired": yd})
        zero = np.zeros_like(yd)
        runs = (
            twin(open_loop, args.seed).run(zero, feedforward_V=pismc.model_.inverse(yd)),
            lstm.track(twin(open_loop, args.seed), desired, allow_extrapolation=True),
            twin(closed, args.seed).run(yd, feedforward_V=pismc.feedforward(yd)),
            lstm.track(twin(closed, args.seed), desired, allow_extrapolation=True),
            pismc.track(twin(closed, args.seed), desired),
        )
        row = [erms(yd, run, period) for run in runs]
        print(f"{w:>7g} | {row[0]:12.4f} {row[1]:10.4f} | {row[2]:11.4f} {row[3]:9.4f} | {row[4]:8.4f}")
        figures.append([w, *row])
    table(
        "erms of the measured output (µm), 30 + 30 sin(w t), first period skipped",
        ["w rad/s", "PI inv alone", "LSTM alone", "PI inv + PI", "LSTM + PI", "PI-PISMC"],
        figures,
    )
    print(f"\n({time.perf_counter() - start:.1f} s)")


if __name__ == "__main__":
    main()
