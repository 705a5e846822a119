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

The C text itself lives in template files under ``c_templates/`` (the header
and source of the compensator, the activations per precision, and the pieces
of the network step), filled by :mod:`piezotrack.deploy.c_render`; the
network's code (weights as arrays, the pieces for its kind, the schedule) is
:mod:`piezotrack.deploy.c_network`.
"""

from __future__ import annotations

import ctypes
import dataclasses
import hashlib
import logging
import os
import shutil
import subprocess
import tempfile
import weakref
from pathlib import Path

import numpy as np

from piezotrack import __version__
from piezotrack.deploy.c_network import FEATURE_COST, network_code, rnn_schedule
from piezotrack.deploy.c_render import ROW_ALIGN, UNROLL, Emitter, Pieces, check_prefix, render, scalar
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

__all__ = [
    "DTYPES",
    "FEATURE_COST",
    "ROW_ALIGN",
    "SIGMOID_ERROR_BOUND",
    "STRICT_FLAGS",
    "TANH_ERROR_BOUND",
    "UNROLL",
    "CCompensator",
    "CSources",
    "CStream",
    "compile_c",
    "export_c",
    "find_c_compiler",
    "generate_c",
    "rnn_schedule",
]

log = logging.getLogger(__name__)

DTYPES = {"float32": "float", "float64": "double"}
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
#: (tests/deploy/test_c_activations.py checks them over a dense grid; the code is
#: c_templates/math_float32.c.in and math_float64.c.in).
TANH_ERROR_BOUND = {"float32": 4e-7, "float64": 1e-15}
SIGMOID_ERROR_BOUND = {"float32": 3e-7, "float64": 1e-15}


def _banner(model: InverseModel, dtype: str, step: Pieces) -> str:
    """The comment that opens both files: what was generated, from which model."""
    net, spec = model.network, model.spec
    shape = (
        f"{net.layers} x {net.hidden}"
        if net.kind != "narx"
        else " x ".join(str(h) for h in net.hidden_sizes) or "without hidden layers (the linear inverse)"
    )
    return step(
        "banner",
        version=__version__,
        kind={"lstm": "LSTM", "gru": "GRU", "narx": "NARX"}[net.kind],
        shape=shape,
        features=repr(spec.features),
        past=spec.past,
        future=spec.future,
        target=repr(spec.target),
        loop_hz=f"{1 / model.loop_dt:g}",
        model_hz=f"{1 / model.model_dt:g}",
        ctype=DTYPES[dtype],
    )


def _step_parts(model: InverseModel, step: Pieces) -> dict[str, str]:
    """The parts of the state, ``PREFIX_reset`` and ``PREFIX_step`` that depend on the model."""
    parts = dict.fromkeys(("raw_members", "raw_reset", "raw_step", "raw_lead", "continue_network", "warmup"), "")
    if model.network.kind == "narx":  # the whole step in the cycle it starts
        parts["start_network"] = step("narx_start")
    else:  # worked off over the first cycles of the period (rnn_schedule)
        parts["start_network"] = step("recurrent_start")
        parts["continue_network"] = step("recurrent_continue")
        # the recurrent state warmed up at rest, as the offline model does (WARMUP_STEPS network steps)
        parts["warmup"] = step("recurrent_warmup", warmup_steps=WARMUP_STEPS)
    if model.spec.input_filter:  # the input filter ahead of everything (streaming.StreamingCompensator.step)
        parts.update(
            raw_members=step("filter_members"),
            raw_reset=step("filter_reset"),
            raw_step=step("filter_step"),
            raw_lead=step("filter_lead"),
        )
    return parts


def _header_values(model: InverseModel, dtype: str) -> dict[str, object]:
    """The sizes and constants of ``<prefix>.h``."""
    spec = model.spec
    lo, hi = (float(v) for v in model.stroke_um)
    a_lo, a_hi = accepted_range((lo, hi))
    return {
        "ctype": DTYPES[dtype],
        "loop_rate_hz": repr(1 / model.loop_dt),
        "decimation": spec.decimation,
        "preview": preview_samples(spec),
        "filter_taps": len(spec.input_filter),
        "filter_half": spec.filter_half,
        "past": spec.past,
        "future": spec.future,
        "channels": spec.channels,
        "window": spec.window,
        "n_inputs": spec.n_inputs,
        "n_positions": position_buffer_length(spec),
        "interpolation": spec.interpolation,
        "stroke_min": scalar(lo, dtype),
        "stroke_max": scalar(hi, dtype),
        "max_step": scalar(model.rate_limit_um_s * model.loop_dt, dtype),
        "accept_min": scalar(a_lo, dtype),
        "accept_max": scalar(a_hi, dtype),
    }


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
    p = check_prefix(prefix)
    spec = model.spec.validate()
    check_streamable(model)
    net = model.network
    em = Emitter(p, dtype)
    em.array("in_mean", net.in_mean.detach().cpu().double().numpy())
    em.array("in_std", net.in_std.detach().cpu().double().numpy())
    weights = interpolation_weights(spec.interpolation, spec.decimation)  # (D, taps)
    em.array("interp_w", weights)
    if spec.input_filter:
        em.array("filter_taps", np.asarray(spec.input_filter))
    members, network_funcs, net_macros = network_code(model, em)
    step = Pieces("step.c.in", p)
    parts = _step_parts(model, step)
    common = {"p": p, "P": p.upper(), "banner": _banner(model, dtype, step)}
    header = render(
        "compensator.h.in",
        **common,
        **_header_values(model, dtype),
        taps=weights.shape[1],
        net_macros=net_macros,
        raw_members=parts.pop("raw_members"),
        members=members,
    )
    dt_m = model.model_dt
    source = render(
        "compensator.c.in",
        **common,
        **parts,
        two_dt_m=scalar(2 * dt_m, dtype),
        dt_m_squared=scalar(dt_m**2, dtype),
        out_mean=scalar(float(net.out_mean), dtype),
        out_std=scalar(float(net.out_std), dtype),
        arrays="".join(em.arrays),
        math=render(f"math_{dtype}.c.in", p=p, P=p.upper()),
        network_funcs=network_funcs,
        margin=difference_margin(spec),
    )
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
        shim.write_text(render("shim.c.in", p=prefix))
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
