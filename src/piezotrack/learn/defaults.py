"""Training defaults, importable without torch.

The command line shows these in ``--help`` before anything heavy is loaded;
:class:`piezotrack.learn.training.TrainConfig` takes its defaults from here.

>>> DEFAULT_SEQ_LEN, DEFAULT_LR, DEFAULT_THREADS
(200, 0.003, 1)
"""

from __future__ import annotations

__all__ = ["DEFAULT_LR", "DEFAULT_SEQ_LEN", "DEFAULT_THREADS"]

#: Training chunk length, model steps (:attr:`TrainConfig.seq_len`).
DEFAULT_SEQ_LEN = 200

#: Adam learning rate, decayed by cosine annealing to a twentieth of it (:attr:`TrainConfig.lr`).
DEFAULT_LR = 3e-3

#: Torch intra-op threads when :attr:`TrainConfig.threads` is None: one, because
#: a small recurrent network's gradient step is a long chain of small matrix
#: products that stall when another process holds a core (the measurements are
#: at ``piezotrack.learn.training.DEFAULT_THREADS``).
DEFAULT_THREADS = 1
