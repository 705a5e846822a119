"""Adversarial desired samples for the real-time step: Python streaming and generated C.

One finite but absurd sample (3e38, 1e300, 1e307) used to poison the
recurrent state for good (every later output NaN, fault counter 0). Now it is
refused like NaN and inf: counted, replaced by the last accepted sample, and
the output recovers to exactly what a clean run gives.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from piezotrack.deploy.c_export import CCompensator, generate_c
from piezotrack.deploy.streaming import StreamingCompensator, accepted_range, clamp
from piezotrack.errors import DataError
from piezotrack.learn.features import FeatureSpec
from piezotrack.learn.model import Envelope, InverseModel
from piezotrack.learn.networks import build_network

STROKE = (0.0, 60.0)
BAD = [3e38, 1e300, 1e307, math.nan, math.inf, -math.inf, -3e38, 121.0, -60.5]


def small_model(kind: str = "lstm", *, overflow: str | None = None, seed: int = 1) -> InverseModel:
    """A 2 x 12 network, D = 5; ``overflow="float32"``/``"float64"``: finite weights whose
    output overflows to inf in that precision (a huge out_std, a head bias of 10)."""
    spec = FeatureSpec("pos+vel", past=4, future=3, decimation=5).validate()
    hyper = {"hidden": 12, "layers": 2, "skip": True} if kind != "narx" else {"hidden_sizes": (10,)}
    net = build_network(kind, spec.n_inputs, seed=seed, **hyper).eval()
    w = spec.window
    with torch.no_grad():
        net.in_mean.copy_(torch.cat([torch.full((w,), 30.0), torch.zeros(w)]))
        net.in_std.copy_(torch.cat([torch.full((w,), 10.0), torch.full((w,), 3000.0)]))
        net.out_mean.fill_(0.3)
        net.out_std.fill_(2.0)
        if overflow:
            if overflow == "float64":
                net.double()
            net.head.bias.fill_(10.0)
            net.out_std.fill_(1e38 if overflow == "float32" else 1e308)
    return InverseModel(net, spec, 1e-4, STROKE, 5000.0, Envelope(STROKE, 5000.0, 1e6))


def desired(n: int) -> np.ndarray:
    t = np.arange(n) * 1e-4
    return 30.0 + 8.0 * np.sin(2 * np.pi * 20 * t)


def python_run(model, dtype, y0, yd):
    comp = StreamingCompensator(model, dtype=dtype)
    comp.reset(y0)
    out = np.array([comp.step(v) for v in yd])
    return out, comp


@pytest.fixture(scope="module")
def c_builds(tmp_path_factory, cc):
    model = small_model()
    return model, {d: CCompensator(model, dtype=d, workdir=tmp_path_factory.mktemp(d)) for d in ("float32", "float64")}


def poisoned(n=1500, at=600):
    """Normal samples with the whole BAD list injected from ``at``; and the clean twin."""
    clean = desired(n)
    bad = clean.copy()
    bad[at : at + len(BAD)] = BAD
    fixed = clean.copy()
    fixed[at : at + len(BAD)] = clean[at - 1]  # what the refused samples are replaced by
    return bad, fixed


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_python_refuses_absurd_samples_and_recovers(dtype):
    model = small_model()
    bad, fixed = poisoned()
    got, comp = python_run(model, dtype, bad[0], bad)
    ref, clean_comp = python_run(model, dtype, fixed[0], fixed)
    assert np.isfinite(got).all()
    assert comp.faults == len(BAD) and clean_comp.faults == 0
    assert np.array_equal(got, ref)  # bit for bit: the refused samples never got in
    assert ((got >= 0.0) & (got <= 60.0)).all()
    assert np.ptp(got[-200:]) > 1.0  # still tracking, not stuck at a bound


def test_python_last_fault_is_per_step():
    comp = StreamingCompensator(small_model())
    comp.reset(30.0)
    comp.step(30.0)
    assert comp.last_fault is False
    comp.step(1e300)
    assert comp.last_fault is True and comp.faults == 1
    comp.step("not a number")  # a real-time step must not raise either
    assert comp.last_fault is True and comp.faults == 2
    comp.step(30.0)
    assert comp.last_fault is False and comp.faults == 2


@pytest.mark.cc
@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_generated_c_refuses_absurd_samples_and_recovers(c_builds, dtype):
    model, builds = c_builds
    bad, fixed = poisoned()
    got = builds[dtype].stream(bad[0], bad)
    ref = builds[dtype].stream(fixed[0], fixed)
    assert np.isfinite(got.output).all()
    assert got.faults == len(BAD) and ref.faults == 0
    assert np.flatnonzero(got.last_fault).tolist() == list(range(600, 600 + len(BAD)))
    assert np.array_equal(got.output, ref.output)
    py, _ = python_run(model, torch.float64 if dtype == "float64" else torch.float32, bad[0], bad)
    tol = 1e-9 * 60 if dtype == "float64" else 1e-3
    assert np.abs(got.output - py).max() <= tol


@pytest.mark.cc
@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_c_reset_refuses_absurd_initial_values(c_builds, dtype):
    _, builds = c_builds
    for y0, start in ((math.nan, 0.0), (1e300, 60.0), (-math.inf, 0.0), (200.0, 60.0)):
        got = builds[dtype].stream(y0, np.full(300, 30.0))
        assert got.reset_status == -1, y0
        assert got.output[0] == start and np.isfinite(got.output).all()
    assert builds[dtype].stream(75.0, np.full(10, 30.0)).reset_status == 0  # inside -60..120


def test_python_reset_refuses_with_the_accepted_range():
    comp = StreamingCompensator(small_model())
    for y0 in (math.nan, 1e300, -61.0):
        with pytest.raises(DataError, match=r"initial_desired .* -60 \.\. 120"):
            comp.reset(y0)
    assert accepted_range(STROKE) == (-60.0, 120.0)


def test_nan_proof_clamp():
    assert clamp(math.nan, 1.0, 2.0) == 1.0
    assert clamp(math.inf, 1.0, 2.0) == 2.0
    assert clamp(-math.inf, 1.0, 2.0) == 1.0
    assert clamp(1.5, 1.0, 2.0) == 1.5
    assert min(max(math.nan, 1.0), 2.0) != min(max(math.nan, 1.0), 2.0)  # the old clamp leaked NaN


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_python_non_finite_network_output_is_held_and_flagged(dtype):
    """A network that overflows (out_std 1e308) must not reach the output."""
    model = small_model(overflow="float64" if dtype == torch.float64 else "float32")
    yd = desired(1200)
    out, comp = python_run(model, dtype, yd[0], yd)
    assert comp.internal_faults > 0 and comp.faults == 0
    assert np.isfinite(out).all() and ((out >= 0.0) & (out <= 60.0)).all()
    assert np.abs(np.diff(out[comp.preview :])).max() <= 0.5 + 1e-9


@pytest.mark.cc
@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_c_non_finite_network_output_is_held_and_flagged(tmp_path, dtype, cc):
    model = small_model(overflow=dtype)
    yd = desired(1200)
    got = CCompensator(model, dtype=dtype, workdir=tmp_path).stream(yd[0], yd)
    assert got.internal_faults > 0 and got.faults == 0
    assert got.last_internal_fault.sum() == got.internal_faults
    out = got.output
    assert np.isfinite(out).all() and ((out >= 0.0) & (out <= 60.0)).all()
    step = np.abs(np.diff(out[StreamingCompensator(model).preview :])).max()
    assert step <= 0.5 + 1e-5


def test_generated_clamps_send_nan_to_a_bound():
    source = generate_c(small_model(), prefix="pz").source
    assert "return !(x >= lo) ? lo : (!(x <= hi) ? hi : x);" in source
    assert "newest_desired >= PZ_ACCEPT_MIN && newest_desired <= PZ_ACCEPT_MAX" in source
    assert "x < lo ? lo : x" not in source
