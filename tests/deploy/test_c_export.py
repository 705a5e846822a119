"""Generated C compiled with the system compiler, against the PyTorch streaming compensator."""

from __future__ import annotations

import math
import re
import subprocess

import numpy as np
import pytest
import torch

from piezotrack.deploy.c_export import STRICT_FLAGS, CCompensator, compile_c, export_c, generate_c
from piezotrack.deploy.streaming import StreamingCompensator
from piezotrack.errors import ConfigError

pytestmark = pytest.mark.cc

N = 12_001  # loop cycles: >= 10,000 steps of the generated code


def streamed(model, yd, dtype):
    return StreamingCompensator(model, dtype=dtype).run(yd)


@pytest.mark.parametrize(
    ("kind", "features", "target"),
    [
        ("lstm", "pos+vel", "correction"),
        ("lstm", "pos", "reference"),
        ("gru", "pos+vel+acc", "reference"),
        ("gru", "pos+vel", "correction"),
        ("narx", "pos+vel+acc", "correction"),
        ("narx", "pos", "reference"),
        ("linear", "pos+vel", "correction"),
        ("linear", "pos", "reference"),
    ],
)
def test_float64_matches_streaming_within_1e_9_relative(cc, make_model, desired, tmp_path, kind, features, target):
    model = make_model(kind, features, target, seed=7)
    yd = desired(N, seed=1)
    ref = streamed(model, yd, torch.float64)
    got = CCompensator(model, dtype="float64", workdir=tmp_path).run(yd)
    rel = np.abs(got - ref).max() / np.abs(ref).max()
    assert rel <= 1e-9, f"max relative difference {rel:.3g}"


@pytest.mark.parametrize("kind", ["lstm", "gru", "narx", "linear"])
@pytest.mark.parametrize("features", ["pos", "pos+vel+acc"])
def test_float32_matches_streaming_within_1e_4_of_the_output_std(cc, make_model, desired, tmp_path, kind, features):
    model = make_model(kind, features, "correction", seed=8)
    yd = desired(N, seed=2)
    ref = streamed(model, yd, torch.float32)
    got = CCompensator(model, dtype="float32", workdir=tmp_path).run(yd)
    assert np.std(ref) > 1.0
    err = np.abs(got - ref).max() / np.std(ref)
    assert err <= 1e-4, f"max difference {err:.3g} of the output's standard deviation"


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_native_build_with_fma_still_matches(cc, make_model, desired, tmp_path, dtype):
    model = make_model("lstm", "pos+vel", "correction", seed=9)
    flags = (*STRICT_FLAGS, "-march=native")
    try:
        comp = CCompensator(model, dtype=dtype, workdir=tmp_path, flags=flags)
    except ConfigError as exc:
        pytest.skip(f"compiler does not take -march=native: {exc}")
    yd = desired(N, seed=3)
    ref = streamed(model, yd, torch.float64 if dtype == "float64" else torch.float32)
    err = np.abs(comp.run(yd) - ref).max()
    assert err <= (1e-9 * np.abs(ref).max() if dtype == "float64" else 1e-4 * np.std(ref))


def test_clamp_slew_limit_and_non_finite_input_match(cc, make_model, desired, tmp_path):
    model = make_model("gru", "pos+vel", "correction", stroke=(22.0, 38.0), rate_limit=800.0, out_std=5.0, seed=1)
    yd = desired(N, seed=4)
    yd[5000] = math.nan  # replaced by the previous sample on both sides
    yd[7000] = math.inf
    ref = streamed(model, yd, torch.float64)
    got = CCompensator(model, dtype="float64", workdir=tmp_path).run(yd)
    assert np.isfinite(got).all()
    assert np.abs(got - ref).max() <= 1e-9 * np.abs(ref).max()
    step = model.rate_limit_um_s * model.loop_dt
    assert np.isclose(np.abs(np.diff(ref)), step).sum() > 50
    assert (ref == 22.0).any() or (ref == 38.0).any()


@pytest.mark.parametrize("kind", ["lstm", "gru", "narx", "linear"])
def test_code_needs_only_math_and_string_and_never_allocates(make_model, kind):
    code = generate_c(make_model(kind), prefix="ctl", dtype="float32")
    includes = set(re.findall(r"#include\s+[<\"]([^>\"]+)", code.header + code.source))
    assert includes == {"math.h", "string.h", "ctl.h"}
    for word in ("malloc", "calloc", "realloc", "free(", "printf", "static ctl_real acc"):
        assert word not in code.source
    assert "ctl_step(ctl_state *s, ctl_real newest_desired)" in code.header
    assert "#define CTL_PREVIEW 100" in code.header


def test_export_writes_header_and_source_that_compile_cleanly(cc, make_model, tmp_path):
    header, source = export_c(make_model("lstm"), tmp_path / "out", prefix="piezo", dtype="float64")
    assert header.name == "piezo.h" and source.name == "piezo.c"
    obj = compile_c([source], tmp_path / "piezo.o", extra=("-c",))
    assert obj.exists()
    done = subprocess.run(
        [cc, "-std=c99", "-Wall", "-Werror", "-fsyntax-only", "-x", "c", "-"],
        input=f'#include "{header}"\nint main(void) {{ piezo_state s; '
        "piezo_init(&s); return (int)piezo_step(&s, 1.0); }\n",
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr


@pytest.mark.parametrize("prefix", ["", "1abc", "my-ctl", "_x"])
def test_bad_prefix_is_refused(make_model, prefix):
    with pytest.raises(ConfigError, match="prefix"):
        generate_c(make_model("narx"), prefix=prefix)


def test_non_finite_weights_are_refused(make_model):
    model = make_model("narx")
    with torch.no_grad():
        model.network.mlp[0].weight[0, 0] = float("nan")
    with pytest.raises(ConfigError, match="NaN"):
        generate_c(model)


@pytest.mark.parametrize("kind", ["lstm", "gru"])
@pytest.mark.parametrize("decimation", [1, 2, 3, 4])
def test_every_schedule_of_the_network_step_matches(cc, make_model, desired, tmp_path, kind, decimation):
    """The step is spread over the first cycles of its period differently for each D."""
    model = make_model(kind, "pos+vel", "correction", seed=5, decimation=decimation, future=3)
    yd = desired(2001, seed=6)
    ref = streamed(model, yd, torch.float64)
    got = CCompensator(model, dtype="float64", workdir=tmp_path).run(yd)
    assert np.abs(got - ref).max() <= 1e-9 * np.abs(ref).max()
    assert np.ptp(ref) > 1.0


def test_rnn_schedule_finishes_by_phase_1_and_covers_every_part():
    from piezotrack.deploy.c_export import rnn_schedule

    for layers in (1, 2, 3, 5):
        for d in (1, 2, 3, 4, 10):
            for n_in, hidden, rows in ((34, 64, 256), (5, 8, 32), (100, 64, 256), (3, 2, 16)):
                phases = rnn_schedule(layers, d, n_inputs=n_in, hidden=hidden, rows=rows)
                assert len(phases) <= d
                flat = [part for phase in phases for part in phase]
                assert len(flat) == len(set(flat))
                for kind in ("input", "recur"):  # every row of every product, once
                    for i in range(layers):
                        spans = sorted((lo, hi) for k, j, lo, hi in flat if k == kind and j == i)
                        covered = [r for lo, hi in spans for r in range(lo, hi)]
                        assert covered == list(range(rows)), (kind, i, spans)
                done = next(r for r, phase in enumerate(phases) if ("head", -1, 0, 0) in phase)
                assert done <= 1
                order = {part: i for i, part in enumerate(flat)}
                for i in range(layers):
                    act = order[("act", i, 0, rows)]
                    assert all(order[q] < act for q in flat if q[:2] == ("input", i))
                    assert all(order[q] > act for q in flat if q[:2] == ("recur", i))
                    assert i == 0 or all(
                        order[q] > order[("act", i - 1, 0, rows)] for q in flat if q[:2] == ("input", i)
                    )
                assert order[("head", -1, 0, 0)] > order[("act", layers - 1, 0, rows)]


def test_fast_math_builds_are_refused(cc, make_model, tmp_path):
    _, source = export_c(make_model("narx"), tmp_path, prefix="fm")
    with pytest.raises(ConfigError, match="ffast-math"):
        compile_c([source], tmp_path / "fm.o", flags=("-O2", "-std=c99", "-ffast-math"), extra=("-c",))


@pytest.mark.parametrize(
    ("kind", "features", "decimation", "future"),
    [
        ("lstm", "pos", 1, 0),  # the network runs at the very first step after reset
        ("lstm", "pos", 3, 0),
        ("gru", "pos", 10, 0),
        ("lstm", "pos+vel+acc", 10, 2),  # two newest-sample features, early columns in two runs
        ("lstm", "pos+vel", 2, 1),
    ],
)
def test_prepared_layer_0_matches_from_the_first_step(
    cc, make_model, desired, tmp_path, kind, features, decimation, future
):
    """Layer 0's input product is prepared a period ahead: right from reset, every D."""
    model = make_model(kind, features, "correction", seed=9, decimation=decimation, future=future)
    yd = desired(3001, seed=3)
    ref = streamed(model, yd, torch.float64)
    got = CCompensator(model, dtype="float64", workdir=tmp_path).run(yd)
    assert np.abs(got - ref).max() <= 1e-9 * np.abs(ref).max()
    assert np.ptp(ref) > 1.0


def test_schedule_leaves_phases_0_and_1_only_the_new_samples_work():
    from piezotrack.deploy.c_export import rnn_schedule

    for d in (3, 4, 10, 20):
        for n_in, hidden, rows in ((34, 64, 256), (51, 64, 256), (5, 8, 32)):
            phases = rnn_schedule(2, d, n_inputs=n_in, hidden=hidden, rows=rows)
            early = [part[0] for phase in phases[:2] for part in phase]
            assert "pre" not in early and "recur" not in early, (d, phases[:2])
            pre = [part for phase in phases[2:] for part in phase if part[0] == "pre"]
            assert pre[0][2] == 0  # the part that computes the features comes first
            assert [r for _, _, lo, hi in pre for r in range(lo, hi)] == list(range(rows))
    # 2 x 64 LSTM, D = 10: layer 1's input product split in half over phases 0 and 1,
    # the rest spread over every other phase
    phases = rnn_schedule(2, 10, n_inputs=34, hidden=64, rows=256)
    assert ("input", 1, 0, 128) in phases[0] and ("input", 1, 128, 256) in phases[1]
    assert len(phases) == 10 and all(phases[2:])
