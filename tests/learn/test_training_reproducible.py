"""Bit-reproducible training and no process-global side effects (issue 10, issue 8)."""

import numpy as np
import pytest
import torch

from piezotrack.learn.closed_lstm import ClosedLSTM
from piezotrack.learn.features import FeatureSpec
from piezotrack.learn.model_file import load_model, read_description, save_model
from piezotrack.learn.networks import build_network, least_squares
from piezotrack.learn.training import (
    DEFAULT_THREADS,
    TrainConfig,
    scoped_torch,
    train_network,
    training_pairs,
    weights_digest,
)


def _estimator(seed: int, threads: int | None = 1) -> ClosedLSTM:
    return ClosedLSTM(
        network="lstm",
        hidden=8,
        features=FeatureSpec("pos+vel", 3, 3, 10),
        train=TrainConfig(epochs=2, seq_len=60, burn_in=5, batch_size=8, seed=seed, threads=threads),
        stroke_um=(-5.0, 65.0),
        skip=True,
    )


@pytest.fixture(scope="module")
def few_recordings(twin_recordings):
    return twin_recordings[:4]


def _stored_digest(path) -> str:
    return read_description(path)["meta"]["history"]["weights_sha256"]


def test_same_seed_gives_the_same_weight_digest_in_the_model_files(twin_recordings, tmp_path):
    # two threads: torch.linalg.lstsq in the skip fit used to differ in the last bits from call to call
    paths = []
    for i in range(2):
        est = _estimator(seed=3, threads=2).fit(twin_recordings, progress=False)
        paths.append(tmp_path / f"model{i}.ptk")
        save_model(paths[-1], est.model_)
    first, second = (_stored_digest(p) for p in paths)
    assert first == second
    # and the model files' own digests (description and weights) agree too: no wall times inside
    assert read_description(paths[0])["sha256"] == read_description(paths[1])["sha256"]
    assert "epoch_s" not in read_description(paths[0])["meta"]["history"]
    assert len(est.history_["epoch_s"]) == len(est.history_["val_loss"])  # kept in memory
    # the stored digest is the digest of the weights in the file, not of something else
    assert weights_digest(load_model(paths[0]).network) == first
    a, b = (load_model(p).network.state_dict() for p in paths)
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_another_seed_gives_other_weights(few_recordings):
    one = _estimator(seed=3).fit(few_recordings, progress=False).history_["weights_sha256"]
    other = _estimator(seed=4).fit(few_recordings, progress=False).history_["weights_sha256"]
    assert one != other


def test_training_leaves_threads_and_global_generators_as_they_were(few_recordings):
    before_threads = torch.get_num_threads()
    want = 2 if before_threads != 2 else 1
    torch.set_num_threads(want)
    try:
        torch.manual_seed(1234)
        np.random.seed(99)
        torch_state = torch.get_rng_state()
        np_state = np.random.get_state()[1].copy()
        _estimator(seed=0, threads=None).fit(few_recordings, progress=False)
        assert torch.get_num_threads() == want
        assert torch.equal(torch.get_rng_state(), torch_state)
        assert np.array_equal(np.random.get_state()[1], np_state)
    finally:
        torch.set_num_threads(before_threads)


def test_scoped_torch_sets_and_restores_even_on_error():
    before = torch.get_num_threads()
    state = torch.get_rng_state()
    inside = []
    with pytest.raises(RuntimeError, match="boom"):
        with scoped_torch(1 if before != 1 else 2, 5, torch.device("cpu")):
            inside.append(torch.get_num_threads())
            torch.rand(3)
            raise RuntimeError("boom")
    assert inside == [1 if before != 1 else 2]
    assert torch.get_num_threads() == before
    assert torch.equal(torch.get_rng_state(), state)


def test_training_uses_the_default_thread_count_inside(few_recordings, monkeypatch):
    seen = []
    import piezotrack.learn.training as training

    real = training._train

    def spy(*args, **kwargs):
        seen.append(torch.get_num_threads())
        return real(*args, **kwargs)

    monkeypatch.setattr(training, "_train", spy)
    spec = FeatureSpec("pos+vel", 3, 3, 10)
    pairs = training_pairs(few_recordings, spec, None)
    net = build_network("gru", spec.n_inputs, seed=0, hidden=4, layers=1, dropout=0.0, skip=False)
    train_network(net, pairs, TrainConfig(epochs=1, seq_len=60, burn_in=5, batch_size=8), progress=False)
    assert seen == [DEFAULT_THREADS]


def test_least_squares_matches_numpy_and_ignores_block_boundaries():
    rng = np.random.default_rng(0)
    a = rng.normal(size=(1000, 6))
    t = a @ np.arange(1.0, 7.0) + 0.01 * rng.normal(size=1000)
    want = np.linalg.lstsq(a, t, rcond=None)[0]
    got = least_squares([(a[:300], t[:300]), (a[300:], t[300:])])
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-12)
    again = least_squares([(a[:300], t[:300]), (a[300:], t[300:])])
    assert got.tobytes() == again.tobytes()


def test_the_best_checkpoint_is_the_one_restored(few_recordings, monkeypatch):
    """Spoil the weights after the first epoch; the restored network must be epoch 1's, not the last."""
    from piezotrack.learn import training

    spec = FeatureSpec("pos+vel", 3, 3, 10)
    pairs = training_pairs(few_recordings, spec, None)
    config = TrainConfig(epochs=3, seq_len=60, burn_in=5, batch_size=8, seed=0, threads=1, patience=5)
    steps_per_epoch = -(
        -len(
            training._chunks(
                training.split_for_validation(
                    pairs, config.val_fraction, config.seq_len, np.random.default_rng(config.seed)
                )[0],
                config.seq_len,
            )[0]
        )
        // 8
    )
    real_step = torch.optim.Adam.step
    calls = []
    noise = torch.Generator().manual_seed(1)

    def spoiling_step(self, *args, **kwargs):
        out = real_step(self, *args, **kwargs)
        calls.append(1)
        if len(calls) > steps_per_epoch:  # from epoch 2 on: large random kicks
            with torch.no_grad():
                for group in self.param_groups:
                    for p in group["params"]:
                        p.add_(0.3 * torch.randn(p.shape, generator=noise))
        return out

    monkeypatch.setattr(torch.optim.Adam, "step", spoiling_step)
    net = build_network("lstm", spec.n_inputs, seed=0, hidden=8, layers=1, dropout=0.0, skip=True)
    history = train_network(net, pairs, config, progress=False)
    assert history["best_epoch"] == 1 and len(history["val_loss"]) == 3
    assert min(history["val_loss"][1:]) > history["val_loss"][0]  # the spoiling worked
    # the validation loss of the network as returned is the best epoch's
    val = [pairs[i] for i in history["val_trajectories"]]
    xv, yv = training._chunks(val, config.seq_len)
    burn = config.burn_in
    with torch.no_grad():
        out, _ = net(xv)
        loss = float(torch.mean(((out[:, burn:] - yv[:, burn:]) / net.out_std) ** 2))
    assert loss == pytest.approx(history["val_loss"][0], rel=1e-5)
    assert loss < 0.5 * history["val_loss"][-1]
    assert history["weights_sha256"] == weights_digest(net)


def test_the_skip_fit_does_not_depend_on_where_the_data_lie_in_memory():
    """torch.linalg.lstsq gave 7-8 different last bits for these 8 buffer offsets (SIMD alignment)."""
    g = torch.Generator().manual_seed(0)
    x = torch.randn(2000, 100, 14, generator=g) * 3 + 1
    y = (x.reshape(-1, 14) @ torch.randn(14, generator=g)).reshape(2000, 100)
    y = y + 0.1 * torch.randn(2000, 100, generator=g)
    net = build_network("lstm", 14, seed=0, hidden=4, layers=1, dropout=0.0, skip=True)
    net.set_normalisation(x, y)
    results = set()
    for offset in range(8):
        buffer = torch.empty(x.numel() + offset)
        shifted = buffer[offset:].view_as(x)
        shifted.copy_(x)
        net.fit_skip(shifted, y)
        results.add(net.skip.weight.detach().numpy().tobytes() + net.skip.bias.detach().numpy().tobytes())
    assert len(results) == 1
