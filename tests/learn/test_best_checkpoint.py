"""train_network restores the weights of the epoch with the lowest validation loss.

A forward hook on the network (no change to the training code) copies the
weights at every validation pass, i.e. after every epoch, and, from epoch 3
on, shifts the validation output so those epochs validate worse: the best
epoch is then 1 or 2, never the last, and the weights at the end must be the
copy taken at that epoch, not the last epoch's.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch

from piezotrack.learn.features import FeatureSpec
from piezotrack.learn.networks import build_network
from piezotrack.learn.training import TrainConfig, train_network, training_pairs

EPOCHS = 4


@pytest.fixture(scope="module")
def trained(twin_recordings):
    spec = FeatureSpec("pos+vel", 2, 2, 10).validate()
    pairs = training_pairs(twin_recordings, spec, None)
    net = build_network("lstm", spec.n_inputs, hidden=4, layers=1, dropout=0.0, skip=True, seed=0)
    snapshots = []  # weights at each validation pass: [before training, after epoch 1, ...]

    def at_validation(module, inputs, output):
        if module.training:
            return None
        snapshots.append(copy.deepcopy(module.state_dict()))
        epoch = len(snapshots) - 1
        if epoch >= 3:  # epochs 3 and 4 validate worse by half an output std
            out, state = output
            return out + 0.5 * module.out_std, state
        return None

    handle = net.register_forward_hook(at_validation)
    config = TrainConfig(
        epochs=EPOCHS, seq_len=50, burn_in=5, batch_size=8, lr=1e-2, patience=EPOCHS, seed=0, threads=1
    )
    try:
        history = train_network(net, pairs, config, progress=False)
    finally:
        handle.remove()
    return net, history, snapshots


def _same(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def test_the_best_epoch_is_not_the_last(trained):
    _, history, snapshots = trained
    assert len(snapshots) == EPOCHS + 1 and len(history["val_loss"]) == EPOCHS
    assert history["best_epoch"] in (1, 2)
    assert history["best_val_loss"] == min(history["val_loss"][:2])


def test_the_best_epochs_weights_are_restored_not_the_last(trained):
    net, history, snapshots = trained
    final = net.state_dict()
    best = snapshots[history["best_epoch"]]
    assert _same(final, best)
    assert not _same(final, snapshots[-1]), "the last epoch's weights must not be kept"
    assert not _same(final, snapshots[0]), "training must have changed the weights"


def test_restored_weights_reproduce_the_best_validation_output(trained, twin_recordings):
    """The restored network is the one that was validated at the best epoch: same output."""
    net, history, snapshots = trained
    spec = FeatureSpec("pos+vel", 2, 2, 10).validate()
    x = torch.as_tensor(training_pairs(twin_recordings[:1], spec, None)[0][0][None], dtype=torch.float32)
    twin = copy.deepcopy(net)
    twin.load_state_dict(snapshots[history["best_epoch"]])
    with torch.no_grad():
        np.testing.assert_array_equal(net.eval()(x)[0].numpy(), twin.eval()(x)[0].numpy())
