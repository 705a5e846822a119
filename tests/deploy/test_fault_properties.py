"""Property-based: whatever the desired samples, the step's output is safe.

For any sequence of floats (NaN, ±inf, 1e38, 3e38, 1e307, jumps across the
stroke, values at the acceptance bounds), in the Python streaming compensator
(float32 and float64 networks) and the generated C (float32 and float64):

* every output is finite and inside the stroke;
* every output is within the slew limit of the previous one (except the first
  real output after the preview, which is not slew-limited, as offline);
* the fault flag is raised exactly for the refused samples (non-finite or
  outside ``accepted_range``, judged at the implementation's precision), and
  the fault counter counts them;
* no internal fault is raised (finite weights, accepted inputs).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from piezotrack.deploy.c_export import CCompensator
from piezotrack.deploy.streaming import StreamingCompensator, accepted_range
from piezotrack.learn.features import FeatureSpec
from piezotrack.learn.model import Envelope, InverseModel
from piezotrack.learn.networks import build_network

STROKE = (10.0, 50.0)
RATE = 2000.0  # um/s: 0.2 um per 1e-4 s cycle
LO, HI = accepted_range(STROKE)


def tiny_model(kind: str = "lstm", *, out_std: float = 3.0, seed: int = 0) -> InverseModel:
    """A 2 x 8 network on a short window, D = 3: quick in Python and in C."""
    spec = FeatureSpec("pos+vel", past=3, future=2, decimation=3).validate()
    hyper = {"hidden": 8, "layers": 2, "skip": True} if kind != "narx" else {"hidden_sizes": (8, 6)}
    net = build_network(kind, spec.n_inputs, seed=seed, **hyper).eval()
    g = torch.Generator().manual_seed(seed)
    w = spec.window
    with torch.no_grad():
        net.in_mean.copy_(torch.cat([torch.full((w,), 30.0), torch.zeros(w)]))
        net.in_std.copy_(
            torch.cat([torch.full((w,), 10.0), torch.full((w,), 3000.0)])
            * (1 + 0.2 * torch.rand(spec.n_inputs, generator=g))
        )
        net.out_mean.fill_(0.3)
        net.out_std.fill_(out_std)
    return InverseModel(net, spec, 1e-4, STROKE, RATE, Envelope(STROKE, 5000.0, 1e6))


MODEL = tiny_model()
PREVIEW = StreamingCompensator(MODEL).preview
MAX_STEP = RATE * 1e-4

special = st.sampled_from(
    [
        math.nan,
        math.inf,
        -math.inf,
        1e38,
        -1e38,
        3e38,
        -3e38,
        1e307,
        -1e307,
        1e300,
        5e-324,
        0.0,
        LO,
        HI,
        np.nextafter(LO, -np.inf),
        np.nextafter(HI, np.inf),
        STROKE[0],
        STROKE[1],
    ]
)
ordinary = st.floats(min_value=LO - 20.0, max_value=HI + 20.0)
anything = st.floats(allow_nan=True, allow_infinity=True)
samples = st.lists(st.one_of(special, ordinary, anything, ordinary), min_size=1, max_size=80)
initial = st.floats(min_value=STROKE[0] - 5, max_value=STROKE[1] + 5)

SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


def refused(values: np.ndarray, dtype: str) -> np.ndarray:
    """Which samples an implementation of that precision must refuse."""
    if dtype == "float32":
        with np.errstate(over="ignore"):
            v = values.astype(np.float32)
        return ~((v >= np.float32(LO)) & (v <= np.float32(HI)))
    return ~((values >= LO) & (values <= HI))


def check_safe(out: np.ndarray, atol: float) -> None:
    assert np.isfinite(out).all(), f"non-finite output at steps {np.flatnonzero(~np.isfinite(out))}"
    assert (out >= STROKE[0]).all() and (out <= STROKE[1]).all(), "output left the stroke"
    jumps = np.abs(np.diff(out))
    jumps[PREVIEW - 1] = 0.0  # the first real output (step P) is not slew-limited, as offline
    assert jumps.max(initial=0.0) <= MAX_STEP + atol, f"slew limit broken: {jumps.max():.6g} um"


def python_stream(dtype, y0, values):
    comp = StreamingCompensator(MODEL, dtype=dtype)
    comp.reset(y0)
    out, flags, internal = [], [], []
    for v in values:
        out.append(comp.step(v))
        flags.append(comp.last_fault)
        internal.append(comp.state.last_internal_fault)
    return np.array(out), np.array(flags), np.array(internal), comp


def padded(values):
    """The drawn samples, then enough ordinary ones for real (network-made) outputs."""
    return np.concatenate([np.asarray(values, dtype=float), np.full(PREVIEW + 7, 31.0)])


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@SETTINGS
@given(y0=initial, values=samples)
def test_python_stream_is_safe_and_flags_exactly_the_refused(dtype, y0, values):
    yd = padded(values)
    out, flags, internal, comp = python_stream(dtype, y0, yd)
    check_safe(out, atol=1e-9)
    expected = refused(yd, "float64")  # the Python step compares in float64
    assert np.array_equal(flags, expected)
    assert comp.faults == expected.sum()
    assert not internal.any() and comp.internal_faults == 0


@pytest.fixture(scope="module")
def c_builds(tmp_path_factory, cc):
    return {
        dtype: CCompensator(MODEL, dtype=dtype, workdir=tmp_path_factory.mktemp(dtype))
        for dtype in ("float32", "float64")
    }


@pytest.mark.cc
@pytest.mark.parametrize("dtype", ["float32", "float64"])
@SETTINGS
@given(y0=initial, values=samples)
def test_generated_c_is_safe_and_flags_exactly_the_refused(c_builds, dtype, y0, values):
    yd = padded(values)
    got = c_builds[dtype].stream(y0, yd)
    # float32: the slew bound last +- MAX_STEP is itself rounded near 50 um (ulp 3.8e-6)
    check_safe(got.output, atol=8e-6 if dtype == "float32" else 1e-9)
    expected = refused(yd, dtype)
    assert got.reset_status == 0
    assert np.array_equal(got.last_fault, expected)
    assert got.faults == expected.sum()
    assert not got.last_internal_fault.any() and got.internal_faults == 0


@pytest.mark.cc
@pytest.mark.parametrize("dtype", ["float32", "float64"])
@settings(max_examples=15, deadline=None)
@given(values=st.lists(st.one_of(special, ordinary), min_size=1, max_size=60))
def test_c_and_python_agree_on_any_input(c_builds, dtype, values):
    """Refused samples are replaced alike: the C follows the Python step under faults too."""
    yd = padded(values)
    # only samples both precisions judge alike (not e.g. nextafter(HI), which rounds to HI)
    assume(np.array_equal(refused(yd, "float32"), refused(yd, "float64")))
    ref, _, _, _ = python_stream(torch.float64 if dtype == "float64" else torch.float32, 30.0, yd)
    got = c_builds[dtype].stream(30.0, yd).output
    tol = 1e-9 * 60 if dtype == "float64" else 1e-3
    assert np.abs(got - ref).max() <= tol
