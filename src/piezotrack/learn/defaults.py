"""Training defaults, importable without torch.

The command line shows these in ``--help`` before anything heavy is loaded;
:class:`piezotrack.learn.training.TrainConfig` takes its defaults from here.

>>> DEFAULT_SEQ_LEN, DEFAULT_LR, DEFAULT_THREADS
(200, 0.003, 1)
"""

from __future__ import annotations

__all__ = ["DEFAULT_EPOCHS", "DEFAULT_INTERPOLATION", "DEFAULT_LR", "DEFAULT_MODEL_RATE_HZ", "DEFAULT_PATIENCE",
           "DEFAULT_SEQ_LEN", "DEFAULT_THREADS"]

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
#: over non-overlapping chunks of the training recordings.
DEFAULT_EPOCHS = 80

#: Epochs without a better validation loss before training stops (:attr:`TrainConfig.patience`).
DEFAULT_PATIENCE = 20

#: Training chunk length, model steps (:attr:`TrainConfig.seq_len`).
DEFAULT_SEQ_LEN = 200

#: Adam learning rate, decayed by cosine annealing to a twentieth of it (:attr:`TrainConfig.lr`).
DEFAULT_LR = 3e-3

#: Torch intra-op threads when :attr:`TrainConfig.threads` is None: one, because
#: a small recurrent network's gradient step is a long chain of small matrix
#: products that stall when another process holds a core (the measurements are
#: at ``piezotrack.learn.training.DEFAULT_THREADS``).
DEFAULT_THREADS = 1
