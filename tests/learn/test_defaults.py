"""The light training defaults are the ones training uses."""

import piezotrack.learn.training as training
from piezotrack.learn.defaults import DEFAULT_LR, DEFAULT_SEQ_LEN, DEFAULT_THREADS
from piezotrack.learn.training import TrainConfig


def test_train_config_defaults_are_the_light_ones():
    config = TrainConfig()
    assert (config.seq_len, config.lr) == (DEFAULT_SEQ_LEN, DEFAULT_LR)


def test_the_default_thread_count_is_the_light_one():
    assert training.DEFAULT_THREADS == DEFAULT_THREADS
