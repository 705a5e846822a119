"""Fixtures of the deploy tests: random-weight models and smooth desired trajectories."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from piezotrack.learn.features import FeatureSpec
from piezotrack.learn.model import Envelope, InverseModel
from piezotrack.learn.networks import build_network


@pytest.fixture(autouse=True)
def one_torch_thread():
    """Single-threaded torch: small steps are slower, not faster, with threads on a busy box."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def random_model(
    kind: str,
    features: str = "pos+vel",
    target: str = "correction",
    *,
    seed: int = 0,
    stroke=(0.0, 60.0),
    rate_limit: float = 5000.0,
    out_std: float | None = None,
    skip: bool = True,
    **spec_kw,
) -> InverseModel:
    """An untrained model with non-trivial normalisation buffers.

    Recurrent networks get the linear skip path by default, as ClosedLSTM trains them.
    """
    spec = FeatureSpec(features, target=target, **spec_kw).validate()
    g = torch.Generator().manual_seed(seed)
    torch.manual_seed(seed)
    hyper = {"skip": skip} if kind in ("lstm", "gru") else {}
    net = build_network(kind, spec.n_inputs, **hyper).eval()
    w = spec.window
    scales = (10.0, 3000.0, 3e5)[: spec.channels]
    mean = torch.cat([torch.full((w,), 30.0)] + [torch.zeros(w)] * (spec.channels - 1))
    std = torch.cat([torch.full((w,), s) for s in scales])
    with torch.no_grad():
        net.in_mean.copy_(mean + torch.randn(spec.n_inputs, generator=g))
        net.in_std.copy_(std * (1 + 0.2 * torch.rand(spec.n_inputs, generator=g)))
        net.out_mean.fill_(0.3 if target == "correction" else 30.0)
        net.out_std.fill_(out_std if out_std is not None else 2.0)
    return InverseModel(net, spec, 1e-4, tuple(stroke), rate_limit, Envelope((0.0, 60.0), 5000.0, 1e6))


def smooth_desired(n: int, *, dt: float = 1e-4, seed: int = 0) -> np.ndarray:
    """Sum of three sines in 15-45 µm, within 5000 µm/s and 1e6 µm/s²."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * dt
    freqs, phases = (7.0, 23.0, 51.0), rng.uniform(0, 2 * np.pi, 3)
    amps = (9.0, 4.0, 1.5)
    return 30.0 + sum(a * np.sin(2 * np.pi * f * t + p) for a, f, p in zip(amps, freqs, phases, strict=True))


@pytest.fixture(scope="session")
def make_model():
    return random_model


@pytest.fixture(scope="session")
def desired():
    return smooth_desired


# ``cc`` (the C compiler, failing when missing) comes from tests/conftest.py.
