"""The recurrent state is warmed up at rest before a trajectory (offline; streaming and C match it)."""

from __future__ import annotations

import numpy as np
import torch

from piezotrack.learn.features import FeatureSpec, window_features
from piezotrack.learn.model import WARMUP_STEPS, Envelope, InverseModel
from piezotrack.learn.networks import build_network


def test_offline_correction_runs_the_network_on_rest_features_first():
    spec = FeatureSpec("pos+vel", 4, 4, 10).validate()
    net = build_network("lstm", spec.n_inputs, hidden=8, layers=2, dropout=0.0, skip=True, seed=1).eval()
    model = InverseModel(net, spec, 1e-4, (-5.0, 65.0), 5000.0, Envelope((-2.0, 62.0), 3000.0, 3e5))
    y_m = 30.0 + 10.0 * np.sin(np.linspace(0.0, 3.0, 120))
    x = window_features(y_m, spec, model.model_dt)
    rest = x[:1].copy()
    rest[0, : spec.window] = y_m[0]
    rest[0, spec.window :] = 0.0  # at rest: every position y_m[0], every velocity 0
    with torch.no_grad():
        state = net.initial_state(1)
        for _ in range(WARMUP_STEPS):
            _, state = net.step(torch.as_tensor(rest, dtype=torch.float32), state)
        expected, _ = net(torch.as_tensor(x, dtype=torch.float32).unsqueeze(0), state)
        cold, _ = net(torch.as_tensor(x, dtype=torch.float32).unsqueeze(0))
    got = model.correction_at_model_rate(y_m)
    assert np.allclose(got, expected[0].double().numpy(), atol=1e-5)
    assert not np.allclose(got[:5], cold[0, :5].double().numpy(), atol=1e-5)  # the warm-up did something
