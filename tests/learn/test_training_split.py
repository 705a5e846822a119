"""The validation split is stratified by how demanding each recording is."""

from __future__ import annotations

import numpy as np

from piezotrack.learn.training import split_by_trajectory, split_for_validation


def _pairs(scales):
    t = np.linspace(0, 1, 400)
    return [(np.zeros((400, 3), np.float32), (s * np.sin(2 * np.pi * t)).astype(np.float32)) for s in scales]


def test_every_seed_validates_on_slow_and_on_fast_recordings():
    scales = [0.1] * 5 + [5.0] * 5
    for seed in range(30):
        train, val, split = split_for_validation(_pairs(scales), 0.2, 100, np.random.default_rng(seed))
        held = split["val_trajectories"]
        assert len(held) == 2
        assert sum(scales[i] > 1 for i in held) == 1, (seed, held)  # one slow and one fast validated
        assert sorted(held + split["train_trajectories"]) == list(range(10))


def test_a_plain_random_split_would_hold_out_both_fast_recordings_for_some_seed():
    """What the stratification prevents: without it some seeds validate on fast data only."""
    both = [
        seed
        for seed in range(30)
        if set(split_by_trajectory(10, 0.2, np.random.default_rng(seed))[1]) <= {5, 6, 7, 8, 9}
    ]
    assert both


def test_the_stratified_split_depends_on_the_seed():
    demand = np.arange(20.0)
    splits = {tuple(split_by_trajectory(20, 0.2, np.random.default_rng(s), demand)[1]) for s in range(10)}
    assert len(splits) > 1
    for val in splits:  # one per group of five consecutive demands
        assert [v // 5 for v in val] == [0, 1, 2, 3]


def test_a_recording_that_alone_reaches_an_extreme_is_never_held_out():
    """The fast model of seed 1 held out the one 25,500 um/s recording (the corner of its bandwidth
    request), which its envelope still claimed; it erred 0.40 um on it, ten times the others."""
    scales = [0.1] * 5 + [5.0] * 4 + [9.0]  # recording 9 alone reaches the largest target
    held_9 = [
        s
        for s in range(30)
        if 9 in split_by_trajectory(10, 0.2, np.random.default_rng(s), [max(abs(v), 0) for v in scales])[1]
    ]
    assert held_9  # without keep, some seeds hold it out
    for seed in range(30):
        _, _, split = split_for_validation(_pairs(scales), 0.2, 100, np.random.default_rng(seed))
        assert 9 not in split["val_trajectories"], seed
        assert len(split["val_trajectories"]) == 2


def test_keep_gives_way_when_a_group_has_nothing_else():
    train, val = split_by_trajectory(4, 0.5, np.random.default_rng(0), [1.0, 2.0, 3.0, 4.0], keep=[2, 3])
    assert len(val) == 2 and len({2, 3} & set(val.tolist())) == 1  # the top group {2, 3} still gives one
    assert sorted([*train, *val]) == [0, 1, 2, 3]
