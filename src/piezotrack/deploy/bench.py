"""Latency of one compensator step: PyTorch streaming, ONNX Runtime, generated C.

What the numbers mean: the network runs on every D-th loop cycle only
(D = ``spec.decimation``); the other cycles shift the preview buffer and
interpolate. So each implementation reports

* the **network step** — median and 99th percentile, over the network
  periods (the D cycles from one network start to the next), of the period's
  *slowest* cycle: the worst-case cycle a real-time budget must fit. The
  generated C works a recurrent network step off over the first cycles of
  the period (:func:`~piezotrack.deploy.c_export.rnn_schedule`), so this is
  not always the cycle that starts it;
* the **phases** — the median time of the cycles at phase 0, 1, 2, 3 of the
  period (phase 0 starts the network step), which shows how the work is spread;
* the **other cycles** — the median time of the cheapest phase of the
  period (a cycle that only interpolates, where the work leaves one free;
  with D = 10 the generated C spreads its work over every phase), and
* the **per loop cycle** cost — total time over all cycles / cycles
  (amortised; roughly network step / D + other cycles).

ONNX Runtime times only the graph (one model step, single-threaded
session); its per-cycle figure is the network step / D alone. The C is
timed inside C with ``clock_gettime(CLOCK_MONOTONIC)`` around every call
(the clock's own cost, measured, is subtracted), and once more over the
whole run without per-call timing (best of five passes) for the amortised figure.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import os
import platform
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from piezotrack.deploy.c_export import compile_c, export_c, find_c_compiler
from piezotrack.deploy.streaming import StreamingCompensator, difference_margin
from piezotrack.errors import ConfigError
from piezotrack.learn.model import InverseModel

log = logging.getLogger(__name__)

#: The define that keeps the benchmark's generated C (prefix ``pzbench``) to GCC's
#: default vector width on AVX-512 CPUs.
NO_WIDE_VECTORS = "-DPZBENCH_NO_WIDE_VECTORS"


@dataclasses.dataclass(frozen=True)
class LatencyRow:
    """One implementation's timings, µs.

    Attributes
    ----------
    name : str
    network_median_us, network_p99_us : float
        The slowest cycle of each network period (median, 99th percentile).
    other_median_us : float
        A cycle that only interpolates: the smallest per-phase median (NaN
        where not timed, or with D = 1).
    per_cycle_us : float
        Amortised cost per loop cycle.
    note : str
    phase_median_us : tuple of float
        Median time of the cycles at phase 0, 1, ... (up to 4) of a network
        period; empty where not timed per cycle.
    """

    name: str
    network_median_us: float
    network_p99_us: float
    other_median_us: float
    per_cycle_us: float
    note: str = ""
    phase_median_us: tuple[float, ...] = ()


@dataclasses.dataclass(frozen=True)
class BenchResult:
    """Timings of every implementation and the machine they ran on."""

    rows: tuple[LatencyRow, ...]
    machine: dict
    model: dict

    def table(self) -> str:
        """A Markdown table of the rows with the machine and model lines."""
        head = (
            "| implementation | network step median (µs) | p99 (µs) | phases 0/1/2/3 median (µs) "
            "| other cycles median (µs) | per loop cycle (µs) | note |\n"
            "|---|---:|---:|---:|---:|---:|---|"
        )
        lines = [head]
        for r in self.rows:
            other = "–" if np.isnan(r.other_median_us) else f"{r.other_median_us:.3f}"
            phases = " / ".join(f"{v:.2f}" for v in r.phase_median_us) or "–"
            lines.append(
                f"| {r.name} | {r.network_median_us:.2f} | {r.network_p99_us:.2f} | "
                f"{phases} | {other} | {r.per_cycle_us:.3f} | {r.note} |"
            )
        m = self.machine
        lines.append("")
        lines.append(
            f"Machine: {m['cpu']}, {m['cores']} cores ({m['arch']}, {m['simd']}); "
            f"{m['compiler']}; torch {m['torch']}, onnxruntime {m['onnxruntime']}."
        )
        d = self.model
        lines.append(
            f"Model: {d['network']}, features {d['features']!r} ({d['n_inputs']} inputs), "
            f"D = {d['decimation']}, {d['steps']} network steps "
            f"({d['steps'] * d['decimation']} loop cycles) per implementation."
        )
        return "\n".join(lines)


def machine_info() -> dict:
    """CPU model (from /proc/cpuinfo), core count, SIMD flags and tool versions."""
    cpu, flags = platform.processor() or platform.machine(), set()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as handle:
            for line in handle:
                key, _, value = line.partition(":")
                generic = ("", platform.machine(), platform.processor())
                if key.strip() == "model name" and cpu in generic:
                    cpu = value.strip()
                if key.strip() == "flags" and not flags:
                    flags = set(value.split())
    except OSError:
        pass
    simd = ", ".join(f for f in ("sse4_2", "avx2", "fma", "avx512f") if f in flags) or "unknown"
    cc = find_c_compiler()
    compiler = "no C compiler"
    if cc:
        done = subprocess.run([cc, "--version"], capture_output=True, text=True)
        compiler = done.stdout.splitlines()[0] if done.stdout else cc
    try:
        import onnxruntime

        ort_version = onnxruntime.__version__
    except ImportError:
        ort_version = "not installed"
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "arch": platform.machine(),
        "simd": simd,
        "compiler": compiler,
        "torch": torch.__version__,
        "onnxruntime": ort_version,
    }


def untrained_model(kind: str = "lstm", *, seed: int = 0) -> InverseModel:
    """An untrained model of the default spec and network size, for timing only.

    Default :class:`~piezotrack.learn.features.FeatureSpec`, the network's
    default hyper-parameters (2 × 64 for ``lstm``/``gru``), the reference
    twin's stroke (0–60 µm) and 5000 µm/s rate limit at 10 kHz.
    """
    from piezotrack.learn.features import FeatureSpec
    from piezotrack.learn.model import Envelope
    from piezotrack.learn.networks import build_network

    generator_state = torch.random.get_rng_state()
    torch.manual_seed(seed)
    try:
        spec = FeatureSpec()
        hyper = {"skip": True} if kind in ("lstm", "gru") else {}  # as ClosedLSTM trains them
        net = build_network(kind, spec.n_inputs, **hyper).eval()
    finally:
        torch.random.set_rng_state(generator_state)
    return InverseModel(
        net,
        spec,
        1e-4,
        (0.0, 60.0),
        5000.0,
        Envelope((0.0, 60.0), 5000.0, 1e6),
        meta={"note": "untrained, for timing only"},
    )


def bench_desired(n: int, dt: float, stroke_um: tuple[float, float]) -> np.ndarray:
    """A smooth test trajectory (n,) in the middle of the stroke, µm."""
    lo, hi = stroke_um
    t = np.arange(n) * dt
    mid, amp = 0.5 * (lo + hi), 0.2 * (hi - lo)
    return mid + amp * (0.7 * np.sin(2 * np.pi * 10 * t) + 0.3 * np.sin(2 * np.pi * 37 * t + 1))


def _network_cycles(model: InverseModel, n: int) -> np.ndarray:
    """Which of n cycles after reset run the network."""
    spec = model.spec
    t = np.arange(n)
    first = spec.future + difference_margin(spec)
    return (t % spec.decimation == 0) & (t // spec.decimation >= first)


def _row(
    name: str, durations_ns: np.ndarray, is_net: np.ndarray, total_ns: float, note: str, decimation: int
) -> LatencyRow:
    starts = np.flatnonzero(is_net)
    starts = starts[starts + decimation <= durations_ns.size]
    periods = durations_ns[starts[:, None] + np.arange(decimation)]  # (periods, D)
    slowest = periods.max(axis=1)
    medians = np.median(periods, axis=0) / 1e3  # per phase, µs
    # a cycle that only interpolates: the cheapest phase (the C works the network
    # step off over several phases, so "every cycle but the first" would mislead)
    other = float(medians[1:].min()) if decimation > 1 else float("nan")
    return LatencyRow(
        name,
        float(np.median(slowest)) / 1e3,
        float(np.percentile(slowest, 99)) / 1e3,
        other,
        total_ns / durations_ns.size / 1e3,
        note,
        tuple(float(v) for v in medians[:4]),
    )


def bench_torch(model: InverseModel, steps: int) -> LatencyRow:
    """StreamingCompensator.step, one torch thread."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        n = steps * model.spec.decimation
        yd = bench_desired(n, model.loop_dt, model.stroke_um)
        comp = StreamingCompensator(model)
        comp.reset(yd[0])
        for value in yd[: 20 * model.spec.decimation]:  # warm up
            comp.step(value)
        comp.reset(yd[0])
        durations = np.empty(n)
        clock = time.perf_counter_ns
        start = clock()
        for t in range(n):
            t0 = clock()
            comp.step(yd[t])
            durations[t] = clock() - t0
        total = clock() - start
    finally:
        torch.set_num_threads(threads)
    return _row(
        "PyTorch StreamingCompensator.step",
        durations,
        _network_cycles(model, n),
        total,
        "float32, 1 thread, Python",
        model.spec.decimation,
    )


def bench_onnx(model: InverseModel, steps: int) -> LatencyRow:
    """ONNX Runtime, one model step per session.run, single thread."""
    from piezotrack.deploy.onnx_export import onnx_session, state_names, to_onnx_bytes

    session = onnx_session(to_onnx_bytes(model), threads=1)
    net = model.network
    names = state_names(model)
    hidden = getattr(net, "hidden", 0)
    rng = np.random.default_rng(0)
    x = (
        net.in_mean.detach().cpu().numpy()
        + net.in_std.detach().cpu().numpy() * rng.standard_normal((steps, net.n_inputs))
    ).astype(np.float32)
    state = [np.zeros((1, hidden), np.float32) for _ in names]
    durations = np.empty(steps)
    clock = time.perf_counter_ns
    for t in range(-50, steps):  # 50 warm-up runs
        feeds = {"features": x[max(t, 0) : max(t, 0) + 1], **dict(zip(names, state, strict=True))}
        t0 = clock()
        out = session.run(None, feeds)
        if t >= 0:
            durations[t] = clock() - t0
        state = out[1:]
    return LatencyRow(
        "ONNX Runtime session.run (network only)",
        float(np.median(durations)) / 1e3,
        float(np.percentile(durations, 99)) / 1e3,
        float("nan"),
        float(np.mean(durations)) / model.spec.decimation / 1e3,
        "float32, 1 intra-op thread; features etc. not included",
    )


_HARNESS = r"""
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "pzbench.h"

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

static double desired(long t)
{
    double x = (double)t / PZBENCH_LOOP_RATE_HZ;
    return MID + AMP * (0.7 * sin(2 * 3.141592653589793 * 10 * x)
                        + 0.3 * sin(2 * 3.141592653589793 * 37 * x + 1));
}

static pzbench_state s;

int main(int argc, char **argv)
{
    long n, t;
    int pass;
    double *yd, *dur, t0, t1, total, overhead = 1e30;
    volatile double sink = 0;
    FILE *f;
    if (argc < 3) return 2;
    n = atol(argv[1]);
    yd = malloc(sizeof(double) * n);
    dur = malloc(sizeof(double) * n);
    if (!yd || !dur) return 3;
    for (t = 0; t < n; t++) yd[t] = desired(t);
    for (t = 0; t < 1000; t++) {  /* the clock's own cost: the least of 1000 pairs */
        t0 = now_ns();
        t1 = now_ns();
        if (t1 - t0 < overhead) overhead = t1 - t0;
    }
    pzbench_init(&s);
    pzbench_reset(&s, (pzbench_real)yd[0]);
    for (t = 0; t < n; t++) sink += pzbench_step(&s, (pzbench_real)yd[t]);  /* warm up */
    total = 1e300;
    for (pass = 0; pass < 5; pass++) {  /* amortised cost: the best of 5 untimed passes */
        pzbench_reset(&s, (pzbench_real)yd[0]);
        t0 = now_ns();
        for (t = 0; t < n; t++) sink += pzbench_step(&s, (pzbench_real)yd[t]);
        t1 = now_ns() - t0;
        if (t1 < total) total = t1;
    }
    pzbench_reset(&s, (pzbench_real)yd[0]);
    for (t = 0; t < n; t++) {
        double a = now_ns();
        sink += pzbench_step(&s, (pzbench_real)yd[t]);
        dur[t] = now_ns() - a - overhead;
    }
    f = fopen(argv[2], "wb");
    if (!f) return 4;
    fwrite(dur, sizeof(double), (size_t)n, f);
    fclose(f);
    printf("%.17g %.17g %.17g\n", total, overhead, (double)sink);
    return 0;
}
"""


def bench_c(
    model: InverseModel,
    steps: int,
    *,
    dtype: str = "float32",
    native: bool = False,
    cflags: tuple[str, ...] = (),
    workdir: str | os.PathLike | None = None,
) -> LatencyRow:
    """The generated C, compiled with -O2 (and -march=native if asked, then ``cflags``)."""
    if find_c_compiler() is None:
        raise ConfigError("no C compiler found (set CC or install cc/gcc/clang)")
    with contextlib.ExitStack() as stack:  # a temporary folder is removed afterwards
        work = (
            Path(workdir)
            if workdir
            else Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="piezotrack-bench-")))
        )
        _, source = export_c(model, work, prefix="pzbench", dtype=dtype)
        lo, hi = model.stroke_um
        harness = work / "harness.c"
        defines = f"#define MID {0.5 * (lo + hi)!r}\n#define AMP {0.2 * (hi - lo)!r}\n"
        harness.write_text(defines + _HARNESS)
        flags = ("-O2", "-std=c99") + (("-march=native",) if native else ()) + tuple(cflags)
        exe = compile_c([source, harness], work / "bench", flags=flags)
        n = steps * model.spec.decimation
        out = work / "durations.bin"
        done = subprocess.run([str(exe), str(n), str(out)], capture_output=True, text=True, check=True)
        total, overhead, _ = (float(v) for v in done.stdout.split())
        durations = np.fromfile(out, dtype=np.float64)
    note = f"{' '.join(flags)}; {steps} network steps; clock_gettime cost {overhead:.0f} ns subtracted"
    label = (
        dtype
        + (", native" if native else "")
        + (", 512-bit" if "-mprefer-vector-width=512" in cflags else "")
        + (", 256-bit" if NO_WIDE_VECTORS in cflags else "")
    )
    return _row(f"generated C ({label})", durations, _network_cycles(model, n), total, note, model.spec.decimation)


def bench(
    model: InverseModel,
    *,
    steps: int = 5000,
    torch_: bool = True,
    onnx: bool = True,
    c: bool = True,
    native: bool = True,
    cflags: tuple[str, ...] = (),
) -> BenchResult:
    """Time every available implementation of one compensator step.

    Parameters
    ----------
    model : InverseModel
    steps : int
        Network steps per implementation (loop cycles = steps · D).
    torch_, onnx, c : bool
        Which implementations to time (ONNX is skipped without onnxruntime,
        C without a compiler).
    native : bool
        Also time the C compiled with ``-march=native``.
    cflags : tuple of str
        Extra compiler flags for every C build (e.g. ``-mprefer-vector-width=512``).
    """
    if steps < 10:
        raise ConfigError(f"steps must be at least 10, got {steps}")
    rows = []
    if torch_:
        rows.append(bench_torch(model, steps))
    if onnx:
        try:
            import onnxruntime  # noqa: F401
        except ImportError:
            log.warning("onnxruntime is not installed; skipping the ONNX benchmark")
        else:
            rows.append(bench_onnx(model, steps))
    if c:
        if find_c_compiler() is None:
            log.warning("no C compiler found; skipping the C benchmark")
        else:
            c_steps = max(steps, 20_000)
            # on AVX-512 CPUs the generated C asks GCC for 512-bit vectors; the row
            # with PZBENCH_NO_WIDE_VECTORS shows GCC's default 256-bit ones beside it
            wide = native and "avx512f" in machine_info()["simd"] and not cflags
            for dtype in ("float32", "float64"):
                rows.append(bench_c(model, c_steps, dtype=dtype, cflags=cflags))
                if native:
                    rows.append(bench_c(model, c_steps, dtype=dtype, native=True, cflags=cflags))
                if wide:
                    rows.append(bench_c(model, c_steps, dtype=dtype, native=True, cflags=(NO_WIDE_VECTORS,)))
    net = model.network
    shape = (
        f"{net.kind.upper()} {net.layers}x{net.hidden}"
        if net.kind != "narx"
        else f"NARX {'x'.join(map(str, net.hidden_sizes))}"
    )
    return BenchResult(
        tuple(rows),
        machine_info(),
        {
            "network": shape,
            "features": model.spec.features,
            "n_inputs": model.spec.n_inputs,
            "decimation": model.spec.decimation,
            "steps": steps,
        },
    )
