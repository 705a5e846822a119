"""Training defaults, importable without torch.

The command line shows these in ``--help`` before anything heavy is loaded;
:class:`piezotrack.learn.training.TrainConfig` takes its defaults from here.

>>> DEFAULT_SEQ_LEN, DEFAULT_LR, DEFAULT_THREADS
(200, 0.003, 1)
"""

from __future__ import annotations

__all__ = [
    "DEFAULT_EPOCHS",
    "DEFAULT_INTERPOLATION",
    "DEFAULT_LR",
    "DEFAULT_MODEL_RATE_HZ",
    "DEFAULT_PATIENCE",
    "DEFAULT_SEQ_LEN",
    "DEFAULT_THREADS",
    "DEFAULT_WINDOW_MS",
    "default_stroke",
]

#: The model rate when none is asked for, Hz (the paper's model ran at 1 kHz). At 500 Hz
#: the same 8 ms windows are 4 steps, the input filter's corner is 125 Hz and a training
#: epoch costs half as much; over the same trainings (``benchmarks/seed_spread.py``) the
#: true-position error on the paper's sines was lower at every frequency than at 1 kHz,
#: most at 50 rad/s (see the README, "Over seeds, and training time").
DEFAULT_MODEL_RATE_HZ = 500.0

#: Interpolation of the model-rate correction to the loop rate when none is asked for:
#: cubic keeps the amplitude of fast corrections that linear interpolation between
#: 500 Hz steps loses, for one more model step of preview.
DEFAULT_INTERPOLATION = "cubic"

#: Upper bound on training epochs (:attr:`TrainConfig.epochs`); each epoch is one pass
#: over non-overlapping chunks of the training recordings. The learning rate anneals over
#: them and early stopping (:data:`DEFAULT_PATIENCE`) ends a training that has converged,
#: so a higher bound costs time only where the network is still learning: at 80, one of
#: three seeds of the default flow stopped under-trained (``benchmarks/seed_spread.py``).
DEFAULT_EPOCHS = 120

#: Epochs without a better validation loss before training stops (:attr:`TrainConfig.patience`).
DEFAULT_PATIENCE = 20

#: Training chunk length, model steps (:attr:`TrainConfig.seq_len`).
DEFAULT_SEQ_LEN = 200

#: Adam learning rate, decayed by cosine annealing to a twentieth of it (:attr:`TrainConfig.lr`).
DEFAULT_LR = 3e-3

#: Torch intra-op threads when :attr:`TrainConfig.threads` is None: one, because
#: every gradient step of a batch-32 LSTM of width 64 is a long chain of small
#: matrix products, and when another process holds a core each product waits
#: for the descheduled thread. ``benchmarks/busy_training.py --quick`` on the
#: shared 2-core VM under load (load average 4.6, 2026-12-16): 1 thread 0.68 s
#: per epoch, 1.08 beside a busy loop (1.7 x the wall time); 2 threads 2.96 and
#: 22.4 s per epoch (5.2 x). ``--full --threads 1`` on the idle VM: 98.1 s, and
#: 100.9 s beside a busy loop. On an idle machine a second thread may gain a
#: little; ask for it with ``threads=2``.
DEFAULT_THREADS = 1

#: The past and the future window of the features, ms each (4 model steps at 500 Hz).
DEFAULT_WINDOW_MS = 8.0
#: The windows (ms, past and future alike) ``piezotrack identify`` trains an open-loop inverse
#: with when none is asked for, keeping the one with the lowest validation error. An open
#: loop has no servo lag to undo: its inverse reads the direction of the motion and the last
#: turning points, which a noisy slow displacement shows over tens of ms, a fast one over a few.
OPEN_LOOP_WINDOWS_MS = (DEFAULT_WINDOW_MS, 20.0, 40.0)


def default_stroke(references, within: tuple[float, float] | None = None) -> tuple[float, float]:
    """A model's stroke (its reference clamp) when none is given, µm: ``within`` (a plant's
    declared stroke) when given, else the references' own range with no margin.

    A margin beyond what was recorded could reach past the stage; only the plant's
    declaration says how far it really goes (what ``piezotrack train`` does).

    >>> default_stroke([[0.0, 50.0]])
    (0.0, 50.0)
    >>> default_stroke([[0.0, 50.0]], within=(-2.0, 60.0))
    (-2.0, 60.0)
    """
    import numpy as np

    lo = min(float(np.min(r)) for r in references)
    hi = max(float(np.max(r)) for r in references)
    if not hi > lo:
        from piezotrack.errors import DataError

        raise DataError(
            f"the training references do not move: every sample is {lo:.6g} µm, so there is no "
            "stroke to learn; train on recordings whose reference sweeps the stage's range"
        )
    if within is None:
        return lo, hi
    return float(within[0]), float(within[1])
