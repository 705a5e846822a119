"""Generated C: the whole streaming compensator as one ``.h`` and one ``.c``.

:func:`generate_c` writes C99 that needs nothing beyond ``<math.h>`` and
``<string.h>``: no allocation, all memory in a caller-owned struct. It is
:class:`piezotrack.deploy.streaming.StreamingCompensator` line by line —
preview buffer, feature computation, normalisation, the network (LSTM, GRU
or NARX), the correction form, interpolation to the loop rate, clamping and
slew limiting — so a target needs nothing else::

    PREFIX_state s;                       /* static or global: a few KB */
    PREFIX_init(&s);
    PREFIX_reset(&s, first_desired_um);
    every loop cycle:  reference_um = PREFIX_step(&s, newest_desired_um);

The reference returned at cycle t belongs to desired sample t − PREFIX_PREVIEW
(see :func:`~piezotrack.deploy.streaming.preview_samples`). Each accepted
desired sample first goes through the model's input filter (the FIR of
``PREFIX_FILTER_TAPS`` taps the network was trained behind, a ring of the
last ``PREFIX_FILTER_TAPS`` samples stored twice so that the dot product runs
over one contiguous stretch), as in the Python step; the preview includes
its half-length ``PREFIX_FILTER_HALF``. A model file made before the FIR
input filter cannot be exported
(:func:`~piezotrack.deploy.streaming.check_streamable`).

Faults, as in the Python step (:mod:`piezotrack.deploy.streaming`): a desired
sample that is not finite or lies outside ``PREFIX_ACCEPT_MIN …
PREFIX_ACCEPT_MAX`` (the stroke widened by one span each side, compared in
the code's precision: a double beyond float32's range arrives as ±inf) is
refused — replaced by the last accepted sample, counted in ``s.faults``,
flagged in ``s.last_fault`` for that step. Clamps send NaN to a bound; a
non-finite network output holds the previous correction and restarts the
recurrent state, a non-finite reference holds the previous output (counted in
``s.internal_faults`` / ``s.last_internal_fault``). The returned reference is
always finite, inside the stroke and, except for the first real output,
within ``PREFIX_MAX_STEP`` of the previous one. The code refuses to compile
with ``-ffinite-math-only`` (part of ``-ffast-math``), which would drop the checks.

Schedule: the reference at the cycle a network step starts uses the new
correction with weight 0, so a recurrent network's step is worked off over
the first cycles of its period (:func:`rnn_schedule`): layer 0 in the cycle it
starts, the upper layer(s) and the correction in the next, and the recurrent
products W_hh·h for the next step in the cycles after that. Layer 0's input
product is prepared a period ahead: all features but the one or two that need
the newest sample (the last velocity and acceleration; the last position
without differences) are known from the positions already in the buffer, so
b + W_ih·x over them runs in the spare cycles of the previous period (and at
reset), and the cycle that starts the step only adds the newest sample's
columns. With the 2 × 64 LSTM at D = 10 the two busy cycles carry one
activation pass and half of layer 1's input product each; the other eight
share the prepared product and the recurrent ones. The outputs are the same
as running it all at once.

Layout for speed without ``-ffast-math``: every fully connected product
y = b + W·x is an *axpy* over the inputs — for each input k, ``y[i] +=
W[k][i] * x[k]`` over all rows i — with the weights stored transposed
(input-major, ``W[k*ROWS + i]``, rows zero-padded to a multiple of 16). Each
row's sum is accumulated in plain input order (layer 0: the prepared
features, then the newest sample's), so the inner loop is an element-wise
multiply-add over independent rows that compilers vectorise at ``-O2``
without re-associating anything; four inputs are taken per pass to cut the
loads and stores of y. An LSTM's four gates are the rows of one product per
layer (PyTorch's i, f, g, o order), the input part W_ih·x and the recurrent
part W_hh·h stored as two such matrices (they run in different cycles).
The rows of the sigmoid gates i, f, o are stored halved (exact in binary), so
the gate loop takes one tanh of every row — sigmoid(x) = (1 + tanh(x/2))/2 —
in a single vectorised pass, then combines them. ``fma`` is used where
``<math.h>`` says it is fast (``FP_FAST_FMA[F]``, e.g. ``-march=native`` on
x86-64; define ``PREFIX_NO_FMA`` to disable). On AVX-512 targets GCC is asked
for 512-bit vectors (``#pragma GCC target``, GCC ≥ 8 only; define
``PREFIX_NO_WIDE_VECTORS`` to keep GCC's default 256-bit ones, e.g. where
512-bit code would lower the core's clock for the code around the step).
Activations are call- and branch-free so the gate loops vectorise too:
float32 uses a rational tanh (|error| ≤ :data:`TANH_ERROR_BOUND`, 4e-7; the
sigmoid through it ≤ :data:`SIGMOID_ERROR_BOUND`, 3e-7), float64 an exp by
Cody–Waite reduction and a degree-12 polynomial (~1 ulp; both ≤ 1e-15). Sizes
are macros or literals, arrays ``const``, pointers ``restrict``.
"""

from __future__ import annotations

import ctypes
import dataclasses
import hashlib
import logging
import os
import re
import shutil
import subprocess
import tempfile
import weakref
from pathlib import Path

import numpy as np

from piezotrack import __version__
from piezotrack.deploy.streaming import (
    accepted_range,
    check_streamable,
    difference_margin,
    position_buffer_length,
    preview_samples,
    stream_end_tail,
)
from piezotrack.errors import ConfigError
from piezotrack.io.atomic import atomic_write_text
from piezotrack.learn.features import interpolation_weights
from piezotrack.learn.model import WARMUP_STEPS, InverseModel

log = logging.getLogger(__name__)

DTYPES = {"float32": "float", "float64": "double"}
#: Rows per product block, by dtype (4 SSE / 2 AVX registers of accumulators).
#: Product rows are zero-padded to a multiple of this (16 floats = one AVX-512 register).
ROW_ALIGN = 16
#: Inputs per pass of a product's inner loop (the sums stay in input order).
UNROLL = 4
#: The feature computation and normalisation of one input, in multiply-adds of a
#: product (their divisions; measured on x86-64), for balancing the schedule.
FEATURE_COST = 64
#: Flags the tests compile the generated code with.
STRICT_FLAGS = ("-O2", "-std=c99", "-Wall", "-Wextra", "-pedantic", "-Werror")


@dataclasses.dataclass(frozen=True)
class CSources:
    """Generated code.

    Attributes
    ----------
    prefix : str
        Prefix of every public name (``<prefix>_step``, ``<PREFIX>_PREVIEW``).
    header, source : str
        Text of ``<prefix>.h`` and ``<prefix>.c``.
    """

    prefix: str
    header: str
    source: str


#: Proven-by-test bounds on |approximation - exact| of the generated activations
#: (tests/deploy/test_c_activations.py checks them over a dense grid).
TANH_ERROR_BOUND = {"float32": 4e-7, "float64": 1e-15}
SIGMOID_ERROR_BOUND = {"float32": 3e-7, "float64": 1e-15}

# Vectorisable sigmoid and tanh: no calls and no branches, so compilers
# vectorise the gate loops at -O2 without -ffast-math.
# float: a rational tanh (cheaper than an exp and a division) and
# sigmoid(x) = (1 + tanh(x/2)) / 2; |error| <= 4e-7 and 3e-7 (a few ulp of 1).
# double (kept near-exact): e^v for v <= 0 by Cody-Waite reduction
# (v = k ln2 + r), a Taylor polynomial in r of degree 12 (~1 ulp) and 2^k built
# in the exponent bits. The clamp bound is written as "c + 0 * x" so that
# compilers do not split the clamp into a branch with a constant-folded tail
# (which stops vectorisation).
_MATH = {
    "float32": """\
typedef char PFX_check_sizes[(sizeof(unsigned int) == 4 && sizeof(float) == 4) ? 1 : -1];

#if defined(FP_FAST_FMAF) && !defined(PFXU_NO_FMA)
#define PFXU_MADD(a, b, c) fmaf(a, b, c)
#else
#define PFXU_MADD(a, b, c) ((a) * (b) + (c))
#endif

/* tanh by a rational function (odd degree-13 over even degree-6 polynomial, the
 * coefficients of Eigen's fast float tanh) on |x| <= 7.9053 (where float tanh is 1);
 * no calls, no branches, so the gate loops vectorise. |error| <= 4e-7, checked over a
 * dense grid by the tests (TANH_ERROR_BOUND in piezotrack.deploy.c_export). */
static inline PFX_real PFX_tanh(PFX_real x)
{
    PFX_real a = fabsf(x), lim = 7.90531110763549805f + 0.0f * x, x2, p, q;
    a = a > lim ? lim : a;  /* odd: work on |x|, clamped where float tanh is 1 */
    x2 = a * a;
    p = PFXU_MADD(x2, -2.76076847742355e-16f, 2.00018790482477e-13f);
    p = PFXU_MADD(p, x2, -8.60467152213735e-11f);
    p = PFXU_MADD(p, x2, 5.12229709037114e-08f);
    p = PFXU_MADD(p, x2, 1.48572235717979e-05f);
    p = PFXU_MADD(p, x2, 6.37261928875436e-04f);
    p = PFXU_MADD(p, x2, 4.89352455891786e-03f);
    p = p * a;
    q = PFXU_MADD(x2, 1.19825839466702e-06f, 1.18534705686654e-04f);
    q = PFXU_MADD(q, x2, 2.26843463243900e-03f);
    q = PFXU_MADD(q, x2, 4.89352518554385e-03f);
    return copysignf(p / q, x);
}

/* sigmoid(x) = (1 + tanh(x / 2)) / 2: |error| <= 3e-7 */
static inline PFX_real PFX_sigmoid(PFX_real x)
{
    return 0.5f + 0.5f * PFX_tanh(0.5f * x);
}
""",
    "float64": """\
typedef char PFX_check_sizes[(sizeof(unsigned long long) == 8 && sizeof(double) == 8) ? 1 : -1];

#if defined(FP_FAST_FMA) && !defined(PFXU_NO_FMA)
#define PFXU_MADD(a, b, c) fma(a, b, c)
#else
#define PFXU_MADD(a, b, c) ((a) * (b) + (c))
#endif

/* e^v for -708 <= v <= 0 */
static inline PFX_real PFX_exp_neg(PFX_real v)
{
    PFX_real t, k, r, p;
    unsigned long long bits;
    t = v * 1.4426950408889634 + 6755399441055744.0;  /* 1.5 * 2^52 */
    k = t - 6755399441055744.0;
    r = v - k * 6.93147180369123816490e-01;
    r = r - k * 1.90821492927058770002e-10;
    p = 1.0 + r * (1.0 + r * (0.5 + r * (1.0 / 6 + r * (1.0 / 24 + r * (1.0 / 120
        + r * (1.0 / 720 + r * (1.0 / 5040 + r * (1.0 / 40320 + r * (1.0 / 362880
        + r * (1.0 / 3628800 + r * (1.0 / 39916800 + r * (1.0 / 479001600))))))))))));
    memcpy(&bits, &t, sizeof bits);
    bits = (bits - 0x4338000000000000ull + 1023ull) << 52;  /* 2^k */
    memcpy(&t, &bits, sizeof bits);
    return p * t;
}

static inline PFX_real PFX_sigmoid(PFX_real x)
{
    PFX_real a = fabs(x), lim = 708.0 + 0.0 * x, e;
    a = a > lim ? lim : a;
    e = PFX_exp_neg(-a);
    return 0.5 + copysign((1 - e) / (2 * (1 + e)), x);
}

static inline PFX_real PFX_tanh(PFX_real x)
{
    PFX_real a = fabs(x), lim = 354.0 + 0.0 * x, e;
    a = a > lim ? lim : a;
    e = PFX_exp_neg(-2 * a);
    return copysign((1 - e) / (1 + e), x);
}
""",
}


def _literals(values: np.ndarray, dtype: str) -> str:
    values = np.asarray(values, dtype=np.float64).ravel()
    if not np.isfinite(values).all():
        raise ConfigError("the model holds NaN or inf weights or constants; it cannot be exported")
    if dtype == "float32":
        items = [str(v) + "f" for v in values.astype(np.float32)]
    else:
        items = [repr(float(v)) for v in values]
    lines = [", ".join(items[i : i + 8]) for i in range(0, len(items), 8)]
    return "    " + ",\n    ".join(lines)


def _scalar(value: float, dtype: str) -> str:
    return _literals(np.array([value]), dtype).strip()


def _transposed(w: np.ndarray, rows: int) -> np.ndarray:
    """(N, K) row-major weights -> (K, rows) input-major, zero-padded rows, flat."""
    n, k = w.shape
    out = np.zeros((k, rows))
    out[:, :n] = w.T
    return out.ravel()


def _padded(n: int) -> int:
    return -(-n // ROW_ALIGN) * ROW_ALIGN


def _pad(b: np.ndarray, rows: int) -> np.ndarray:
    out = np.zeros(rows)
    out[: b.size] = b
    return out


def _check_prefix(prefix: str) -> str:
    if not prefix.isidentifier() or not prefix.isascii() or prefix.startswith("_"):
        raise ConfigError(f"prefix must be a C identifier (letters, digits, _), got {prefix!r}")
    return prefix


class _Emitter:
    def __init__(self, prefix: str, dtype: str) -> None:
        self.p, self.P, self.dtype = prefix, prefix.upper(), dtype
        self.arrays: list[str] = []

    def array(self, name: str, values: np.ndarray) -> str:
        full = f"{self.p}_{name}"
        values = np.asarray(values, dtype=np.float64).ravel()
        self.arrays.append(
            f"static const {self.p}_real {full}[{values.size}] = {{\n{_literals(values, self.dtype)}\n}};\n"
        )
        return full

    def bias(self, y: str, b: str, rows: int, lo: int = 0, hi: int | None = None) -> list[str]:
        hi = rows if hi is None else hi
        return [f"    for (i = {lo}; i < {hi}; i++) {y}[i] = {b}[i];"]

    def accumulate(
        self, y: str, w: str, offset: int, x: str, k_len: int, rows: int, lo: int = 0, hi: int | None = None
    ) -> list[str]:
        """``y[lo..hi) += W[offset + k*rows + i] * x[k]`` over k, in order of k."""
        p, P = self.p, self.P
        hi = rows if hi is None else hi
        full = k_len - k_len % UNROLL
        lines = []
        if full:
            expr = f"{y}[i]"
            for u in range(UNROLL):
                expr = f"{P}_MADD(w{u}[i], x{u}, {expr})"
            xs = ", ".join(f"x{u} = {x}[k + {u}]" for u in range(UNROLL))
            lines += [
                f"    for (k = 0; k < {full}; k += {UNROLL}) {{",
                f"        const {p}_real {xs};",
                f"        const {p}_real *restrict w0 = {w} + {offset} + (long)k * {rows};",
            ]
            lines += [f"        const {p}_real *restrict w{u} = w{u - 1} + {rows};" for u in range(1, UNROLL)]
            lines += [f"        for (i = {lo}; i < {hi}; i++)", f"            {y}[i] = {expr};", "    }"]
        if k_len > full:
            lines += [
                f"    for (k = {full}; k < {k_len}; k++) {{",
                f"        const {p}_real xk = {x}[k];",
                f"        const {p}_real *restrict wk = {w} + {offset} + (long)k * {rows};",
                f"        for (i = {lo}; i < {hi}; i++) {y}[i] = {P}_MADD(wk[i], xk, {y}[i]);",
                "    }",
            ]
        return lines

    def dot(self, w: str, bias: float, x: str, n: int) -> list[str]:
        """``acc = bias + w . x`` with four interleaved partial sums."""
        p = self.p
        lines = ["    {", f"        {p}_real a0 = 0, a1 = 0, a2 = 0, a3 = 0;"]
        full = n - n % 4
        if full:
            lines += [
                f"        for (i = 0; i < {full}; i += 4) {{",
                f"            a0 += {w}[i] * {x}[i];",
                f"            a1 += {w}[i + 1] * {x}[i + 1];",
                f"            a2 += {w}[i + 2] * {x}[i + 2];",
                f"            a3 += {w}[i + 3] * {x}[i + 3];",
                "        }",
            ]
        for i in range(full, n):
            lines.append(f"        a{i - full} += {w}[{i}] * {x}[{i}];")
        lines += [f"        acc = {_scalar(bias, self.dtype)} + ((a0 + a1) + (a2 + a3));", "    }"]
        return lines


def rnn_schedule(
    layers: int, decimation: int, *, n_inputs: int = 0, hidden: int = 0, rows: int = 0
) -> list[list[tuple[str, int, int, int]]]:
    """Which parts of one recurrent network step run in which loop cycle of its period.

    The reference at the cycle a network step starts (phase 0) uses the new
    correction with weight r/D = 0, so the step only has to be complete before
    the output of phase 1. Parts are ``("input", l, lo, hi)`` (gate rows
    lo … hi − 1 of b + W_ih·x for layer l; for layer 0 only the columns of
    the features that need the newest sample, see below), ``("act", l, 0,
    rows)`` (layer l's gates and new state), ``("head", -1, 0, 0)`` (the
    correction), ``("recur", l, lo, hi)`` (rows of W_hh·h_l for the next step,
    which needs only this step's h_l) and ``("pre", 0, lo, hi)`` (rows of
    b + W_ih·x of layer 0 for the *next* step over the features that do not
    need its newest sample — all but one or two — computed from the positions
    already in the buffer; the part with lo = 0 computes those features).
    The ``pre`` parts run in every period once the model is warm, whether or
    not a network step is being worked off, so the period before the first
    network step prepares it too.

    With D ≥ 3 the layers and the head run in phases 0 and 1 — with two layers
    and the sizes given, layer 1's input product is split between them so the
    two phases carry about the same number of multiply-adds — and the ``pre``
    and recurrent products, cut into row blocks, are spread in order over
    phases 2 … D − 1 so that each phase carries about the same number of
    multiply-adds. With D = 2 each layer's recurrent product follows it and
    ``pre`` ends phase 1; with D = 1 everything runs in phase 0.

    Returns
    -------
    list of lists of (str, int, int, int)
        Per phase 0 … (at most) D − 1, the parts in order.

    Examples
    --------
    >>> [len(phase) for phase in rnn_schedule(2, 10, n_inputs=34, hidden=64, rows=256)]
    [3, 3, 1, 2, 1, 1, 1, 1, 1, 1]
    >>> rnn_schedule(2, 10, n_inputs=34, hidden=64, rows=256)[0]
    [('input', 0, 0, 256), ('act', 0, 0, 256), ('input', 1, 0, 128)]
    """
    rows = rows or ROW_ALIGN
    layer = [[("input", i, 0, rows), ("act", i, 0, rows)] for i in range(layers)]
    head = [("head", -1, 0, 0)]
    whole_pre = [("pre", 0, 0, rows)]
    whole_recur = [("recur", i, 0, rows) for i in range(layers)]
    if decimation == 1:
        return [[x for part in layer for x in part] + head + whole_recur + whole_pre]
    first = (layers + 1) // 2
    if decimation == 2:
        return [
            [x for i in range(first) for x in layer[i] + [whole_recur[i]]],
            [x for i in range(first, layers) for x in layer[i]] + head + whole_recur[first:] + whole_pre,
        ]
    if layers == 2 and hidden:  # balance layer 1's input product over phases 0 and 1
        # phase 0: layer 0's newest-sample columns (about 2 x rows); phase 1: the head
        # (about 4 x (hidden + n_inputs), its dots are not vectorised)
        work0, work1 = 2 * rows, 4 * (hidden + n_inputs)
        split = round((hidden * rows + work1 - work0) / (2 * hidden) / ROW_ALIGN) * ROW_ALIGN
        split = min(max(split, 0), rows)
    else:
        split = 0
    if split:
        phases = [layer[0] + [("input", 1, 0, split)], [("input", 1, split, rows), ("act", 1, 0, rows)] + head]
    else:
        phases = [
            [x for i in range(first) for x in layer[i]],
            [x for i in range(first, layers) for x in layer[i]] + head,
        ]
    # the rest, in row blocks of about equal size, spread in order over phases 2 .. D-1
    spare = decimation - 2
    pieces = max(1, min(rows // ROW_ALIGN, -(-spare // (layers + 1))))
    cuts = sorted({round(j * rows / pieces / ROW_ALIGN) * ROW_ALIGN for j in range(pieces)} | {rows})
    blocks = list(zip(cuts[:-1], cuts[1:], strict=True))
    k_pre = n_inputs or hidden or 1
    items = [(("pre", 0, lo, hi), (hi - lo) * k_pre + (FEATURE_COST * k_pre if lo == 0 else 0)) for lo, hi in blocks]
    items += [(("recur", i, lo, hi), (hi - lo) * (hidden or k_pre)) for i in range(layers) for lo, hi in blocks]
    rest: list[list[tuple[str, int, int, int]]] = [[] for _ in range(spare)]
    left, phase, load = sum(c for _, c in items), 0, 0
    for part, cost in items:  # a new phase once this one holds its share of what is left
        if rest[phase] and phase < spare - 1 and load + cost / 2 > left / (spare - phase):
            phase, left, load = phase + 1, left - load, 0
        rest[phase].append(part)
        load += cost
    return phases + [p for p in rest if p]


def _late_features(spec) -> list[int]:
    """Indices of the features that need the newest position of the buffer.

    Position j of the window is ``q[e + j]``; velocities and accelerations
    also use ``q[e + j ± 1]``, so with e = 1 only the last velocity (and
    acceleration) needs the newest sample ``q[N − 1]``, with e = 0 only the
    last position.
    """
    e, w = difference_margin(spec), spec.window
    newest = position_buffer_length(spec) - 1
    return [c * w + j for c in range(spec.channels) for j in range(w) if e + j + (1 if c else 0) == newest]


def _runs(indices: list[int]) -> list[tuple[int, int]]:
    """Sorted indices as contiguous [start, stop) runs."""
    out: list[tuple[int, int]] = []
    for i in indices:
        if out and out[-1][1] == i:
            out[-1] = (out[-1][0], i + 1)
        else:
            out.append((i, i + 1))
    return out


def _loop(lo: int, hi: int, body: str) -> str:
    """``for (i = lo; i < hi; i++) body`` on one line, or body with i = lo if hi = lo + 1."""
    if hi == lo + 1:
        return "    " + re.sub(r"\bi\b", str(lo), body)
    return f"    for (i = {lo}; i < {hi}; i++) {body}"


def _feature_function(spec, p: str, P: str, name: str, offset: int, indices: list[int], note: str) -> str:
    """C function computing the raw features ``indices`` from ``s->positions + offset``
    and normalising them into ``s->z`` (same arithmetic as the whole feature vector)."""
    e, w = difference_margin(spec), spec.window
    lines = [
        f"/* {note} */",
        f"static void {p}_{name}({p}_state *restrict s)",
        "{",
        f"    const {p}_real *q = s->positions + {offset};",
        "    int i;",
    ]
    for start, stop in _runs(indices):
        for c in range(spec.channels):  # a run may cross channels
            lo, hi = max(start, c * w), min(stop, (c + 1) * w)
            if lo >= hi:
                continue
            j = lo - c * w
            if c == 0:
                expr = f"q[{e} + i]"
            elif c == 1:
                expr = f"(q[{e + 1} + i] - q[{e - 1} + i]) / {P}_TWO_DT_M"
            else:
                expr = f"(q[{e + 1} + i] - 2 * q[{e} + i] + q[{e - 1} + i]) / {P}_DT_M_SQUARED"
            lines.append(_loop(j, j + hi - lo, f"s->features[{c * w} + i] = {expr};"))
        lines.append(_loop(start, stop, f"s->z[i] = (s->features[i] - {p}_in_mean[i]) / {p}_in_std[i];"))
    if not any("for (i" in line for line in lines):
        lines.remove("    int i;")
    lines.append("}")
    return "\n".join(lines)


def _network_code(model: InverseModel, em: _Emitter) -> tuple[str, str, str]:
    """(state members, C functions, size macros) for the network.

    Defines ``PREFIX_clear(s)`` (recurrent state to rest) and either
    ``PREFIX_work(s, r)`` (recurrent networks: the part of the network step
    scheduled in phase r, see :func:`rnn_schedule`; returns 1 when the
    correction is stored, see ``PREFIX_store``) or ``PREFIX_network(s)`` (NARX: the whole
    step, returning the correction).
    """
    net = model.network
    spec = model.spec
    sd = {k: v.detach().cpu().double().numpy() for k, v in net.state_dict().items()}
    p, P = em.p, em.P
    n_in = net.n_inputs
    e, n = difference_margin(spec), spec.past
    macros = []
    members = [f"    {p}_real z[{P}_N_INPUTS];        /* normalised features */"]
    correction = (
        "    return o;"
        if spec.target == "correction"
        else f"    return o - s->positions[{e + n}];  /* the network predicts the reference */"
    )
    funcs = []
    HALF = "0.5f" if em.dtype == "float32" else "0.5"
    if net.kind in ("lstm", "gru"):
        H, L = net.hidden, net.layers
        lstm = net.kind == "lstm"
        macros += [f"#define {P}_HIDDEN {H}", f"#define {P}_LAYERS {L}"]
        rows = _padded((4 if lstm else 3) * H)
        members.append(f"    {p}_real h[{P}_LAYERS][{P}_HIDDEN];  /* hidden state */")
        if lstm:
            members.append(f"    {p}_real c[{P}_LAYERS][{P}_HIDDEN];  /* cell state */")
        what = "W_hh h" if lstm else "b_hh + W_hh h"
        members += [
            f"    {p}_real rec[{P}_LAYERS][{rows}];  /* {what} of the last step, per layer */",
            f"    {p}_real gates[{P}_LAYERS][{rows}];  /* gate pre-activations; layer 0's "
            "holds the prepared part of the next step between steps */",
            "    int stage;                /* 1 while a network step is being worked off */",
        ]
        sched = rnn_schedule(L, spec.decimation, n_inputs=n_in, hidden=H, rows=rows)
        late = _late_features(spec)
        early = [k for k in range(n_in) if k not in late]
        funcs.append(
            _feature_function(
                spec,
                p,
                P,
                "features_next",
                1,
                early,
                "Features of the next step that do not need its newest sample (all but "
                f"{len(late)}), from the positions already in the buffer, normalised into s->z.",
            )
        )
        funcs.append(
            _feature_function(
                spec,
                p,
                P,
                "features_late",
                0,
                late,
                "The features of this step that need its newest sample, normalised into s->z.",
            )
        )
        # LSTM: rows i, f, o (PyTorch order i, f, g, o) are stored halved (exact in binary),
        # so the gate loop takes tanh of every row once and sigmoid(x) = (1 + tanh(x/2)) / 2
        half = np.ones(rows)
        if lstm:
            half[: 2 * H] = half[3 * H : 4 * H] = 0.5
        names = {}
        for layer in range(L):
            w_ih, w_hh = sd[f"rnn.weight_ih_l{layer}"], sd[f"rnn.weight_hh_l{layer}"]
            b_ih, b_hh = sd[f"rnn.bias_ih_l{layer}"], sd[f"rnn.bias_hh_l{layer}"]
            k_in = n_in if layer == 0 else H
            src = "s->z" if layer == 0 else f"s->h[{layer - 1}]"
            wx = em.array(f"l{layer}_wx", _transposed(w_ih * half[: w_ih.shape[0], None], rows))
            wh = em.array(f"l{layer}_wh", _transposed(w_hh * half[: w_hh.shape[0], None], rows))
            rec, g = f"s->rec[{layer}]", f"s->gates[{layer}]"
            if lstm:
                bx = em.array(f"l{layer}_b", _pad(b_ih + b_hh, rows) * half)
                bh = None
                gate_body = [
                    f"    for (i = 0; i < {rows}; i++) {g}[i] = {p}_tanh({g}[i] + {rec}[i]);",
                    f"    for (i = 0; i < {P}_HIDDEN; i++) {{",
                    f"        const {p}_real ig = {HALF} + {HALF} * {g}[i];",
                    f"        const {p}_real fg = {HALF} + {HALF} * {g}[{H} + i];",
                    f"        const {p}_real gg = {g}[{2 * H} + i];",
                    f"        const {p}_real og = {HALF} + {HALF} * {g}[{3 * H} + i];",
                    f"        s->c[{layer}][i] = fg * s->c[{layer}][i] + ig * gg;",
                    f"        s->h[{layer}][i] = og * {p}_tanh(s->c[{layer}][i]);",
                    "    }",
                ]
                title = f"LSTM layer {layer}: gates = (b + W_ih x) + W_hh h, rows i, f, g, o (i, f, o halved)"
            else:
                bx = em.array(f"l{layer}_bi", _pad(b_ih, rows))
                bh = em.array(f"l{layer}_bh", _pad(b_hh, rows))
                gate_body = [
                    f"    for (i = 0; i < {P}_HIDDEN; i++) {{",
                    f"        const {p}_real rg = {p}_sigmoid({g}[i] + {rec}[i]);",
                    f"        const {p}_real zg = {p}_sigmoid({g}[{H} + i] + {rec}[{H} + i]);",
                    f"        const {p}_real ng = {p}_tanh({g}[{2 * H} + i] + rg * {rec}[{2 * H} + i]);",
                    f"        s->h[{layer}][i] = (1 - zg) * ng + zg * s->h[{layer}][i];",
                    "    }",
                ]
                title = f"GRU layer {layer}: gi = b_ih + W_ih x, gh = b_hh + W_hh h, rows r, z, n"
            name = f"{p}_act{layer}"
            names[("act", layer, 0, rows)] = name
            funcs.append(
                "\n".join(
                    [
                        f"/* {title}: the gates and the new state */",
                        f"static void {name}({p}_state *restrict s)",
                        "{",
                        "    int i;",
                        *gate_body,
                        "}",
                    ]
                )
            )
            for kind, lo, hi in sorted(
                {
                    (kind, lo, hi)
                    for phase in sched
                    for kind, i, lo, hi in phase
                    if i == layer and kind in ("input", "recur", "pre")
                }
            ):
                name = f"{p}_{kind}{layer}_{lo}_{hi}"
                names[(kind, layer, lo, hi)] = name
                decl = "    int i, k;"
                if kind == "input" and layer == 0:  # the prepared rows + the newest-sample columns
                    body = [f"    {p}_features_late(s);"]
                    for start, stop in _runs(late):
                        body += em.accumulate(g, wx, start * rows, f"(s->z + {start})", stop - start, rows, lo, hi)
                    note = (
                        f"gate rows {lo}..{hi - 1} of layer 0: the prepared b + W_ih x "
                        "plus the columns of the newest sample's features"
                    )
                elif kind == "input":
                    body = [*em.bias(g, bx, rows, lo, hi), *em.accumulate(g, wx, 0, src, k_in, rows, lo, hi)]
                    note = f"gate rows {lo}..{hi - 1} of layer {layer}: b + W_ih x"
                elif kind == "pre":
                    body = [f"    {p}_features_next(s);"] if lo == 0 else []
                    body += em.bias(g, bx, rows, lo, hi)
                    for start, stop in _runs(early):
                        body += em.accumulate(g, wx, start * rows, f"(s->z + {start})", stop - start, rows, lo, hi)
                    note = (
                        f"gate rows {lo}..{hi - 1} of layer 0 for the next step: b + W_ih x "
                        "over the features that do not need its newest sample"
                    )
                else:
                    init = (
                        em.bias(rec, bh, rows, lo, hi)
                        if bh is not None
                        else [f"    for (i = {lo}; i < {hi}; i++) {rec}[i] = 0;"]
                    )
                    body = [*init, *em.accumulate(rec, wh, 0, f"s->h[{layer}]", H, rows, lo, hi)]
                    note = f"rows {lo}..{hi - 1} of {what} for layer {layer}'s next step"
                if not any("for (k" in line for line in body):
                    decl = "    int i;"
                funcs.append(
                    "\n".join([f"/* {note} */", f"static void {name}({p}_state *restrict s)", "{", decl, *body, "}"])
                )
        head_w = em.array("head_w", sd["head.weight"])
        head = [f"static {p}_real {p}_head({p}_state *restrict s)", "{", f"    {p}_real acc, o;", "    int i;"]
        if "skip.weight" in sd:  # linear path from the normalised input, added to the head
            skip_w = em.array("skip_w", sd["skip.weight"])
            head += em.dot(skip_w, float(sd["skip.bias"][0]), "s->z", n_in)
            head.append("    o = acc;")
            head += em.dot(head_w, float(sd["head.bias"][0]), f"s->h[{L - 1}]", H)
            head.append("    acc += o;")
        else:
            head += em.dot(head_w, float(sd["head.bias"][0]), f"s->h[{L - 1}]", H)
        head += [f"    o = acc * {P}_OUT_STD + {P}_OUT_MEAN;", correction, "}"]
        if not any("for (i" in line for line in head):  # tiny sizes: the dots are unrolled
            head.remove("    int i;")
        funcs.append("\n".join(head))
        clear = [f"static void {p}_clear({p}_state *s)", "{", "    memset(s->h, 0, sizeof s->h);"]
        if lstm:
            clear.append("    memset(s->c, 0, sizeof s->c);")
        clear += [f"    {names[part]}(s);" for phase in sched for part in phase if part[0] == "recur"] + ["}"]
        funcs.append("\n".join(clear))
        work = [
            "/* Phase r of a network step (see rnn_schedule); 1 when the newest correction is stored. */",
            f"static int {p}_work({p}_state *s, int r)",
            "{",
            "    switch (r) {",
        ]
        prepare = [
            "/* Phase r's share of preparing layer 0 of the next network step (see\n"
            " * rnn_schedule); runs in every period once the model is warm. */",
            f"static void {p}_prepare({p}_state *s, int r)",
            "{",
            "    switch (r) {",
        ]
        for r, parts in enumerate(sched):
            work.append(f"    case {r}:")
            pre = [part for part in parts if part[0] == "pre"]
            if pre:
                prepare += [f"    case {r}:", *[f"        {names[part]}(s);" for part in pre], "        break;"]
            for part in parts:
                if part[0] == "pre":
                    continue
                if part[0] != "head":
                    work.append(f"        {names[part]}(s);")
                else:
                    work += [
                        "        {",
                        f"            {p}_real c = {p}_head(s);",
                        "            if (!isfinite(c)) {  /* hold the correction, restart the state */",
                        f"                {p}_clear(s);",
                        "                s->internal_faults++;",
                        "                s->last_internal_fault = 1;",
                        f"                c = s->corr[{P}_TAPS - 2];",
                        "            }",
                        f"            {p}_store(s, c);",
                        "        }",
                    ]
            if r == len(sched) - 1:
                work.append("        s->stage = 0;")
            work.append("        break;")
        done_phase = next(r for r, parts in enumerate(sched) if ("head", -1, 0, 0) in parts)
        work += ["    default:", "        break;", "    }", f"    return r == {done_phase};", "}"]
        prepare += ["    default:", "        break;", "    }", "}"]
        funcs.append("\n".join(work))
        funcs.append("\n".join(prepare))
    else:
        sizes = net.hidden_sizes
        funcs.append(
            _feature_function(
                spec, p, P, "features", 0, list(range(n_in)), "Features of the newest window, normalised into s->z."
            )
        )
        macros.append(f"#define {P}_MLP_LAYERS {len(sizes)}")
        width, src, max_rows = n_in, "s->z", 0
        linears = [m for m in net.mlp if hasattr(m, "weight")]
        body = [
            f"static {p}_real {p}_network({p}_state *restrict s)",
            "{",
            f"    {p}_real acc, o;",
            "    int i, k;" if sizes else "    int i;",
            f"    {p}_features(s);",
        ]
        for index, (size, lin) in enumerate(zip(sizes, linears, strict=False)):
            rows = _padded(size)
            weight = lin.weight.detach().cpu().double().numpy()
            wn = em.array(f"mlp{index}_w", _transposed(weight, rows))
            bn = em.array(f"mlp{index}_b", _pad(lin.bias.detach().cpu().double().numpy(), rows))
            dst = f"s->act{index % 2}"
            max_rows = max(max_rows, rows)
            body.append(f"    /* NARX layer {index}: tanh(b + W x), {size} units (+ zero padding) */")
            body += em.bias(dst, bn, rows)
            body += em.accumulate(dst, wn, 0, src, width, rows)
            body.append(f"    for (i = 0; i < {rows}; i++) {dst}[i] = {p}_tanh({dst}[i]);")
            width, src = size, dst
        last = linears[-1]
        out_w = em.array("out_w", last.weight.detach().cpu().double().numpy())
        if max_rows:  # the linear inverse (no hidden layer) needs no scratch
            members += [
                f"    {p}_real act0[{max_rows}];  /* activations (scratch) */",
                f"    {p}_real act1[{max_rows}];",
            ]
        body += em.dot(out_w, float(last.bias.detach()[0]), src, width)
        body += [f"    o = acc * {P}_OUT_STD + {P}_OUT_MEAN;", correction, "}"]
        funcs.append("\n".join(body))
        funcs.append(f"static void {p}_clear({p}_state *s)\n{{\n    (void)s;  /* stateless */\n}}")
    return "\n".join(members), "\n\n".join(funcs) + "\n", "\n".join(macros)


def generate_c(model: InverseModel, *, prefix: str = "pzcomp", dtype: str = "float32") -> CSources:
    """C99 source of the streaming compensator for ``model``.

    Parameters
    ----------
    model : InverseModel
    prefix : str
        C identifier prefixed to every public name and used as the file stem.
    dtype : {"float32", "float64"}
        Precision of every computation and of the stored weights.

    Returns
    -------
    CSources
    """
    if dtype not in DTYPES:
        raise ConfigError(f"dtype must be one of {', '.join(DTYPES)}, got {dtype!r}")
    p = _check_prefix(prefix)
    P = p.upper()
    spec = model.spec.validate()
    check_streamable(model)
    n_taps, half = len(spec.input_filter), spec.filter_half
    net = model.network
    ctype = DTYPES[dtype]
    em = _Emitter(p, dtype)
    em.array("in_mean", net.in_mean.detach().cpu().double().numpy())
    em.array("in_std", net.in_std.detach().cpu().double().numpy())
    weights = interpolation_weights(spec.interpolation, spec.decimation)  # (D, taps)
    taps = weights.shape[1]
    em.array("interp_w", weights)
    if n_taps:
        em.array("filter_taps", np.asarray(spec.input_filter))
    members, network_funcs, net_macros = _network_code(model, em)
    e, w = difference_margin(spec), spec.window
    dt_m = model.model_dt
    lo, hi = (float(v) for v in model.stroke_um)
    a_lo, a_hi = accepted_range((lo, hi))
    lit = lambda v: _scalar(v, dtype)  # noqa: E731
    if net.kind == "narx":  # the whole step in the cycle it starts
        start_network = "\n".join(
            [
                "            {",
                f"                {p}_real c = {p}_network(s);",
                "                if (!isfinite(c)) {  /* hold the correction */",
                "                    s->internal_faults++;",
                "                    s->last_internal_fault = 1;",
                f"                    c = s->corr[{P}_TAPS - 2];",
                "                }",
                f"                {p}_store(s, c);",
                "            }",
            ]
        )
        continue_network = ""
    else:  # worked off over the first cycles of the period (rnn_schedule)
        start_network = "            s->stage = 1;"
        continue_network = (
            f"    if (s->stage) {p}_work(s, r);\n    if (s->model_warm == 0) {p}_prepare(s, r);  /* the next step */\n"
        )
    # the recurrent state warmed up at rest, as the offline model does (WARMUP_STEPS network steps)
    warmup = (
        ""
        if net.kind == "narx"
        else "\n".join(
            [
                f"    for (i = 0; i < {WARMUP_STEPS}; i++) {{",
                "        int r;",
                f"        for (r = 0; r < {P}_DECIMATION; r++) {p}_prepare(s, r);",
                "        s->stage = 1;",
                f"        for (r = 0; s->stage && r < {P}_DECIMATION; r++) {p}_work(s, r);",
                "    }",
                f"    for (i = 0; i < {P}_DECIMATION; i++) {p}_prepare(s, i);  /* the first real step */",
                "    s->stage = 0;",
                "    memset(s->corr, 0, sizeof s->corr);",
                "    s->internal_faults = 0;",
                "    s->last_internal_fault = 0;",
                "",
            ]
        )
    )
    math = _MATH[dtype].replace("PFX_", f"{p}_").replace("PFXU_", f"{P}_")
    raw_members = raw_reset = raw_step = raw_lead = ""
    if n_taps:  # the input filter ahead of everything (streaming.StreamingCompensator.step)
        raw_members = "\n".join(
            [
                f"    {p}_real raw[2 * {P}_FILTER_TAPS];  /* last accepted desired samples, twice, um */",
                "    int raw_head;             /* ring position of the oldest raw sample */",
                "    int lead;                 /* real outputs left that belong to samples before the first */",
                "",
            ]
        )
        raw_reset = "\n".join(
            [f"    for (i = 0; i < 2 * {P}_FILTER_TAPS; i++) s->raw[i] = y0;", f"    s->lead = {P}_FILTER_HALF;", ""]
        )
        raw_step = "\n".join(
            [
                "    {  /* the input filter: the filtered desired sample t - FILTER_HALF */",
                "        int i, h = s->raw_head;",
                f"        {p}_real u = 0;",
                "        const " + f"{p}_real *x;",
                "        s->raw[h] = newest_desired;",
                f"        s->raw[h + {P}_FILTER_TAPS] = newest_desired;",
                f"        h = h + 1 < {P}_FILTER_TAPS ? h + 1 : 0;",
                "        s->raw_head = h;",
                "        x = s->raw + h;",
                f"        for (i = 0; i < {P}_FILTER_TAPS; i++) u += {p}_filter_taps[i] * x[i];",
                "        newest_desired = u;",
                "    }",
                "",
            ]
        )
        raw_lead = "\n".join(
            [
                "    if (s->lead > 0) {  /* the filtered trajectory moving before the first sample */",
                "        s->lead--;",
                "        return s->hold;",
                "    }",
                "",
            ]
        )
    kind_name = {"lstm": "LSTM", "gru": "GRU", "narx": "NARX"}[net.kind]
    shape = (
        f"{net.layers} x {net.hidden}"
        if net.kind != "narx"
        else " x ".join(str(h) for h in net.hidden_sizes) or "without hidden layers (the linear inverse)"
    )
    banner = (
        f"/* Generated by piezotrack {__version__}: streaming Closed-LSTM compensator.\n"
        f" * Network {kind_name} {shape}, features {spec.features!r} (past {spec.past}, "
        f"future {spec.future}), target {spec.target!r},\n"
        f" * loop {1 / model.loop_dt:g} Hz, model {1 / dt_m:g} Hz, {ctype} precision. "
        f"Do not edit; re-export instead. */\n"
    )
    header = f"""{banner}
#ifndef {P}_H
#define {P}_H

#ifdef __cplusplus
extern "C" {{
#endif

typedef {ctype} {p}_real;

#define {P}_LOOP_RATE_HZ {1 / model.loop_dt!r}
#define {P}_DECIMATION {spec.decimation}   /* loop cycles per network step */
#define {P}_PREVIEW {preview_samples(spec)}   /* P: output at cycle t is for desired sample t - P */
#define {P}_FILTER_TAPS {n_taps}   /* input filter: FIR taps at the loop rate (0: none) */
#define {P}_FILTER_HALF {half}   /* its half-length H, loop samples (part of the preview) */
#define {P}_CORE_PREVIEW ({P}_PREVIEW - {P}_FILTER_HALF)
#define {P}_PAST {spec.past}
#define {P}_FUTURE {spec.future}
#define {P}_CHANNELS {spec.channels}   /* 1 pos, 2 pos+vel, 3 pos+vel+acc */
#define {P}_WINDOW {w}
#define {P}_N_INPUTS {spec.n_inputs}
#define {P}_N_POSITIONS {position_buffer_length(spec)}
#define {P}_TAPS {taps}   /* model-rate corrections per loop sample ({spec.interpolation} interpolation) */
#define {P}_STROKE_MIN {lit(lo)}   /* the reference stays in STROKE_MIN .. STROKE_MAX, um */
#define {P}_STROKE_MAX {lit(hi)}
#define {P}_MAX_STEP {lit(model.rate_limit_um_s * model.loop_dt)}   /* um per loop cycle: the slew limit */
#define {P}_ACCEPT_MIN {lit(a_lo)}   /* desired samples outside ACCEPT_MIN .. ACCEPT_MAX */
#define {P}_ACCEPT_MAX {lit(a_hi)}   /* (or not finite) are refused, um */
{net_macros}

/* All memory of the compensator. Caller-owned; no field needs touching. */
typedef struct {{
    {p}_real desired[{P}_CORE_PREVIEW];   /* ring of the last P - H filtered desired samples, um */
{raw_members}    {p}_real positions[{P}_N_POSITIONS];  /* model-rate positions, oldest first, um */
    {p}_real features[{P}_N_INPUTS];      /* raw feature vector (scratch) */
{members}
    {p}_real corr[{P}_TAPS];  /* corrections the interpolation weighs, oldest first, um */
    int fill;                 /* 1 until the first network output fills every slot */
    {p}_real last;            /* previous output (slew limiter), um */
    {p}_real hold;            /* output while the preview fills, um */
    {p}_real newest;          /* last accepted desired sample, um */
    int head;                 /* ring position of desired sample t - P */
    int phase;                /* loop cycles since the last model-rate sample */
    int warm;                 /* cycles until the output is real (P at reset) */
    int model_warm;           /* model-rate samples until the network runs */
    unsigned long faults;     /* refused desired samples (non-finite or outside
                                 {P}_ACCEPT_MIN .. {P}_ACCEPT_MAX), each replaced by newest */
    int last_fault;           /* 1 if the latest step refused its input, else 0 */
    unsigned long internal_faults;  /* non-finite network outputs / references caught */
    int last_internal_fault;  /* 1 if the latest step caught one, else 0 */
}} {p}_state;

/* Zero the state and reset it at 0 um (clamped into the stroke). */
void {p}_init({p}_state *s);

/* Start at rest at initial_desired (um); returns 0, or -1 if it was refused (not
 * finite or outside ACCEPT_MIN .. ACCEPT_MAX: the state is then reset at it clamped
 * into the stroke, NaN at STROKE_MIN). */
int {p}_reset({p}_state *s, {p}_real initial_desired);

/* One loop cycle: take the newest desired sample (um), return the reference (um) for
 * desired sample t - {P}_PREVIEW. The network runs on every {P}_DECIMATION-th call.
 * A refused sample (not finite, or outside ACCEPT_MIN .. ACCEPT_MAX) is replaced by
 * the last accepted one and counted (faults, last_fault). The result is always
 * finite, inside the stroke and, except for the first real output, within
 * MAX_STEP of the previous one. Do not compile with -ffast-math / -ffinite-math-only. */
{p}_real {p}_step({p}_state *s, {p}_real newest_desired);

#ifdef __cplusplus
}}
#endif

#endif /* {P}_H */
"""
    source = f"""{banner}
#include <math.h>
#include <string.h>

#include "{p}.h"

#if defined(__FINITE_MATH_ONLY__) && __FINITE_MATH_ONLY__
#error "the fault checks need IEEE NaN/inf semantics: do not compile with -ffast-math or -ffinite-math-only"
#endif

/* GCC keeps to 256-bit vectors on AVX-512 targets (-march=native on such a CPU) unless
 * told otherwise; the step's products and gate loops run markedly faster with 512-bit
 * ones. Define {P}_NO_WIDE_VECTORS to keep GCC's default (e.g. where 512-bit code would
 * lower the clock of the core for the code around the step). */
#if defined(__GNUC__) && !defined(__clang__) && defined(__AVX512F__)
#if __GNUC__ >= 8 && !defined({P}_NO_WIDE_VECTORS)
#pragma GCC target("prefer-vector-width=512")
#endif
#endif

#define {P}_TWO_DT_M {lit(2 * dt_m)}   /* s */
#define {P}_DT_M_SQUARED {lit(dt_m**2)}   /* s^2 */
#define {P}_OUT_MEAN {lit(float(net.out_mean))}
#define {P}_OUT_STD {lit(float(net.out_std))}

{"".join(em.arrays)}
{math}
/* x limited to lo .. hi; NaN goes to lo, never through */
static {p}_real {p}_clamp({p}_real x, {p}_real lo, {p}_real hi)
{{
    return !(x >= lo) ? lo : (!(x <= hi) ? hi : x);
}}

/* Keep the newest network output c; the first one fills every slot
 * (offline takes c_m(j < 0) = c_m(0)). */
static void {p}_store({p}_state *s, {p}_real c)
{{
    int i;
    if (s->fill) {{
        for (i = 0; i < {P}_TAPS; i++) s->corr[i] = c;
        s->fill = 0;
    }} else {{
        s->corr[{P}_TAPS - 1] = c;
    }}
}}

{network_funcs}
void {p}_init({p}_state *s)
{{
    memset(s, 0, sizeof *s);
    {p}_reset(s, 0);
}}

int {p}_reset({p}_state *s, {p}_real initial_desired)
{{
    int i, status = 0;
    {p}_real y0 = initial_desired;
    if (!(y0 >= {P}_ACCEPT_MIN && y0 <= {P}_ACCEPT_MAX)) {{
        y0 = {p}_clamp(y0, {P}_STROKE_MIN, {P}_STROKE_MAX);
        status = -1;
    }}
    memset(s, 0, sizeof *s);
    {p}_clear(s);
    for (i = 0; i < {P}_CORE_PREVIEW; i++) s->desired[i] = y0;
{raw_reset}    for (i = 0; i < {P}_N_POSITIONS; i++) s->positions[i] = y0;
    s->hold = s->last = {p}_clamp(y0, {P}_STROKE_MIN, {P}_STROKE_MAX);
    s->newest = y0;
    s->warm = {P}_CORE_PREVIEW;
    s->model_warm = {P}_FUTURE + {e};
{warmup}    s->fill = 1;
    return status;
}}

{p}_real {p}_step({p}_state *s, {p}_real newest_desired)
{{
    {p}_real yd_old, value;
    int r;
    s->last_internal_fault = 0;
    if (newest_desired >= {P}_ACCEPT_MIN && newest_desired <= {P}_ACCEPT_MAX) {{
        s->last_fault = 0;
    }} else {{  /* NaN, inf or absurd: never let it into the buffers or the network */
        newest_desired = s->newest;
        s->faults++;
        s->last_fault = 1;
    }}
    s->newest = newest_desired;
{raw_step}    if (s->phase == 0) {{  /* a new model-rate sample: shift it in, maybe run the network */
        int i;
        for (i = 0; i < {P}_N_POSITIONS - 1; i++) s->positions[i] = s->positions[i + 1];
        s->positions[{P}_N_POSITIONS - 1] = newest_desired;
        if (s->model_warm > 0) {{
            s->model_warm--;
        }} else {{
            for (i = 0; i < {P}_TAPS - 1; i++) s->corr[i] = s->corr[i + 1];
{start_network}
        }}
    }}
    r = s->phase;
{continue_network}    s->phase = r + 1 < {P}_DECIMATION ? r + 1 : 0;
    yd_old = s->desired[s->head];
    s->desired[s->head] = newest_desired;
    s->head = s->head + 1 < {P}_CORE_PREVIEW ? s->head + 1 : 0;
    if (s->warm > 0) {{
        s->warm--;
        return s->hold;
    }}
    {{  /* the interpolated correction: row r of the weights (row 0 passes corr[j] through) */
        const {p}_real *w = {p}_interp_w + r * {P}_TAPS;
        {p}_real c = 0;
        int i;
        for (i = 0; i < {P}_TAPS; i++) c += w[i] * s->corr[i];
        value = yd_old + c;
    }}
    if (!isfinite(value)) {{  /* last line: cannot happen with finite corrections */
        value = s->last;
        s->internal_faults++;
        s->last_internal_fault = 1;
    }}
    value = {p}_clamp(value, {P}_STROKE_MIN, {P}_STROKE_MAX);
    if (s->warm == 0) {{  /* the first real output is not slew-limited (as offline) */
        s->warm = -1;
    }} else {{
        value = {p}_clamp(value, s->last - {P}_MAX_STEP, s->last + {P}_MAX_STEP);
    }}
    s->last = value;
{raw_lead}    return value;
}}
"""
    return CSources(p, header, source)


def export_c(
    model: InverseModel, out_dir: str | os.PathLike, *, prefix: str = "pzcomp", dtype: str = "float32"
) -> tuple[Path, Path]:
    """Write ``<prefix>.h`` and ``<prefix>.c`` into ``out_dir`` (each atomically).

    Returns
    -------
    (Path, Path)
        The header and the source.
    """
    code = generate_c(model, prefix=prefix, dtype=dtype)
    out = Path(out_dir)
    header, source = out / f"{code.prefix}.h", out / f"{code.prefix}.c"
    atomic_write_text(header, code.header)
    atomic_write_text(source, code.source)
    log.info("wrote %s and %s", header, source)
    return header, source


def find_c_compiler() -> str | None:
    """The system C compiler (``$CC``, ``cc``, ``gcc`` or ``clang``), or None."""
    for name in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


def compile_c(
    sources: list[Path],
    output: Path,
    *,
    flags: tuple[str, ...] = STRICT_FLAGS,
    shared: bool = False,
    extra: tuple[str, ...] = (),
) -> Path:
    """Compile C sources into an executable or shared library; raises on errors."""
    cc = find_c_compiler()
    if cc is None:
        raise ConfigError("no C compiler found (set CC or install cc/gcc/clang)")
    cmd = [cc, *flags, *extra, *(["-shared", "-fPIC"] if shared else []), *map(str, sources), "-o", str(output), "-lm"]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        raise ConfigError(f"C compilation failed ({' '.join(cmd)}):\n{done.stderr.strip()}")
    return output


_SHIM = """\
#include "{p}.h"

long {p}_shim_state_size(void) {{ return (long)sizeof({p}_state); }}

void {p}_shim_run(const double *desired, long n, long tail, double *out)
{{
    {p}_state s;
    long t;
    {p}_init(&s);
    {p}_reset(&s, ({p}_real)desired[0]);
    for (t = 0; t < n; t++) out[t] = (double){p}_step(&s, ({p}_real)desired[t]);
    for (t = 0; t < tail; t++) out[n + t] = (double){p}_step(&s, ({p}_real)desired[n - 1]);
}}

int {p}_shim_stream(double initial, const double *desired, long n, double *out, int *fault,
                    int *internal, unsigned long *counts)
{{
    {p}_state s;
    long t;
    int status;
    {p}_init(&s);
    status = {p}_reset(&s, ({p}_real)initial);
    for (t = 0; t < n; t++) {{
        out[t] = (double){p}_step(&s, ({p}_real)desired[t]);
        fault[t] = s.last_fault;
        internal[t] = s.last_internal_fault;
    }}
    counts[0] = s.faults;
    counts[1] = s.internal_faults;
    return status;
}}
"""


@dataclasses.dataclass(frozen=True)
class CStream:
    """What :meth:`CCompensator.stream` saw, step by step.

    Attributes
    ----------
    reset_status : int
        ``PREFIX_reset``'s return: 0, or −1 if the initial value was refused.
    output : ndarray (n,), µm
    last_fault, last_internal_fault : ndarray of bool (n,)
        The state's flags after each step.
    faults, internal_faults : int
        The state's counters at the end.
    """

    reset_status: int
    output: np.ndarray
    last_fault: np.ndarray
    last_internal_fault: np.ndarray
    faults: int
    internal_faults: int


class CCompensator:
    """The generated C, compiled into a shared library and driven from Python.

    For checking generated code against
    :class:`~piezotrack.deploy.streaming.StreamingCompensator`.

    Parameters
    ----------
    model : InverseModel
    dtype : {"float32", "float64"}
    workdir : path-like, optional
        Where to write and compile (default: a new temporary folder).
    flags : tuple of str
        Compiler flags (default :data:`STRICT_FLAGS`).
    """

    def __init__(
        self,
        model: InverseModel,
        *,
        dtype: str = "float32",
        workdir: str | os.PathLike | None = None,
        flags: tuple[str, ...] = STRICT_FLAGS,
    ) -> None:
        self.model, self.dtype = model, dtype
        self.preview = preview_samples(model.spec)
        self.workdir = Path(workdir or tempfile.mkdtemp(prefix="piezotrack-c-"))
        if workdir is None:  # remove the temporary build folder with this object
            weakref.finalize(self, shutil.rmtree, self.workdir, True)
        prefix = "pzcomp"
        _, source = export_c(model, self.workdir, prefix=prefix, dtype=dtype)
        shim = self.workdir / "shim.c"
        shim.write_text(_SHIM.format(p=prefix))
        # a unique name: dlopen returns an already loaded library for a reused path
        digest = hashlib.sha256((source.read_text() + " ".join(flags)).encode()).hexdigest()[:16]
        lib = compile_c([source, shim], self.workdir / f"libpzcomp-{digest}.so", flags=flags, shared=True)
        self._lib = ctypes.CDLL(str(lib))
        self._run = getattr(self._lib, f"{prefix}_shim_run")
        dp = ctypes.POINTER(ctypes.c_double)
        self._run.argtypes = [dp, ctypes.c_long, ctypes.c_long, dp]
        self._run.restype = None
        self._stream = getattr(self._lib, f"{prefix}_shim_stream")
        ip = ctypes.POINTER(ctypes.c_int)
        self._stream.argtypes = [ctypes.c_double, dp, ctypes.c_long, dp, ip, ip, ctypes.POINTER(ctypes.c_ulong)]
        self._stream.restype = ctypes.c_int
        size = getattr(self._lib, f"{prefix}_shim_state_size")
        size.restype = ctypes.c_long
        self.state_bytes = int(size())

    def run(self, desired: np.ndarray) -> np.ndarray:
        """Like :meth:`StreamingCompensator.run`: the aligned reference (n,), µm (ends with its tail)."""
        yd = np.ascontiguousarray(desired, dtype=np.float64)
        yd = np.ascontiguousarray(np.concatenate([yd, stream_end_tail(self.model, yd)]))
        out = np.empty(yd.size)
        dp = ctypes.POINTER(ctypes.c_double)
        self._run(yd.ctypes.data_as(dp), yd.size, 0, out.ctypes.data_as(dp))
        return out[self.preview :]

    def stream(self, initial: float, desired: np.ndarray) -> CStream:
        """``init``, ``reset(initial)``, then one ``step`` per sample of ``desired`` (µm).

        The samples are converted to the C precision first (a float64 value
        beyond float32's range becomes ±inf in float32 C).
        """
        yd = np.ascontiguousarray(desired, dtype=np.float64)
        n = yd.size
        out = np.empty(n)
        fault = np.zeros(n, dtype=np.intc)
        internal = np.zeros(n, dtype=np.intc)
        counts = (ctypes.c_ulong * 2)()
        dp, ip = ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_int)
        status = self._stream(
            float(initial),
            yd.ctypes.data_as(dp),
            n,
            out.ctypes.data_as(dp),
            fault.ctypes.data_as(ip),
            internal.ctypes.data_as(ip),
            counts,
        )
        return CStream(int(status), out, fault.astype(bool), internal.astype(bool), int(counts[0]), int(counts[1]))
