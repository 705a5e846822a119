"""The generated C's sigmoid and tanh against exact values over a dense grid."""

from __future__ import annotations

import ctypes

import numpy as np
import pytest

from piezotrack.deploy.c_export import (
    SIGMOID_ERROR_BOUND,
    STRICT_FLAGS,
    TANH_ERROR_BOUND,
    compile_c,
    export_c,
)
from piezotrack.errors import ConfigError
from piezotrack.learn.features import FeatureSpec
from piezotrack.learn.model import Envelope, InverseModel
from piezotrack.learn.networks import build_network

pytestmark = pytest.mark.cc

_WRAP = """\
#include "act.c"
void act_eval(const double *x, long n, double *th, double *sg)
{{
    long i;
    for (i = 0; i < n; i++) {{
        th[i] = (double)act_tanh((act_real)x[i]);
        sg[i] = (double)act_sigmoid((act_real)x[i]);
    }}
}}
"""


def grid() -> np.ndarray:
    """2 million points over -20..20 (gates saturate far inside), plus far-out values."""
    dense = np.linspace(-20.0, 20.0, 2_000_001)
    far = np.array([-1e30, -1e4, -100.0, -50.0, 50.0, 100.0, 1e4, 1e30, 0.0, -0.0, 1e-30])
    return np.concatenate([dense, far])


@pytest.mark.parametrize("dtype", ["float32", "float64"])
@pytest.mark.parametrize("flags", [STRICT_FLAGS, (*STRICT_FLAGS, "-march=native")],
                         ids=["portable", "native"])
def test_activation_error_is_within_the_stated_bound(cc, tmp_path, dtype, flags):
    spec = FeatureSpec("pos", past=1, future=0, decimation=1)
    net = build_network("gru", spec.n_inputs, hidden=2, layers=1, seed=0).eval()
    model = InverseModel(net, spec, 1e-4, (0.0, 1.0), 1.0, Envelope((0.0, 1.0), 1.0, 1.0))
    export_c(model, tmp_path, prefix="act", dtype=dtype)
    (tmp_path / "wrap.c").write_text(_WRAP)
    try:
        lib = compile_c([tmp_path / "wrap.c"], tmp_path / f"libact_{dtype}_{len(flags)}.so",
                        flags=(*flags, "-Wno-unused-function"), shared=True,
                        extra=(f"-I{tmp_path}",))
    except ConfigError as exc:
        if "-march=native" not in flags:
            raise
        pytest.skip(f"compiler does not take -march=native: {exc}")
    fn = ctypes.CDLL(str(lib)).act_eval
    dp = ctypes.POINTER(ctypes.c_double)
    fn.argtypes = [dp, ctypes.c_long, dp, dp]
    x = grid()
    if dtype == "float32":
        x = x.astype(np.float32).astype(np.float64)  # the points the float32 code sees
    th, sg = np.empty_like(x), np.empty_like(x)
    fn(x.ctypes.data_as(dp), x.size, th.ctypes.data_as(dp), sg.ctypes.data_as(dp))
    exact_sigmoid = np.where(x >= 0, 1 / (1 + np.exp(-np.abs(x))),
                             np.exp(-np.abs(x)) / (1 + np.exp(-np.abs(x))))
    tanh_err = np.abs(th - np.tanh(x)).max()
    sig_err = np.abs(sg - exact_sigmoid).max()
    assert tanh_err <= TANH_ERROR_BOUND[dtype], f"tanh |error| {tanh_err:.3g}"
    assert sig_err <= SIGMOID_ERROR_BOUND[dtype], f"sigmoid |error| {sig_err:.3g}"
    assert np.all(np.abs(th) <= 1) and np.all((sg >= 0) & (sg <= 1))
    # the bounds are tight enough to mean something: not 10x what is reached
    assert tanh_err > TANH_ERROR_BOUND[dtype] / 10 or dtype == "float64"
