"""The moving average of the weights and the per-epoch chunking of training."""

from __future__ import annotations

import numpy as np
import torch

from piezotrack.learn.training import WeightAverage, _chunks


def test_the_average_follows_the_weights_with_its_decay():
    p = torch.nn.Parameter(torch.zeros(3))
    average = WeightAverage([p], 0.9)
    want = torch.zeros(3)
    for step in range(1, 60):
        with torch.no_grad():
            p.fill_(float(step))
        average.update()
        d = min(0.9, (1 + step) / (10 + step))
        want = d * want + (1 - d) * step
    with average.applied():
        torch.testing.assert_close(p.detach(), want)
        assert float(p.detach()[0]) < 59 - 5  # it lags the live weights
    assert float(p.detach()[0]) == 59.0  # the live weights are back


def test_the_live_weights_come_back_after_an_exception():
    p = torch.nn.Parameter(torch.ones(2))
    average = WeightAverage([p], 0.5)
    with torch.no_grad():
        p.fill_(3.0)
    average.update()
    try:
        with average.applied():
            assert float(p.detach()[0]) != 3.0
            raise RuntimeError("boom")
    except RuntimeError:
        pass
    assert float(p.detach()[0]) == 3.0


def test_no_average_leaves_the_weights_alone():
    p = torch.nn.Parameter(torch.full((2,), 7.0))
    average = WeightAverage([p], 0.0)
    average.update()
    with average.applied():
        assert float(p.detach()[0]) == 7.0


def _pair(n):
    x = np.arange(n, dtype=np.float32)[:, None]
    return x, x[:, 0].copy()


def test_epoch_chunks_are_shifted_but_always_as_many():
    pairs = [_pair(1000), _pair(730)]
    fixed_x, _ = _chunks(pairs, 100)
    assert fixed_x.shape == (10 + 7, 100, 1)
    assert [int(c[0, 0]) for c in fixed_x[:10]] == list(range(0, 1000, 100))
    rng = np.random.default_rng(0)
    starts = set()
    for _ in range(20):
        x, y = _chunks(pairs, 100, rng)
        assert x.shape == (9 + 6, 100, 1)  # one chunk fewer per pair, every epoch
        first = x[:9, 0, 0].numpy()
        assert np.all(np.diff(first) == 100)  # non-overlapping, consecutive
        assert 0 <= first[0] <= 100 and first[-1] + 100 <= 1000
        torch.testing.assert_close(y, x[..., 0])  # targets stay aligned with features
        starts.add(int(first[0]))
    assert len(starts) > 5  # the cuts move from epoch to epoch


def test_the_epoch_chunk_count_is_what_the_epochs_get():
    from piezotrack.learn.training import _epoch_chunk_count

    rng = np.random.default_rng(1)
    for lengths in ([1000, 730], [150, 400], [199, 200, 201, 399, 400]):
        pairs = [_pair(n) for n in lengths]
        assert _epoch_chunk_count(pairs, 200) == _chunks(pairs, 200, rng)[0].shape[0]
