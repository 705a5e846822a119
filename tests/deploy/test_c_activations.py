"""The generated C's sigmoid and tanh against exact values over a dense grid."""

from __future__ import annotations

import ctypes

import numpy as np
import pytest

from piezotrack.deploy.c_export import SIGMOID_ERROR_BOUND, STRICT_FLAGS, TANH_ERROR_BOUND, compile_c, export_c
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
@pytest.mark.parametrize("flags", [STRICT_FLAGS, (*STRICT_FLAGS, "-march=native")], ids=["portable", "native"])
def test_activation_error_is_within_the_stated_bound(cc, tmp_path, dtype, flags):
    spec = FeatureSpec("pos", past=1, future=0, decimation=1)
    net = build_network("gru", spec.n_inputs, hidden=2, layers=1, seed=0).eval()
    model = InverseModel(net, spec, 1e-4, (0.0, 1.0), 1.0, Envelope((0.0, 1.0), 1.0, 1.0))
    export_c(model, tmp_path, prefix="act", dtype=dtype)
    (tmp_path / "wrap.c").write_text(_WRAP)
    try:
        lib = compile_c(
            [tmp_path / "wrap.c"],
            tmp_path / f"libact_{dtype}_{len(flags)}.so",
            flags=(*flags, "-Wno-unused-function"),
            shared=True,
            extra=(f"-I{tmp_path}",),
        )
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
    exact_sigmoid = np.where(x >= 0, 1 / (1 + np.exp(-np.abs(x))), np.exp(-np.abs(x)) / (1 + np.exp(-np.abs(x))))
    tanh_err = np.abs(th - np.tanh(x)).max()
    sig_err = np.abs(sg - exact_sigmoid).max()
    assert tanh_err <= TANH_ERROR_BOUND[dtype], f"tanh |error| {tanh_err:.3g}"
    assert sig_err <= SIGMOID_ERROR_BOUND[dtype], f"sigmoid |error| {sig_err:.3g}"
    assert np.all(np.abs(th) <= 1) and np.all((sg >= 0) & (sg <= 1))
    # the bounds are tight enough to mean something: not 10x what is reached
    assert tanh_err > TANH_ERROR_BOUND[dtype] / 10 or dtype == "float64"


@pytest.mark.parametrize("dtype", ["float32", "float64"])
@pytest.mark.parametrize("native", [False, True], ids=["portable", "native"])
def test_gcc_vectorises_every_product_and_gate_loop(cc, tmp_path, make_model, dtype, native):
    """A regression guard for the speed: GCC's own report on the 2 x 64 LSTM's loops."""
    import re
    import subprocess

    version = subprocess.run([cc, "--version"], capture_output=True, text=True).stdout
    if "gcc" not in version.lower() and "free software foundation" not in version.lower():
        pytest.skip("the vectorisation report is GCC's")
    _, source = export_c(make_model("lstm"), tmp_path, prefix="vec", dtype=dtype)
    flags = ["-O2", "-std=c99", *(["-march=native"] if native else []), "-fopt-info-vec-all"]
    done = subprocess.run(
        [cc, *flags, "-c", str(source), "-o", str(tmp_path / "vec.o")], capture_output=True, text=True
    )
    if done.returncode != 0 and native:
        pytest.skip(f"compiler does not take -march=native: {done.stderr[-200:]}")
    assert done.returncode == 0, done.stderr
    lines = source.read_text().splitlines()
    wanted = [
        i + 1
        for i, line in enumerate(lines)
        if "for (i = 0; i < VEC_HIDDEN; i++)" in line  # the gate loops
        or re.match(r"\s+for \(i = \d+; i < \d+; i\+\+\)$", line)
    ]  # the products
    assert len(wanted) >= 8  # 2 gate loops, 6+ product loops
    vectorised = {int(m.group(1)) for m in re.finditer(r"vec\.c:(\d+):\d+: optimized: loop vectorized", done.stderr)}
    missed = [n for n in wanted if n not in vectorised]
    assert not missed, f"not vectorised: {[lines[n - 1].strip() for n in missed]}"


_WRAP_LSTM = """\
#include "act.c"
void act_lstm_sigmoid(const double *x, long n, double *sg)
{{
    long i;
    for (i = 0; i < n; i++) {{  /* as the LSTM gate loop: rows i, f, o hold x / 2 */
        const act_real g = act_tanh((act_real)x[i] * (act_real)0.5);
        sg[i] = (double)((act_real)0.5 + (act_real)0.5 * g);
    }}
}}
"""


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_lstm_gate_sigmoid_through_halved_rows_is_within_the_stated_bound(cc, tmp_path, dtype):
    """The LSTM stores rows i, f, o halved and takes 0.5 + 0.5 tanh of them: same bound."""
    spec = FeatureSpec("pos", past=1, future=0, decimation=1)
    net = build_network("gru", spec.n_inputs, hidden=2, layers=1, seed=0).eval()
    model = InverseModel(net, spec, 1e-4, (0.0, 1.0), 1.0, Envelope((0.0, 1.0), 1.0, 1.0))
    export_c(model, tmp_path, prefix="act", dtype=dtype)
    (tmp_path / "wrap.c").write_text(_WRAP_LSTM)
    lib = compile_c(
        [tmp_path / "wrap.c"],
        tmp_path / f"liblstm_{dtype}.so",
        flags=(*STRICT_FLAGS, "-Wno-unused-function"),
        shared=True,
        extra=(f"-I{tmp_path}",),
    )
    fn = ctypes.CDLL(str(lib)).act_lstm_sigmoid
    dp = ctypes.POINTER(ctypes.c_double)
    fn.argtypes = [dp, ctypes.c_long, dp]
    x = grid()
    if dtype == "float32":
        x = x.astype(np.float32).astype(np.float64)
    sg = np.empty_like(x)
    fn(x.ctypes.data_as(dp), x.size, sg.ctypes.data_as(dp))
    e = np.exp(-np.abs(x))
    exact = np.where(x >= 0, 1 / (1 + e), e / (1 + e))
    err = np.abs(sg - exact).max()
    assert err <= SIGMOID_ERROR_BOUND[dtype], f"sigmoid |error| {err:.3g}"
    assert np.all((sg >= 0) & (sg <= 1))
